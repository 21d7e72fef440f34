"""`chaos-patrol compare MISSION --duration S --seeds K --out DIR`: every strategy and schedule on one
mission, K seeds each, in parallel processes: DIR/compare.json (`<strategy>.<metric>.{mean,min,max}`),
DIR/compare.md and DIR/compare.png (worst idleness against the 30 s forecast error, a point per strategy).

With `--dial 0,0.5,1` the variants are instead the maxent schedule at those settings of its watchfulness
dial (companion.watchfulness), `maxent + visits` and the straight-line baselines, and compare.png draws the
trade-off: worst and mean idleness against visit entropy and the 30 s forecast error, the dial's points
joined into a curve, the others as points on the same axes.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from typing import TYPE_CHECKING

from companion.commands.plan import make_planner
from companion.commands.report import Path2D, evaluate
from companion.errors import MissionError
from companion.extras import require

if TYPE_CHECKING:
    from companion.config import Mission

SAMPLE_RATE_HZ = 10.0
CHUNK_S = 60.0
# (strategy, schedule changes): the method under every schedule and cell end, then the straight-line baselines.
VARIANTS = {
    **{f"chaotic {kind}{' + visits' if end == 'visits' else ''}": ("chaotic", {"kind": kind, "cell_end": end,
                                                                               "watchfulness": None})
       for kind in ("chain", "ring", "random", "maxent") for end in ("time", "visits")},
    "tour": ("tour", {}),
    "random walk": ("random", {}),
    "maxent walk": ("maxent-walk", {}),
}
DIAL_REFERENCES = ("chaotic maxent + visits", "tour", "random walk", "maxent walk")
DIAL_VARIANT = "maxent, watchfulness "  # and the setting: a variant that --dial adds
METRICS = ("worst_idle_s", "mean_idle_s", "entropy_rate_bits", "forecast_5", "forecast_10", "forecast_30",
           "forecast_60", "coverage", "path_m", "farthest_from_poi_m", "lyapunov_per_s", "all_visited")


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("compare", help="run every strategy and schedule on a mission over several seeds")
    p.add_argument("mission", help="mission file (TOML)")
    p.add_argument("--duration", type=float, required=True, metavar="S", help="seconds of patrol per run")
    p.add_argument("--seeds", type=int, default=10, metavar="K", help="seeds 1..K for every strategy (default 10)")
    p.add_argument("--workers", type=int, default=2, metavar="N", help="parallel processes (default 2)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--dial", type=dial_levels, metavar="W,W,...",
                   help="instead of every schedule: maxent at these watchfulness settings (0 to 1), against "
                        "maxent + visits and the baselines, and the trade-off curve in compare.png")
    return p


def dial_levels(text: str) -> tuple[float, ...]:
    """--dial: comma-separated watchfulness settings, each from 0 to 1, at least one."""
    levels = []
    for item in text.split(","):
        try:
            level = float(item)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be numbers 0 to 1 separated by commas, got {item!r}") from None
        if not 0.0 <= level <= 1.0:
            raise argparse.ArgumentTypeError(f"a watchfulness is from 0 to 1, got {item!r}")
        levels.append(float(f"{level:g}"))  # the setting its variant's name gives back
    return tuple(sorted(set(levels)))


def dial_variant(level: float) -> str:
    return f"{DIAL_VARIANT}{level:g}"


def variants_of(dial: tuple[float, ...] | None) -> list[str]:
    """The variants compare runs: every schedule and baseline, or the dial's settings and the references."""
    return list(VARIANTS) if dial is None else [dial_variant(w) for w in dial] + list(DIAL_REFERENCES)


def variant_spec(variant: str) -> tuple[str, dict]:
    """(strategy, schedule changes) of a variant of VARIANTS or of the dial, by its name (worker processes
    are handed names)."""
    if variant in VARIANTS:
        return VARIANTS[variant]
    from companion.watchfulness import Watchfulness

    level = float(variant.removeprefix(DIAL_VARIANT))
    return "chaotic", {"kind": "maxent", "cell_end": "time", "watchfulness": Watchfulness(level)}


