"""The obstacle worlds the avoidance is judged in, and one lockstep run of the daemon in one of them.

Two POIs, A and B 10 m apart, patrolled as in Figure 12, in a 44 x 32 m fenced yard; the rover boots at
A (the mission origin) and the obstacles are given about the midpoint of A and B: a 1 m post on
the A-B line; a 2 m box at the midpoint; a wall across the line; a corridor along it; a dead end (a U
open towards A, its back wall 2.7 m short of B); and "boxed in", where walls close round the rover a while
after the start and one side opens again once it has held for a while. Shared by the tests
(sitl_tests/test_obstacle_worlds.py) and the benchmark (bench/bench_obstacle_worlds.py).

The ArduPilot mock runs in lockstep; the PX4 mock runs over loopback UDP through mavsdk (as `sim` runs
it), paced at a speedup of the wall clock, since mavsdk streams its setpoints on the wall clock.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from sitl_tests.daemon_harness import LockstepRun, SocketRun, events, read_track
from sitl_tests.mock_rover import Circle, Polygon, World


def _rect(e0: float, n0: float, e1: float, n1: float) -> Polygon:
    return Polygon([(e0, n0), (e1, n0), (e1, n1), (e0, n1)])


WORLDS: dict[str, list] = {
    "post": [Circle(0.0, 0.0, 0.5)],
    "box": [_rect(-1.0, -1.0, 1.0, 1.0)],
    "wall": [_rect(-0.2, -9.0, 0.2, 4.0)],
    "corridor": [_rect(-3.5, 2.5, 3.5, 2.8), _rect(-3.5, -2.8, 3.5, -2.5)],
    "dead_end": [_rect(-2.0, 2.5, 2.3, 2.8), _rect(-2.0, -2.8, 2.3, -2.5), _rect(2.0, -2.8, 2.3, 2.8)],
    "boxed_in": [],
}
FRAMES = ("skid", "ackermann")
PERSONALITIES = ("ardupilot", "px4")
SENSORS = ("rangefinder", "rangefinders", "proximity", "obstacle_distance")
# What a PX4 rover would carry: PX4 streams every distance sensor as DISTANCE_SENSOR with its orientation
# and field of view, and its fused obstacle map as a 72 x 5 degree OBSTACLE_DISTANCE; the proximity layout
# (ids 10-17, one 45 degree sector each) is ArduPilot's AP_Proximity alone. "default" is the PX4 mock's own:
# a forward DISTANCE_SENSOR and the OBSTACLE_DISTANCE.
PX4_SENSORS = ("rangefinder", "rangefinders", "default", "obstacle_distance")
LAYOUTS = {"ardupilot": SENSORS, "px4": PX4_SENSORS}
# Simulated seconds per wall second for PX4 through mavsdk. At x10 (the most `sim` allows) on two cores shared with other
# work, 100 ms of wall time without a position message - a simulated second, the daemon's limit - came 1-10
# times in every ten-minute run (60 in 12 runs), and each time the patrol stopped as for a stale position
# and dropped the avoidance it was in; at x5, once in 12 runs.
PX4_SPEEDUP = 5.0
# The PX4 mock's car turns no tighter than 0.49 m (SIH's wheelbase and steering lock), and the PX4 adapter's
# arc is a velocity ahead of the nose that PX4 steers to on full lock; with the mission format's 1.5 m the
# avoidance judged arcs the car does not drive and, unable to reverse, stood in front of obstacles for good.
PX4_TURN_RADIUS_M = 0.6
BOX_CLOSES_S = 90.0  # boxed_in: the walls close round the rover this long after the start ...
BOX_HALF_M = 2.0  # ... as a square this far from it on each side (inside face) ...
OPEN_AFTER_HOLD_S = 20.0  # ... and the side it faces opens this long after it started holding ...
OPEN_SEEN_M = 8.0  # ... far enough for its forward sensor to see the way out
MIDPOINT_EAST_M = 5.0  # A is the origin, B 10 m east
PROGRESS_M = 1.0  # the rover counts as making progress once this far from where it was
STALL_LIMIT_S = 60.0

MISSION = """\
[mission]
name = "world-{world}"
speed_m_s = 1.0
visit_radius_m = 2.0
seed = {seed}
origin = {{ lat = 44.4268, lon = 26.1025, alt_m = 80.0 }}

[[poi]]
name = "A"
east_m = 0.0
north_m = 0.0

[[poi]]
name = "B"
east_m = 10.0
north_m = 0.0

[schedule]
kind = "chain"
cell_time_s = "auto"

