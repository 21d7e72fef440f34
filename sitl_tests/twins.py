"""A course driven by the real autopilot and by its mock twin, and the two compared.

The real run is `chaos-patrol run` against ArduPilot or PX4 SITL (sitl_tests.real_sitl) at real time; the twin
is `chaos-patrol sim` on the same mission file, whose `[sim]` section gives the mock the same world, sensors
and frame, in lockstep. Both are judged by sitl_tests.courses.figures from their own track.csv.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from sitl_tests import courses, real_sitl
from sitl_tests.daemon_process import DaemonProcess

# How closely a twin must agree with the real run (the targets).
SHARE_TOLERANCE = 0.25  # relative, on time avoiding and distance driven
METRES_TOLERANCE_M = 0.3  # absolute, on closest approach and cross-track p95


@dataclass(frozen=True)
class Scenario:
    course: str  # "posts" | "open"
    frame: str  # "ackermann" | "skid"
    sensors: str = "rangefinder"  # "rangefinder" | "proximity" (ArduPilot's 360 degree lidar)
    autopilot: str = "ardupilot"

    @property
    def label(self) -> str:
        obstacles = f", {self.sensors}" if self.course == "posts" else ""
        return f"{self.autopilot} {self.frame}, {self.course}{obstacles}"


def mission_for(scenario: Scenario, path: Path, seed: int, log_dir: Path) -> Path:
    return courses.course_mission(path, scenario.course, frame=scenario.frame, sensors=scenario.sensors, seed=seed,
                                  autopilot=scenario.autopilot, log_dir=log_dir)


def sitl_start(scenario: Scenario) -> tuple:
    """(start function, its keyword arguments) for the scenario's SITL."""
    if scenario.autopilot == "px4":
        return real_sitl.start_px4, {}
    model = "rover" if scenario.frame == "ackermann" else "rover-skid"
    params, args = {}, ()
    if scenario.course == "posts":
        if scenario.sensors == "proximity":
            params, args = real_sitl.LIDAR_360, real_sitl.LIDAR_ARGS
        else:
            params = real_sitl.FORWARD_RANGEFINDER
    return real_sitl.start_ardupilot, {"model": model, "params": params, "args": args}


def run_real(scenario: Scenario, seed: int, duration_s: float, work: Path, start=None) -> courses.CourseFigures:
    """`chaos-patrol run` on the real SITL for duration_s of wall time, then SIGTERM. `start(fn, **kwargs)`
    starts the SITL (the tier's fixture, which stops it and checks nothing is left); by default it is
    started here and stopped at the end."""
    work.mkdir(parents=True, exist_ok=True)
    fn, kwargs = sitl_start(scenario)
    sitl = start(fn, **kwargs) if start is not None else fn(work, **kwargs)
    try:
        mission = mission_for(scenario, work / "mission.toml", seed, work / "logs")
        with DaemonProcess(mission, sitl.daemon_url, scenario.autopilot, work) as daemon:
            deadline = time.monotonic() + duration_s
            while time.monotonic() < deadline:
                sitl.check()
                assert daemon.running(), f"the daemon exited early:\n{daemon.log()[-2000:]}"
                time.sleep(0.5)
            code = daemon.stop()
        assert code == 0, f"the daemon exited {code}:\n{daemon.log()[-2000:]}"
    finally:
        if start is None:
            sitl.stop()
    return courses.figures(daemon.run_dir(work / "logs"), _obstacles(scenario))


def run_twin(scenario: Scenario, seed: int, duration_s: float, work: Path) -> courses.CourseFigures:
    """`chaos-patrol sim` of the same mission against the mock, in lockstep."""
    work.mkdir(parents=True, exist_ok=True)
    mission = mission_for(scenario, work / "mission.toml", seed, work / "logs")
    out = work / "sim"
    subprocess.run([sys.executable, "-m", "companion.cli", "sim", str(mission), "--duration", f"{duration_s:g}",
                    "--personality", scenario.autopilot, "--out", str(out)], check=True, capture_output=True)
    return courses.figures(out, _obstacles(scenario))


def _obstacles(scenario: Scenario) -> list[tuple[float, float]] | None:
    return courses.posts_in_fence() if scenario.course == "posts" else None


ROWS = (("distance driven", "distance_m", "{:.0f} m"), ("time avoiding", "share_avoiding", "{:.0%}"),
        ("closest to a post's edge", "closest_edge_m", "{:.2f} m"),
        ("cross-track median", "cross_track_median_m", "{:.2f} m"), ("cross-track p95", "cross_track_p95_m", "{:.2f} m"),
        ("visits", "visits", "{}"), ("mean speed patrolling", "mean_patrol_speed_m_s", "{:.2f} m/s"),
        ("longest stall", "longest_stall_s", "{:.0f} s"), ("time to arm", "time_to_arm_s", "{:.1f} s"))


def disagreements(real: courses.CourseFigures, twin: courses.CourseFigures) -> list[str]:
    """Where the twin is further from the real run than the targets allow."""
    out = []
    for name in ("share_avoiding", "distance_m"):
        r, m = getattr(real, name), getattr(twin, name)
        if abs(m - r) > SHARE_TOLERANCE * max(abs(r), 1e-9):
            out.append(f"{name}: real {r:.3g}, mock {m:.3g} (more than {SHARE_TOLERANCE:.0%} apart)")
    for name in ("closest_edge_m", "cross_track_p95_m"):
        r, m = getattr(real, name), getattr(twin, name)
        if math.isfinite(r) and math.isfinite(m) and abs(m - r) > METRES_TOLERANCE_M:
            out.append(f"{name}: real {r:.2f} m, mock {m:.2f} m (more than {METRES_TOLERANCE_M} m apart)")
    return out


def table(rows: list[tuple[Scenario, courses.CourseFigures, courses.CourseFigures]]) -> str:
    """A markdown table: one column pair (real | mock) per scenario."""
    head = "| | " + " | ".join(f"{s.label}: real | mock" for s, _, _ in rows) + " |"
    rule = "|---|" + "---|---|" * len(rows)
    lines = [head, rule]
    for title, field, fmt in ROWS:
        cells = []
        for _, real, twin in rows:
            for f in (real, twin):
                value = getattr(f, field)
                cells.append("-" if isinstance(value, float) and not math.isfinite(value) else fmt.format(value))
        lines.append(f"| {title} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
