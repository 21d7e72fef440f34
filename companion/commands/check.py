"""`chaos-patrol check MISSION [MISSION ...]`: validate a mission and print its POIs, cells and schedule; given the
missions of a fleet's rovers, also that they patrol one mission as one fleet."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from companion.config import Mission


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "check", help="validate a mission file and print its POIs, cells and schedule",
        description="Validate a mission file and print what the patrol will use: the POIs in lat/lon and in "
                    "metres from the origin, the cells with the bound of eq. (2.8) on their time, and the "
                    "schedule. A bad file gets one line naming the key and the rule, and exit code 2. Given "
                    "the mission files of a fleet's rovers, each is checked, and then that they patrol the "
                    "same POIs and fence with the same [fleet] members, each rover with a system id of its own.")
    p.add_argument("mission", nargs="+", help="mission file (TOML), e.g. config/fig10-five-pois.toml; several: "
                                              "the missions of one fleet's rovers")
    return p


def run(args: argparse.Namespace) -> int:
    from companion.config import load_mission

    missions = [load_mission(path) for path in args.mission]
    if len(missions) > 1:
        check_fleet(missions)
    for i, m in enumerate(missions):
        if i:
            print()
        if len(missions) > 1:
            print(f"== {m.path}")
        _describe(m)
    return 0


def check_fleet(missions: list[Mission]) -> None:
    """The missions of one fleet's rovers: each with [fleet], all with the same POIs and fence (the mission
    digest) and the same members, and each rover's system id (vehicle.system_id) given once. Raises
    MissionError naming the first file that disagrees with the first one."""
    from companion.errors import MissionError
    from companion.fleet import mission_digest

    first = missions[0]
    owners: dict[int, str] = {}
    for m in missions:
        if m.fleet is None:
            raise MissionError(m.path, "fleet", f"is required to check it with {len(missions) - 1} other mission(s) "
                                                f"as one fleet")
        if m is not first:
            theirs, ours = mission_digest(m), mission_digest(first)
            if theirs != ours:
                raise MissionError(m.path, "poi", f"the POIs or the fence differ from {first.path}'s (mission "
                                                  f"digest {theirs:#010x}, not {ours:#010x}): one fleet patrols "
                                                  f"one mission")
            if m.fleet.system_ids != first.fleet.system_ids:
                raise MissionError(m.path, "fleet.system_ids", f"{list(m.fleet.system_ids)} differ from "
                                                               f"{first.path}'s {list(first.fleet.system_ids)}")
        own = m.vehicle.system_id
        if own is None:
            raise MissionError(m.path, "vehicle.system_id", "is required to tell the fleet's rovers apart")
        if own in owners:
            raise MissionError(m.path, "vehicle.system_id", f"{own} is {owners[own]}'s too: every rover needs a "
                                                            f"system id of its own")
        owners[own] = m.path


def _describe(m: Mission) -> None:
    from companion.cells import (AUTO_SYNTHETIC_NAME, EQ_2_8_FACTOR, auto_margin, build_cells, cell_time_s,
                                 distance_m, min_cell_time_s, needs_auto_synthetic)

    print(f"mission {m.name!r}: speed {m.speed_m_s:g} m/s, visit radius {m.visit_radius_m:g} m, "
          f"seed {'fresh entropy every run' if m.seed is None else m.seed}")
    print(f"origin lat {m.origin.lat_deg:.7f} lon {m.origin.lon_deg:.7f} alt {m.origin.alt_m:g} m")
    print()
    print(f"{'POI':<14} {'lat':>12} {'lon':>12} {'east_m':>9} {'north_m':>9}  kind")
    for p in m.pois:
        print(f"{p.name:<14} {p.lat_deg:12.7f} {p.lon_deg:12.7f} {p.east_m:9.2f} {p.north_m:9.2f}  "
              f"{'synthetic' if p.synthetic else 'real'}")
    if needs_auto_synthetic(m):
        low, high = m.schedule.synthetic_distance_m
        print(f"{AUTO_SYNTHETIC_NAME:<14} {'':>12} {'':>12} {'':>9} {'':>9}  synthetic, placed {low:g}-{high:g} m "
              f"away at a random bearing{' inside the fence' if m.fence and m.fence.fenced else ''}, moved at every cell start")
    print()
    chosen = "auto" if m.schedule.cell_time_s is None else f"{m.schedule.cell_time_s:g} s"
    print(f"cells (cell time {chosen}; bound of eq. 2.8 = {EQ_2_8_FACTOR:g} x dist / speed"
          f"{f'; auto = {auto_margin(m):g} x bound' if m.schedule.cell_time_s is None else ''}):")
    print(f"{'cell':<28} {'dist_m':>8} {'mu_m':>7} {'min_s':>8} {'time_s':>8}")
    for a, b in build_cells(m):
        time_s = cell_time_s(m, a, b)
        far = " (at most)" if b.name == AUTO_SYNTHETIC_NAME else ""
        print(f"{a.name + '-' + b.name:<28} {distance_m(a, b):8.2f} {distance_m(a, b) / 2:7.2f} "
              f"{min_cell_time_s(a, b, m.speed_m_s):8.1f} {time_s:8.1f}{far}")
    print()
    kind = m.schedule.kind
    cells = build_cells(m)
    if kind == "random" and len(cells) > 1:
        order = "each next cell drawn at random among the cells sharing one POI with the current one"
    elif kind == "maxent" and len(cells) > 1:
        order = ("each next cell holds the POI the rover is at, drawn from the maximum-entropy chain over cells "
                 "tilted towards the POI that has waited longest")
    else:
        order = " -> ".join(f"{a.name}-{b.name}" for a, b in cells) + " -> (repeat)"
    ends = ("" if m.schedule.cell_end == "time" else
            f"; a cell also ends once both its POIs were visited {m.schedule.visits_per_cell} times")
    print(f"schedule {kind}: {order}{ends}")
    if m.schedule.watchfulness is not None:
        print(_watchfulness(m))
    if not needs_auto_synthetic(m):
        print(_return_times(m))
    print(f"chaos: {' / '.join(m.chaos.order)} segments of {m.chaos.segment_time_s[0]:g}-"
          f"{m.chaos.segment_time_s[1]:g} s, lateral scale {m.chaos.lateral_scale:g}")
    if m.fence and m.fence.fenced:
        print(f"fence: {len(m.fence.polygon_enu)} vertices, margin {m.fence.margin_m:g} m")
    for zone in m.fence.keep_outs if m.fence else ():
        if zone.circle_enu is not None:
            e, n, r = zone.circle_enu
            shape = f"circle of {r:g} m round ({e:.2f}, {n:.2f})"
        else:
            shape = f"polygon of {len(zone.polygon_enu)} vertices"
        print(f"keep-out {zone.name!r}: {shape}, margin {zone.margin_m:g} m")
    if m.fleet is not None:
        from companion.fleet import mission_digest

        own = "" if m.vehicle.system_id is None else f", this rover {m.vehicle.system_id}"
        print(f"fleet: system ids {', '.join(map(str, m.fleet.system_ids))}{own}; separation "
              f"{m.fleet.separation_m:g} m, a member silent {m.fleet.silence_s:g} s leaves the picture; mission "
              f"digest {mission_digest(m):#010x}")


def _watchfulness(m: Mission) -> str:
    """What the dial's setting does on this mission."""
    from companion.cells import idle_tilt, overdue_s

    dial = m.schedule.watchfulness
    if not dial.seeks:
        return (f"watchfulness {dial.level:g}: the paper's method, every cell lasts its time and the draw is the "
                f"maximum-entropy chain untilted")
    budget_s = overdue_s(m)
    ends = "" if budget_s is None else (f", a cell ends once it has seen both its POIs while another has waited "
                                        f"{budget_s:.0f} s")
    return f"watchfulness {dial.level:g}: idleness tilt {idle_tilt(m):g}, every cell steers for its POIs{ends}"


def _return_times(m: Mission) -> str:
    """The schedule's mean time from one stretch of cells holding a POI to the next, per POI."""
    import numpy as np

    from companion.cells import cell_chain, cell_time_s
    from companion.maxent import expected_return_s

    cells, chain = cell_chain(m)
    hold = np.array([cell_time_s(m, a, b) for a, b in cells])
    times = ", ".join(f"{p.name} {expected_return_s(chain, hold, np.array([p in c for c in cells])):.0f} s"
                      for p in m.pois)
    notes = []
    if m.schedule.kind == "maxent":
        notes.append("before the idleness tilt, which shortens the longest waits")
    if m.schedule.cell_end == "visits":
        notes.append(f"an upper bound: cells end once both POIs were visited {m.schedule.visits_per_cell} times")
    return f"expected return time per POI: {times}" + (f" ({'; '.join(notes)})" if notes else "")