[fence]
polygon_enu = [[-17.0, -16.0], [27.0, -16.0], [27.0, 16.0], [-17.0, 16.0]]
margin_m = 2.0

[vehicle]
arm = true
engage = "switch"
{turn_radius}
[obstacles]
boxed_in_s = {boxed_in_s}

{keep_outs}
[sim]
{sensors}obstacles = [{obstacles}]
"""
# How a world's obstacles reach the mission: "undeclared" (met by the range sensors alone), "declared" (also
# each as a [[keep_out]] of the same shape), or "open" (none: the open ground the others are judged against).
GROUNDS = ("undeclared", "declared", "open")


def layout_for(personality: str, seed: int) -> str:
    """The sensor layout seed `seed` carries: the personality's layouts in turn."""
    layouts = LAYOUTS[personality]
    return layouts[seed % len(layouts)]


def _toml_obstacle(o) -> str:
    """The obstacle in mission coordinates (about A, the origin)."""
    if isinstance(o, Circle):
        return f"{{ circle_enu = [{o.east_m + MIDPOINT_EAST_M}, {o.north_m}, {o.radius_m}] }}"
    return "{ polygon_enu = [" + ", ".join(f"[{e + MIDPOINT_EAST_M}, {n}]" for e, n in o.vertices_enu) + "] }"


def _toml_keep_out(o, margin_m: float | None) -> str:
    shape = _toml_obstacle(o)[2:-2]  # the same key and value, as a [[keep_out]] table
    margin = "" if margin_m is None else f"margin_m = {margin_m}\n"
    return f"[[keep_out]]\n{shape}\n{margin}"


def write_mission(path: Path, world: str, seed: int, sensors: str, boxed_in_s: float = 60.0,
                  turn_radius_m: float | None = None, ground: str = "undeclared",
                  keep_out_margin_m: float | None = None) -> Path:
    """The world's mission; turn_radius_m: [vehicle] turn_radius_m (None: the mission format's default);
    ground: one of GROUNDS; keep_out_margin_m: the declared keep-outs' margin_m (None: the fence's)."""
    sensors_line = "" if sensors == "default" else f'sensors = "{sensors}"\n'
    turn_radius = "" if turn_radius_m is None else f"turn_radius_m = {turn_radius_m}\n"
    obstacles = [] if ground == "open" else WORLDS[world]
    keep_outs = "".join(_toml_keep_out(o, keep_out_margin_m) for o in obstacles) if ground == "declared" else ""
    path.write_text(MISSION.format(world=world, seed=seed, sensors=sensors_line, boxed_in_s=boxed_in_s,
                                   turn_radius=turn_radius, keep_outs=keep_outs,
                                   obstacles=", ".join(_toml_obstacle(o) for o in obstacles)),
                    encoding="utf-8")
    return path


def box_round(east_m: float, north_m: float) -> list[Polygon]:
    """Four walls, east, north, west and south of the point, BOX_HALF_M from it."""
    h, t = BOX_HALF_M, 0.3
    return [_rect(east_m + h, north_m - h - t, east_m + h + t, north_m + h + t),
            _rect(east_m - h - t, north_m + h, east_m + h + t, north_m + h + t),
            _rect(east_m - h - t, north_m - h - t, east_m - h, north_m + h + t),
            _rect(east_m - h - t, north_m - h - t, east_m + h + t, north_m - h)]


def open_ahead(walls: list[Polygon], truth) -> list[Polygon]:
    """The walls left once those the rover's nose points at are gone, so that even a single forward
    rangefinder sees the way open."""
    walls = list(walls)
    while walls:
        hits = [float(World([w]).raycast(truth.east_m, truth.north_m, [truth.yaw_rad], OPEN_SEEN_M)[0]) for w in walls]
        nearest = min(range(len(walls)), key=hits.__getitem__)
        if not hits[nearest] < OPEN_SEEN_M:
            break
        del walls[nearest]
    return walls


@dataclass
class WorldResult:
    world: str
    frame: str
    sensors: str
    seed: int
    duration_s: float
    contacts: int
    visits: dict[str, int]
    time_avoiding_s: float
    longest_stall_s: float  # longest time without PROGRESS_M of progress, boxed-in holds left out
    boxed_in: int  # boxed-in holds logged
    resumed: int  # ... and ways found open again
    boxed_in_texts: int  # STATUSTEXT lines saying so, as sent to the autopilot
    held_still: bool  # the rover stood still while it held
    personality: str = "ardupilot"
    contacts_at: list = field(default_factory=list)  # summary.json's: where, which obstacle (index, kind)
    out_of_control_s: float = 0.0  # time paused or with the link lost (PX4: an Offboard-loss failsafe, say)
    stale_positions: int = 0  # stops for a position stream gone stale: the wall clock's gaps over sockets
    longest_still_s: float = 0.0  # as longest_stall_s, holds counted: a rover that holds, resumes, and holds
    # again where it stood never gets anywhere, yet each hold leaves it out of the stall

    @property
    def share_avoiding(self) -> float:
        return self.time_avoiding_s / self.duration_s


