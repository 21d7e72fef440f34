"""The courses the real-autopilot tier and its mock twins drive, and the figures both are judged by.

The posts course is ArduPilot SITL's own grid of 1 m posts (sitl_tests.real_sitl): two POIs 11 m apart with
a post on their midpoint, in a 28 x 34 m fence. Its mission carries the same posts as a `[sim]` world, so
that `chaos-patrol sim` (the mock twin) drives the course the real autopilot's range sensors see. The open
course is the same fence without obstacles or range sensors.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from sitl_tests import tracking

POSTS_ORIGIN = (51.8752066, 14.6487830)  # where ArduPilot SITL centres its post grid (SITL.cpp, post_origin)
POST_RADIUS_M = 1.0
FENCE_ENU = [(-12.0, -14.0), (16.0, -14.0), (16.0, 20.0), (-12.0, 20.0)]
CONTACT_M = 0.3  # a pass closer than this to a post's edge counts as touching it (the body's half width)
STALL_PROGRESS_M = 1.0
MIN_MOVING_M_S = 0.05


def posts_in_fence() -> list[tuple[float, float]]:
    """The grid's posts (east, north centres) that reach into the fence: all the course has."""
    e0, n0 = min(e for e, _ in FENCE_ENU), min(n for _, n in FENCE_ENU)
    e1, n1 = max(e for e, _ in FENCE_ENU), max(n for _, n in FENCE_ENU)
    return [(10.0 * j + 2.0, 10.0 * i + 3.0) for i in range(-10, 10) for j in range(-10, 10)
            if e0 - POST_RADIUS_M < 10.0 * j + 2.0 < e1 + POST_RADIUS_M
            and n0 - POST_RADIUS_M < 10.0 * i + 3.0 < n1 + POST_RADIUS_M]


MISSION = """\
# {title}
[mission]
name = "{name}"
speed_m_s = 1.0
visit_radius_m = 2.0
seed = {seed}
origin = {{ lat = {lat}, lon = {lon}, alt_m = 50.0 }}

[[poi]]
name = "A"
east_m = 2.0
north_m = -2.5

[[poi]]
name = "B"
east_m = 2.0
north_m = 8.5

[schedule]
kind = "ring"
cell_time_s = "auto"

[fence]
polygon_enu = [{fence}]
margin_m = 1.0

[vehicle]
autopilot = "{autopilot}"
setpoint_rate_hz = 10.0
arm = true
engage = "switch"
log_dir = "{log_dir}"
{vehicle_extra}
{obstacles}
[sim]
home = {{ lat = {lat}, lon = {lon}, alt_m = 50.0 }}
frame = "{frame}"
{sim_world}
"""

OBSTACLES = """[obstacles]
trigger_distance_m = 2.5
clear_distance_m = 4.5
sector_deg = 60.0
"""


def course_mission(path: Path, course: str, frame: str = "ackermann", sensors: str = "rangefinder",
                   seed: int = 8, autopilot: str = "ardupilot", log_dir: str | Path = "logs",
                   vehicle_extra: str = "") -> Path:
    """Write the mission of `course` ("posts" or "open") for a `frame` rover ("ackermann" or "skid")."""
    posts = course == "posts"
    world = ""
    if posts:
        circles = ", ".join(f"{{ circle_enu = [{e}, {n}, {POST_RADIUS_M}] }}" for e, n in posts_in_fence())
        world = f'sensors = "{sensors}"\nobstacles = [{circles}]'
    title = ("ArduPilot SITL's grid of 1 m posts (a post on the A-B midpoint), seen by "
             f"{'one forward rangefinder' if sensors == 'rangefinder' else 'a 360 degree lidar'}"
             if posts else "Open ground: the posts course's fence and POIs, no obstacles")
    text = MISSION.format(title=title, name=f"sitl-{course}", seed=seed, lat=POSTS_ORIGIN[0], lon=POSTS_ORIGIN[1],
                          fence=", ".join(f"[{e}, {n}]" for e, n in FENCE_ENU), autopilot=autopilot,
                          log_dir=str(log_dir), vehicle_extra=vehicle_extra, obstacles=OBSTACLES if posts else "",
                          frame=frame, sim_world=world)
    path.write_text(text, encoding="utf-8")
    return path


@dataclass
class CourseFigures:
    """What a run of a course did, from the daemon's own track.csv (the autopilot's reported positions)."""

    duration_s: float  # patrolling or avoiding
    distance_m: float
    share_avoiding: float
    closest_edge_m: float  # closest approach of the rover's centre to a post's edge (inf in open ground)
    passes_within_contact: int  # separate passes closer than CONTACT_M to a post's edge
    cross_track_median_m: float
    cross_track_p95_m: float
    visits: dict[str, int]
    time_to_arm_s: float  # from the daemon's start to the first armed row
    mean_patrol_speed_m_s: float
    longest_stall_s: float  # longest time within STALL_PROGRESS_M of where a stretch began

    def as_row(self) -> dict:
        return asdict(self)


def figures(run_dir: Path, obstacles: list[tuple[float, float]] | None = None) -> CourseFigures:
    rows = _rows(run_dir / "track.csv")
    summary = json.loads((run_dir / "summary.json").read_text(encoding="utf-8"))
    active = [r for r in rows if r["state"] in ("patrolling", "avoiding") and r["east_m"]]
    pts = np.array([(float(r["t_s"]), float(r["east_m"]), float(r["north_m"]), float(r["speed_m_s"]))
                    for r in active]) if active else np.zeros((0, 4))
    states = summary["time_in_state_s"]
    patrol_s, avoid_s = states.get("patrolling", 0.0), states.get("avoiding", 0.0)
    closest, passes = math.inf, 0
    if obstacles and len(pts):
        centres = np.array(obstacles)
        edge = np.sqrt(((pts[:, None, 1:3] - centres[None]) ** 2).sum(axis=2)).min(axis=1) - POST_RADIUS_M
        closest = float(edge.min())
        inside = edge < CONTACT_M
        passes = int(np.count_nonzero(inside[1:] & ~inside[:-1]) + int(inside[0]))
    errors = tracking.settled_errors_m(run_dir / "track.csv", tracking.SETTLE_S)
    med, p95 = tracking.summary(errors) if len(errors) else (math.nan, math.nan)
    patrol_rows = [float(r["speed_m_s"]) for r in rows if r["state"] == "patrolling" and r["speed_m_s"]]
    armed = [float(r["t_s"]) for r in rows if r["armed"] == "1"]
    return CourseFigures(
        duration_s=patrol_s + avoid_s, distance_m=float(summary["distance_m"]),
        share_avoiding=avoid_s / (patrol_s + avoid_s) if patrol_s + avoid_s else math.nan,
        closest_edge_m=closest, passes_within_contact=passes, cross_track_median_m=med, cross_track_p95_m=p95,
        visits={name: p["visits"] for name, p in summary["pois"].items()},
        time_to_arm_s=armed[0] - float(rows[0]["t_s"]) if armed else math.nan,
        mean_patrol_speed_m_s=float(np.mean(patrol_rows)) if patrol_rows else math.nan,
        longest_stall_s=_longest_stall_s(pts))


def _rows(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        return [r for r in csv.DictReader(fh) if not r["event"]]


def _longest_stall_s(pts: np.ndarray) -> float:
    longest, since = 0.0, None
    for t, e, n, _ in pts:
        if since is None or math.hypot(e - since[1], n - since[2]) > STALL_PROGRESS_M:
            since = (t, e, n)
        longest = max(longest, t - since[0])
    return longest
