"""Faults mid-patrol on real ArduPilot Rover SITL, against what docs/safety.md promises:

- an autopilot reboot during the patrol is a takeover: the daemon sends nothing that moves, arms or selects a
  mode until the pilot selects GUIDED again with the vehicle armed (invariant 1);
- without a 3-D fix the daemon stops commanding motion and waits; the rover does not drive off (invariant 2).

The watcher link plays the pilot and gives the simulator's true position (SIMSTATE); the daemon's track.csv
says what it believed and sent.
"""

from __future__ import annotations

import re
import time

import pytest

from sitl_tests import courses, real_runs, real_sitl
from sitl_tests.daemon_process import DaemonProcess
from sitl_tests.real_runs import AP_GUIDED, AP_HOLD

pytestmark = pytest.mark.real_sitl

DRIVE_M = 5.0
LATCH_WATCH_S = 8.0  # after the reboot, this long without the pilot: the daemon must not take the rover back
GPS_OFF_S = 10.0
RESUMED_M = 3.0


def patrolling(sitl, daemon, tmp_path):
    sitl.wait(lambda: sitl.watch.mode == AP_GUIDED and sitl.watch.armed, 30.0,
              f"the daemon taking control:\n{daemon.log()[-1500:]}")
    t0 = time.monotonic()
    sitl.wait(lambda: sitl.driven_m(t0) > DRIVE_M, 20.0, f"{DRIVE_M:g} m of patrol")


def in_log(daemon, pattern: str):
    return lambda: re.search(pattern, daemon.log(), re.MULTILINE)


def give_back(sitl) -> float:
    """The pilot selects GUIDED and arms (whichever is missing)."""
    if sitl.watch.mode != AP_GUIDED:
        sitl.set_mode(AP_GUIDED)
        sitl.wait(lambda: sitl.watch.mode == AP_GUIDED, 5.0, "GUIDED selected by the pilot")
    if not sitl.watch.armed:
        sitl.arm()
        sitl.wait(lambda: sitl.watch.armed, 5.0, "armed by the pilot")
    return time.monotonic()


def test_reboot_mid_patrol_latches_until_the_pilot_gives_guided_back_armed(start_sitl, tmp_path):
    sitl = start_sitl(real_sitl.start_ardupilot)
    mission = courses.course_mission(tmp_path / "open.toml", "open", log_dir=tmp_path / "logs")
    with DaemonProcess(mission, sitl.daemon_url, "ardupilot", tmp_path / "logs") as daemon:
        patrolling(sitl, daemon, tmp_path)
        sitl.reboot()  # forced while armed; back at real time with its clock past the arming checks
        t_boot = time.monotonic()
        sitl.wait(in_log(daemon, r"autopilot rebooted"), 10.0, "the daemon believing the reboot")
        # The daemon's mission says engage = "switch" and arm = true: without the latch it would now select
        # GUIDED and arm. It must do neither, nor move the rover, until the pilot acts.
        time.sleep(LATCH_WATCH_S)
        with sitl.lock:
            after = [(m, armed) for t, m, armed in sitl.watch.modes if t > t_boot]
            mode, armed = sitl.watch.mode, sitl.watch.armed
        assert all(m != AP_GUIDED and not a for m, a in after) and mode != AP_GUIDED and not armed, after
        moved = sitl.moved_m(t_boot)
        assert moved < 0.3, f"the rover moved {moved:.2f} m after the reboot with nobody in control"
        assert re.search(r"state: \w+ -> paused: pilot took over", daemon.log()), daemon.log()[-2000:]

        t_back = give_back(sitl)
        sitl.wait(lambda: sitl.driven_m(t_back) > RESUMED_M, 20.0, "the patrol resuming after GUIDED given back")
        assert daemon.stop() == 0
        sitl.wait(lambda: sitl.watch.mode == AP_HOLD, 5.0, "HOLD after SIGTERM")

    rows = real_runs.track(daemon.run_dir())
    rebooted_s = real_runs.first_event_s(rows, "state: waiting_fix -> waiting_fix: autopilot rebooted")
    back_s = real_runs.first_event_s(rows, "pilot: pilot gave control back in GUIDED, armed", after_s=rebooted_s)
    assert back_s - rebooted_s > LATCH_WATCH_S - 1.0
    assert real_runs.commanded(real_runs.ticks(rows, rebooted_s, back_s)) == []
    assert real_runs.commanded(real_runs.ticks(rows, back_s)), "no patrol after the give-back"
    assert real_runs.summary(daemon.run_dir())["exit_code"] == 0


def test_gps_loss_stops_commanding_and_the_rover_waits_in_place(start_sitl, tmp_path):
    sitl = start_sitl(real_sitl.start_ardupilot)
    mission = courses.course_mission(tmp_path / "open.toml", "open", log_dir=tmp_path / "logs")
    with DaemonProcess(mission, sitl.daemon_url, "ardupilot", tmp_path / "logs") as daemon:
        patrolling(sitl, daemon, tmp_path)
        # This Rover has no SIM_GPS_DISABLE: SIM_GPS1_ENABLE 0 takes the simulated GPS away.
        sitl.set_param("SIM_GPS1_ENABLE", 0)
        t_off = time.monotonic()
        sitl.wait(in_log(daemon, r"-> waiting_fix: 3-D fix lost"), 5.0, "the daemon noticing the lost fix")
        time.sleep(GPS_OFF_S)
        rolled = sitl.moved_m(t_off)
        still = sitl.moved_m(t_off + 3.0)
        assert rolled < 3.0 and still < 0.5, f"without GPS the rover moved {rolled:.2f} m ({still:.2f} m after 3 s)"
        sitl.set_param("SIM_GPS1_ENABLE", 1)
        t_on = time.monotonic()
        sitl.wait(in_log(daemon, r"waiting_fix -> engaging: position fix"), 20.0, "the fix coming back")
        # Rover's EKF failsafe may have put it in HOLD meanwhile (FS_EKF_ACTION 1): then the daemon waits for
        # the pilot, as after any mode change; in GUIDED still, it resumes by itself.
        time.sleep(2.0)
        if sitl.watch.mode != AP_GUIDED:
            assert sitl.moved_m(t_on) < 0.5
            give_back(sitl)
        t_resume = time.monotonic()
        sitl.wait(lambda: sitl.driven_m(t_resume) > RESUMED_M, 20.0, "the patrol resuming with the fix back")
        assert daemon.stop() == 0

    rows = real_runs.track(daemon.run_dir())
    lost_s = real_runs.first_event_s(rows, "state: patrolling -> waiting_fix: 3-D fix lost")
    fix_s = real_runs.first_event_s(rows, "state: waiting_fix -> engaging: position fix", after_s=lost_s)
    assert fix_s - lost_s > GPS_OFF_S - 1.0
    quiet = real_runs.ticks(rows, lost_s, fix_s)
    assert quiet and real_runs.commanded(quiet) == [], "position targets sent without a fix"
    assert {r["state"] for r in quiet} <= {"waiting_fix", "paused"}
    assert real_runs.commanded(real_runs.ticks(rows, fix_s)), "no patrol once the fix was back"
