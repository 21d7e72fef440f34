"""The real `chaos-patrol run` process driving real ArduPilot Rover SITL and PX4 SITL on open ground.

Each test has a SITL of its own; the watcher link (sitl_tests.real_sitl) plays the pilot and records the
vehicle's ground truth, the daemon's own track.csv and summary.json say what it believed and did.
"""

from __future__ import annotations

import time

import pytest

from sitl_tests import courses, real_runs, real_sitl
from sitl_tests.daemon_process import DaemonProcess
from sitl_tests.real_runs import AP_GUIDED, AP_HOLD, AP_MANUAL, PX4_HOLD, PX4_HOLD_CMD, PX4_OFFBOARD, PX4_OFFBOARD_CMD

pytestmark = pytest.mark.real_sitl

# Per autopilot: how it is started, the control mode (custom_mode as HEARTBEAT reports it, and the DO_SET_MODE
# arguments that select it), the mode the pilot takes it with, the HOLD the daemon leaves it in, and the
# cross-track p95 bound. Measured on these SITLs after the first 3 s of each stretch: ArduPilot's car
# 0.35-0.78 m (it swings wide in tight curves at 1 m/s), PX4's SIH rover 0.13-0.25 m.
AUTOPILOTS = {
    "ardupilot": dict(start=real_sitl.start_ardupilot, control=AP_GUIDED, control_cmd=(AP_GUIDED,),
                      pilot=AP_MANUAL, pilot_cmd=(AP_MANUAL,), hold=AP_HOLD, p95_max_m=1.2),
    "px4": dict(start=real_sitl.start_px4, control=PX4_OFFBOARD, control_cmd=PX4_OFFBOARD_CMD,
                pilot=PX4_HOLD, pilot_cmd=PX4_HOLD_CMD, hold=PX4_HOLD, p95_max_m=0.6),
}
DRIVE_M = 12.0  # driven before the pilot takes over (enough patrol to judge its tracking)
OVERRIDE_S = 8.0  # the pilot keeps the rover this long
COAST_S = 5.0  # ArduPilot's MANUAL without sticks lets a car roll out (about 2 m from 1 m/s)
RESUMED_M = 3.0  # driven after the pilot gives control back


def modes_since(sitl, t_s: float) -> set[int]:
    """The modes the vehicle reported from t_s on (the one it was in then included)."""
    with sitl.lock:
        before = [m for t, m, _ in sitl.watch.modes if t <= t_s]
        after = {m for t, m, _ in sitl.watch.modes if t > t_s}
    return after | set(before[-1:])


@pytest.mark.parametrize("autopilot", list(AUTOPILOTS))
def test_open_ground_patrol_override_give_back_and_sigterm(start_sitl, tmp_path, autopilot):
    ap = AUTOPILOTS[autopilot]
    sitl = start_sitl(ap["start"])
    mission = courses.course_mission(tmp_path / "open.toml", "open", autopilot=autopilot, log_dir=tmp_path / "logs")
    with DaemonProcess(mission, sitl.daemon_url, autopilot, tmp_path / "logs") as daemon:
        # The daemon selects the control mode, arms (engage = "switch", arm = true) and patrols.
        sitl.wait(lambda: sitl.watch.mode == ap["control"] and sitl.watch.armed, 30.0,
                  f"the daemon taking control:\n{daemon.log()[-1500:]}")
        t_start = time.monotonic()
        sitl.wait(lambda: sitl.driven_m(t_start) > DRIVE_M, 20.0, f"{DRIVE_M:g} m of patrol")

        # The pilot takes over: the rover stops following the patrol and stays in the pilot's mode.
        sitl.set_mode(*ap["pilot_cmd"])
        t_pilot = time.monotonic()
        sitl.wait(lambda: sitl.watch.mode == ap["pilot"], 5.0, "the pilot's mode")
        t_seen = time.monotonic()
        time.sleep(OVERRIDE_S)
        assert modes_since(sitl, t_seen) == {ap["pilot"]}, "the mode changed while the pilot had the rover"
        assert sitl.watch.armed
        rolled_m = sitl.moved_m(t_pilot)
        if autopilot == "ardupilot":  # MANUAL with the sticks centred: the car rolls out and stands
            still_m = sitl.moved_m(t_pilot + COAST_S)
            assert rolled_m < 4.0 and still_m < 0.6, (
                f"the rover moved {rolled_m:.1f} m under the pilot ({still_m:.2f} m after {COAST_S:g} s)")
        else:
            # PX4's Hold holds one point (its POSITION_TARGET_GLOBAL_INT), which an Ackermann car that has
            # rolled past it loops back round (seen at 2.2 m/s): it stays near it, not on the patrol.
            with sitl.lock:
                held = {(lat, lon) for t, lat, lon in sitl.watch.targets if t > t_seen}
            assert len(held) == 1, f"PX4's own target moved while in Hold: {sorted(held)}"
            assert rolled_m < 8.0, f"the rover went {rolled_m:.1f} m from where the pilot took it"

        # The pilot gives control back, armed: the patrol resumes and the rover moves again.
        sitl.set_mode(*ap["control_cmd"])
        t_back = time.monotonic()
        sitl.wait(lambda: sitl.driven_m(t_back) > RESUMED_M, 15.0, "the patrol resuming after the give-back")

        # SIGTERM: brake, HOLD, exit 0.
        assert daemon.stop() == 0, daemon.log()[-2000:]
        sitl.wait(lambda: sitl.watch.mode == ap["hold"], 5.0, "HOLD after SIGTERM")
        log = daemon.log()

    run_dir = daemon.run_dir()
    rows, summary = real_runs.track(run_dir), real_runs.summary(run_dir)
    assert summary["exit_code"] == 0 and summary["distance_m"] > DRIVE_M + RESUMED_M
    assert summary["time_in_state_s"]["patrolling"] > 5.0
    taken_s = real_runs.first_event_s(rows, "state: patrolling -> paused")
    back_s = real_runs.first_event_s(rows, "state: paused -> engaging")
    assert back_s - taken_s > OVERRIDE_S - 1.0
    # Paused, the daemon sends ArduPilot nothing and PX4 only "stay where you are" (not logged as targets).
    assert real_runs.commanded(real_runs.ticks(rows, taken_s + 0.5, back_s)) == []
    assert {r["state"] for r in real_runs.ticks(rows, taken_s + 0.5, back_s)} == {"paused"}
    assert any(r["state"] == "patrolling" for r in real_runs.ticks(rows, back_s))
    last = rows[-1]
    assert last["state"] == "stopped" and "mode HOLD" in last["event"], last
    assert "stopped:" in log and "summary in" in log
    p95 = real_runs.cross_track_p95_m(run_dir)
    print(f"{autopilot}: {summary['distance_m']:.1f} m, cross-track p95 {p95:.2f} m")
    assert p95 < ap["p95_max_m"], f"cross-track p95 {p95:.2f} m"
    if autopilot == "ardupilot":  # Rover has no GUID_TIMEOUT: the failsafe line names what it has
        assert "failsafe: if this daemon stops" in log and "FS_ACTION = 2 (Hold)" in log
