"""PNG maps of a mission and a path (matplotlib lives here and nowhere in the core)."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from companion.cells import Poi, build_cells  # noqa: E402
from companion.config import Mission  # noqa: E402
from geo.fence import KeepOut  # noqa: E402

SYSTEM_COLOURS = {"lorenz": "#1f77b4", "chen": "#ff7f0e", "tour": "#2ca02c", "random": "#9467bd",
                  "maxent-walk": "#8c564b"}
SYSTEM_NAMES = {"lorenz": "Lorenz", "chen": "Chen", "tour": "shortest tour", "random": "random next POI",
                "maxent-walk": "maximum-entropy walk"}
OBSTACLE_COLOUR = "#555555"
CONTACT_COLOUR = "#ffd700"
KEEP_OUT_COLOUR = "#d62728"
LEARNED_COLOUR = "#9467bd"
# A piece of the driven track shorter than this is hidden under the others (the rover barely moves while
# it engages): it gets no legend entry.
MIN_DRAWN_M = 1.0


def draw_map(ax, mission: Mission, extra_pois: list[Poi] = (), learned: Sequence[KeepOut] = ()) -> None:
    """Fence (and its shrunk inside), keep-out zones (and their margins), the obstacles the rover learned
    (companion.learned_yard, hatched apart from the declared ones), the cells as dashed lines, real and
    synthetic POIs, sim obstacles; each kind of mark labelled once for the legend."""
    fence = mission.fence
    if fence and fence.fenced:
        ax.plot(*fence.polygon.exterior.xy, color="black", lw=1.2, label="fence")
        ax.plot(*fence.inner.exterior.xy, color="black", lw=0.6, ls=":",
                label=f"fence less its {fence.margin_m:g} m margin (setpoints stay inside)")
    if fence and fence.keep_outs:
        label, margin_label = "keep-out zone", "keep-out grown by its margin (setpoints stay out)"
        for zone in fence.keep_outs:
            ax.fill(*zone.shape.exterior.xy, color=KEEP_OUT_COLOUR, alpha=0.35, zorder=2, label=label)
            ax.plot(*zone.zone.exterior.xy, color=KEEP_OUT_COLOUR, lw=0.6, ls=":", zorder=2, label=margin_label)
            label = margin_label = None
    label, margin_label = "obstacle learned from range returns", "learned obstacle grown by its margin"
    for zone in learned:
        ax.fill(*zone.shape.exterior.xy, facecolor="none", edgecolor=LEARNED_COLOUR, hatch="////", lw=1.0,
                zorder=3.5, label=label)
        ax.plot(*zone.zone.exterior.xy, color=LEARNED_COLOUR, lw=0.6, ls=":", zorder=2, label=margin_label)
        label = margin_label = None
    if mission.sim:
        label = "obstacle ([sim] world)"
        for poly in mission.sim.polygons_enu:
            ax.fill(*zip(*poly), color=OBSTACLE_COLOUR, alpha=0.8, zorder=3, label=label)
            label = None
        for e, n, r in mission.sim.circles_enu:
            ax.add_patch(plt.Circle((e, n), r, color=OBSTACLE_COLOUR, alpha=0.8, zorder=3, label=label))
            label = None
    if len(mission.pois) > 1:
        label = "cell: the POI pair whose attractor the path follows"
        for a, b in build_cells(mission):
            ax.plot([a.east_m, b.east_m], [a.north_m, b.north_m], color="grey", lw=0.8, ls="--", zorder=2,
                    label=label)
            label = None
    labels = {False: "POI", True: "synthetic POI"}
    for poi in list(mission.pois) + list(extra_pois):
        real = not poi.synthetic
        ax.plot(poi.east_m, poi.north_m, ls="none", marker="*" if real else "o", ms=14 if real else 8,
                mfc="red" if real else "none", mec="darkred", zorder=5, label=labels.pop(poi.synthetic, None))
        ax.annotate(poi.name, (poi.east_m, poi.north_m), xytext=(5, 5), textcoords="offset points", fontsize=8,
                    zorder=6)


def plot_plan(path: Path, mission: Mission, pieces: list[dict], extra_pois: list[Poi], title: str,
              learned: Sequence[KeepOut] = ()) -> None:
    fig, ax = plt.subplots(figsize=(9, 9))
    for system, colour in SYSTEM_COLOURS.items():
        segments = [p["enu"] for p in pieces if p["system"] == system and len(p["enu"]) > 1]
        if segments:
            ax.add_collection(LineCollection(segments, colors=colour, linewidths=0.6,
                                             label=f"planned path, {SYSTEM_NAMES[system]} segment"))
    draw_map(ax, mission, extra_pois, learned)
    _finish(fig, ax, path, title, fontsize=10)


def _finish(fig, ax, path: Path, title: str, fontsize: int) -> None:
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_title(title, fontsize=fontsize)
    ax.grid(True, lw=0.3)
    # Below the map, so the legend never hides a part of the path.
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.07), ncol=2, fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def draw_contacts(ax, mission: Mission, contacts: list[dict]) -> None:
    """Where the body touched an obstacle (the rover's position then), each obstacle touched outlined and named
    once by its index in the [sim] obstacles list and its kind, with how often it was touched."""
    if not contacts:
        return
    ax.plot([c["east_m"] for c in contacts], [c["north_m"] for c in contacts], ls="none", marker="o", ms=11,
            mfc=CONTACT_COLOUR, mec="black", mew=1.2, zorder=5.5,
            label="contact: the rover where its body touched an obstacle\n(outlined, named by its [sim] "
                  "obstacles index and kind)")
    listed = mission.sim.obstacles() if mission.sim else []
    touched: dict[tuple[int, str], list[dict]] = {}
    for c in contacts:
        touched.setdefault((c["obstacle"], c["kind"]), []).append(c)
    for (index, kind), cs in touched.items():
        if 0 <= index < len(listed) and listed[index][0] == kind:  # a world changed during the run is not drawn
            shape = listed[index][1]
            if kind == "circle":
                ax.add_patch(plt.Circle(shape[:2], shape[2], fill=False, ec=CONTACT_COLOUR, lw=2.5, zorder=4))
            else:
                ax.add_patch(plt.Polygon(shape, closed=True, fill=False, ec=CONTACT_COLOUR, lw=2.5, zorder=4))
        first = cs[0].get("t_s")
        detail = f", {len(cs)} contacts" if len(cs) > 1 else "" if first is None else f", at {first:.0f} s"
        ax.annotate(f"obstacle {index} ({kind}){detail}", (cs[0]["east_m"], cs[0]["north_m"]), xytext=(9, -14),
                    textcoords="offset points", fontsize=8, fontweight="bold", zorder=8,
                    bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": CONTACT_COLOUR, "alpha": 0.9})


def plot_track(path: Path, mission: Mission, track_csv: Path, summary: dict, learned: Sequence[KeepOut] = ()) -> None:
    """The driven path coloured by chaotic system, the setpoints, POIs, obstacles, fence, the obstacles
    learned (as planned round at the end), avoidance events and the contacts of a simulation (summary's
    `contacts_at`)."""
    path_rows, avoid, sp = [], [], []
    with open(track_csv, newline="", encoding="utf-8") as fh:
        for r in csv.DictReader(fh):
            if not r["east_m"]:
                continue
            e, n = float(r["east_m"]), float(r["north_m"])
            if r["event"].startswith("avoid_start"):
                avoid.append((e, n))
            elif not r["event"]:
                path_rows.append((e, n, r["system"], r["state"]))
                if r["sp_east_m"]:
                    sp.append((float(r["sp_east_m"]), float(r["sp_north_m"])))
    fig, ax = plt.subplots(figsize=(9, 9))
    if sp:
        ax.plot(*np.array(sp).T, color="#bbbbbb", lw=0.4, label="setpoints sent", zorder=1)
    pieces: dict[str, list] = {}
    for (e0, n0, s0, st0), (e1, n1, _, _) in zip(path_rows, path_rows[1:]):
        key = "avoiding" if st0 == "avoiding" else (s0 or "engaging")
        pieces.setdefault(key, []).append([(e0, n0), (e1, n1)])
    colours = dict(SYSTEM_COLOURS, avoiding="#d62728", engaging="#2ca02c")
    names = {**{k: f"{v} segment" for k, v in SYSTEM_NAMES.items()}, "avoiding": "avoiding an obstacle",
             "engaging": "engaging"}
    for key, segs in pieces.items():
        drawn_m = float(np.sum(np.hypot(*np.diff(np.array(segs), axis=1).reshape(-1, 2).T)))
        label = f"rover, {names.get(key, key)}" if drawn_m >= MIN_DRAWN_M else None
        ax.add_collection(LineCollection(segs, colors=colours.get(key, "black"), linewidths=0.8, label=label,
                                         zorder=4))
    if avoid:
        ax.plot(*np.array(avoid).T, "x", color="#d62728", ms=7, mew=1.5, label="avoidance start", zorder=6)
    draw_map(ax, mission, learned=learned)
    draw_contacts(ax, mission, summary.get("contacts_at") or [])
    visits = ", ".join(f"{k}: {v['visits']}" for k, v in summary["pois"].items())
    _finish(fig, ax, path, f"{mission.name}: {summary['duration_s']:.0f} s, {summary['distance_m']:.0f} m driven; "
            f"visits {visits}; {summary['avoidance_events']} avoidances, contacts {summary['contacts']}", fontsize=9)