def sample_path(planner, duration_s: float) -> Path2D:
    """The planned path at SAMPLE_RATE_HZ, asked for a minute at a time as `plan` does."""
    import numpy as np

    times = np.arange(0.0, duration_s + 1e-9, 1.0 / SAMPLE_RATE_HZ)
    east, north = [], []
    for start in np.arange(0.0, duration_s + 1e-9, CHUNK_S):
        chunk = times[(times >= start) & (times < start + CHUNK_S)]
        if chunk.size:
            rows = planner.sample(chunk)
            east.append(rows["east_m"])
            north.append(rows["north_m"])
            planner.forget_before(float(chunk[-1]))
    return Path2D(times, np.concatenate(east), np.concatenate(north))


def variant_mission(mission: Mission, variant: str) -> Mission:
    from companion.config import with_schedule

    changes = variant_spec(variant)[1]
    return with_schedule(mission, **changes) if changes else mission


def run_one(mission_path: str, variant: str, seed: int, duration_s: float) -> dict:
    import numpy as np

    from companion.config import load_mission

    mission = variant_mission(load_mission(mission_path), variant)
    planner = make_planner(mission, variant_spec(variant)[0], np.random.default_rng(seed))
    return evaluate(mission, sample_path(planner, duration_s))


def flat(result: dict) -> dict[str, float]:
    out = {k: result[k] for k in METRICS if k in result}
    out["all_visited"] = float(result["all_visited"])
    for h, v in result["forecast_error_ratio"].items():
        out[f"forecast_{h}"] = v
    return out


def summarise(runs: list[dict]) -> dict[str, dict[str, float]]:
    import numpy as np

    rows = [flat(r) for r in runs]
    out = {}
    for key in METRICS:
        values = np.array([r[key] for r in rows if r.get(key) is not None], dtype=float)
        if values.size:
            out[key] = {"mean": round(float(values.mean()), 3), "min": round(float(values.min()), 3),
                        "max": round(float(values.max()), 3)}
    return out