def script(run, world: str, duration_s: float):
    """What happens in a world, as a script for LockstepRun.drive or SocketRun.drive: it yields the waits
    (seconds, until) and acts on the rover between them; returns whether the rover held still."""
    held_still = True
    if world == "boxed_in":
        yield BOX_CLOSES_S, None
        truth = run.rover.truth
        walls = box_round(truth.east_m, truth.north_m)
        run.rover.faults.replace_obstacles(walls)
        yield duration_s - BOX_CLOSES_S, lambda: run.log.summary()["events"].get("boxed_in", 0) > 0
        if run.log.summary()["events"].get("boxed_in", 0):
            start = (run.rover.truth.east_m, run.rover.truth.north_m)
            yield min(OPEN_AFTER_HOLD_S, duration_s - run.rover.now_s), None
            held_still = math.dist(start, (run.rover.truth.east_m, run.rover.truth.north_m)) < 0.1
            run.rover.faults.replace_obstacles(open_ahead(walls, run.rover.truth))
    yield max(duration_s - run.rover.now_s, 0.0), None
    return held_still


def run_world(world: str, frame: str, sensors: str, seed: int, duration_s: float, out: Path,
              boxed_in_s: float = 60.0, personality: str = "ardupilot", speedup: float | None = None,
              turn_radius_m: float | None = None, ground: str = "undeclared",
              keep_out_margin_m: float | None = None) -> WorldResult:
    """One run of the daemon in a world: in lockstep against the mock, or with `speedup` over loopback UDP
    at that many times the wall clock (PX4 through mavsdk). ground, keep_out_margin_m: as write_mission's."""
    out.mkdir(parents=True, exist_ok=True)
    mission = write_mission(out / "mission.toml", world, seed, sensors, boxed_in_s, turn_radius_m, ground,
                            keep_out_margin_m)
    if speedup is None:
        run = LockstepRun(mission, out, personality=personality, frame=frame)
    else:
        run = SocketRun(mission, out, duration_s, personality=personality, frame=frame, speedup=speedup)
    held_still = run.drive(script(run, world, duration_s))
    summary = run.finish()
    texts = sum(1 for _, _, text in run.rover.statustexts_heard if "boxed in" in text)
    rows = read_track(out / "track.csv")
    return WorldResult(world, frame, sensors, seed, duration_s, summary["contacts"],
                       {name: p["visits"] for name, p in summary["pois"].items()}, summary["time_avoiding_s"],
                       longest_stall_s(rows, boxed_in_s), len(events(rows, "boxed_in:")), len(events(rows, "boxed_in_clear")),
                       texts, held_still, personality, summary.get("contacts_at", []),
                       sum(summary["time_in_state_s"].get(state, 0.0) for state in ("paused", "link_lost")),
                       sum(1 for r in events(rows, "state: ") if "position stream stale" in r["event"]),
                       longest_stall_s(rows, boxed_in_s, holds_out=False))


def longest_stall_s(rows: list[dict], boxed_in_s: float, holds_out: bool = True) -> float:
    """The longest time the rover stayed within PROGRESS_M of where a stretch began, once patrolling, with
    the time it was boxed in left out (the hold and the ladder's boxed_in_s before it) unless not holds_out."""
    holding, hold_from = [], None
    for r in rows if holds_out else ():
        if r["event"].startswith("boxed_in:"):
            hold_from = float(r["t_s"]) - boxed_in_s
        elif r["event"].startswith("boxed_in_clear") and hold_from is not None:
            holding.append((hold_from, float(r["t_s"])))
            hold_from = None
    driven = [(float(r["t_s"]), float(r["east_m"]), float(r["north_m"])) for r in rows
              if not r["event"] and r["east_m"] and r["state"] in ("patrolling", "avoiding")]
    if hold_from is not None and driven:
        holding.append((hold_from, driven[-1][0]))
    longest, since = 0.0, None
    for t, e, n in driven:
        if since is None or math.hypot(e - since[1], n - since[2]) > PROGRESS_M:
            since = (t, e, n)
            continue
        held = sum(max(0.0, min(t, b) - max(since[0], a)) for a, b in holding)
        longest = max(longest, t - since[0] - held)
    return longest