def run(args: argparse.Namespace) -> int:
    require("report", "compare")
    for name, value, low in (("--duration", args.duration, 0), ("--seeds", args.seeds, 0),
                             ("--workers", args.workers, 0)):
        if not value > low:
            print(f"chaos-patrol: compare: {name}: must be > 0, got {value:g}", file=sys.stderr)
            return 2
    from companion.config import load_mission

    mission = load_mission(args.mission)
    variants = []
    for variant in variants_of(args.dial):
        try:
            variant_mission(mission, variant)
            variants.append(variant)
        except MissionError as exc:
            print(f"skipping {variant}: {exc.rule}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results: dict[str, list[dict]] = {v: [] for v in variants}
    jobs = [(v, seed) for v in variants for seed in range(1, args.seeds + 1)]
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from tqdm import tqdm  # only when it runs, so that `chaos-patrol --help` stays quick

    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = {pool.submit(run_one, args.mission, v, seed, args.duration): v for v, seed in jobs}
        for future in tqdm(as_completed(futures), total=len(futures), desc="compare", unit="run",
                           disable=not sys.stderr.isatty()):
            results[futures[future]].append(future.result())
    summary = {v: summarise(runs) for v, runs in results.items()}
    (out / "compare.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    table = markdown_table(summary)
    (out / "compare.md").write_text(f"{mission.name}: {args.seeds} seeds of {args.duration:g} s at "
                                    f"{mission.speed_m_s:g} m/s, mean (min-max)\n\n{table}", encoding="utf-8")
    title = f"{mission.name}: {args.seeds} seeds of {args.duration:g} s"
    if args.dial is None:
        plot_compare(out / "compare.png", summary, title)
    else:
        plot_trade_off(out / "compare.png", summary, args.dial, title)
    print(table)
    print(f"wrote {out / 'compare.json'}, {out / 'compare.md'}, {out / 'compare.png'}")
    return 0


def _cell(stats: dict, key: str, fmt: str) -> str:
    s = stats.get(key)
    if s is None:
        return "-"
    return f"{s['mean']:{fmt}} ({s['min']:{fmt}}-{s['max']:{fmt}})"


def markdown_table(summary: dict) -> str:
    lines = ["| strategy | every POI visited | worst idleness (s) | mean idleness (s) | visit entropy (bits) "
             "| 30 s forecast error / no skill | coverage | farthest from a POI (m) |",
             "|---|---|---|---|---|---|---|---|"]
    for v, s in summary.items():
        visited = f"{100 * s['all_visited']['mean']:.0f} % of runs"
        lines.append(f"| {v} | {visited} | {_cell(s, 'worst_idle_s', '.0f')} | {_cell(s, 'mean_idle_s', '.0f')} | "
                     f"{_cell(s, 'entropy_rate_bits', '.2f')} | {_cell(s, 'forecast_30', '.2f')} | "
                     f"{_cell(s, 'coverage', '.2f')} | {_cell(s, 'farthest_from_poi_m', '.0f')} |")
    return "\n".join(lines) + "\n"


def plot_compare(png: Path, summary: dict, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(9, 6))
    for v, s in summary.items():
        x, y = s["forecast_30"], s["worst_idle_s"]
        ax.errorbar(x["mean"], y["mean"], xerr=[[x["mean"] - x["min"]], [x["max"] - x["mean"]]],
                    yerr=[[y["mean"] - y["min"]], [y["max"] - y["mean"]]], capsize=3, label=v,
                    fmt="o" if VARIANTS[v][0] == "chaotic" else "s", mfc=None if VARIANTS[v][0] == "chaotic" else "none")
    ax.set_xlabel("30 s forecast error / no skill (higher: harder to predict)")
    ax.set_ylabel("worst idleness (s; lower: every POI watched more often)")
    ax.set_title(f"{title} (bars: min-max over seeds)", fontsize=10)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


def plot_trade_off(png: Path, summary: dict, dial: tuple[float, ...], title: str) -> None:
    """Worst and mean idleness (rows) against visit entropy and the 30 s forecast error (columns): the dial's
    settings as a curve labelled with their watchfulness, the other variants as points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    fig, axes = plt.subplots(2, 2, figsize=(13, 9), sharex="col", sharey="row")
    curve = {dial_variant(w): w for w in dial if dial_variant(w) in summary}
    axis_labels = {"entropy_rate_bits": "visit entropy (bits; higher: next POI harder to guess)",
                   "forecast_30": "30 s forecast error / no skill (higher: harder to predict)",
                   "worst_idle_s": "worst idleness (s; lower: watched more often)",
                   "mean_idle_s": "mean idleness (s)"}
    for row, y_key in enumerate(("worst_idle_s", "mean_idle_s")):
        for col, x_key in enumerate(("entropy_rate_bits", "forecast_30")):
            ax = axes[row][col]
            # A run too short for a measure (the 30 s forecast needs minutes of past) leaves its point out.
            drawn = [v for v in summary if x_key in summary[v] and y_key in summary[v]]
            points = [(w, summary[v][x_key]["mean"], summary[v][y_key]["mean"]) for v, w in curve.items()
                      if v in drawn]
            ax.plot([x for _, x, _ in points], [y for _, _, y in points], "-", color="black", lw=1.2, zorder=1)
            for v in drawn:
                x, y = summary[v][x_key], summary[v][y_key]
                on_curve = v in curve
                ax.errorbar(x["mean"], y["mean"], xerr=[[x["mean"] - x["min"]], [x["max"] - x["mean"]]],
                            yerr=[[y["mean"] - y["min"]], [y["max"] - y["mean"]]], capsize=2, lw=0.6,
                            fmt="o" if on_curve else "s", color="black" if on_curve else None,
                            mfc=None if on_curve else "none", label=None if on_curve else v, zorder=2)
            for w, x, y in points:
                ax.annotate(f"{w:g}", (x, y), textcoords="offset points", xytext=(5, 4), fontsize=8)
            ax.set_yscale("log")  # from the tour's minute to the paper's half hour
            ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            ax.yaxis.set_major_formatter(ScalarFormatter())
            ax.yaxis.set_minor_formatter(NullFormatter())
            ax.grid(True, which="both", lw=0.3)
            if row == 1:
                ax.set_xlabel(axis_labels[x_key])
            if col == 0:
                ax.set_ylabel(axis_labels[y_key])
    axes[0][0].plot([], [], "o-", color="black", label="maxent at the watchfulness marked")
    axes[0][0].legend(fontsize=8, loc="best")
    fig.suptitle(f"{title}: watched more often (down) against harder to predict (right); bars: min-max over "
                 f"seeds", fontsize=10)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)
