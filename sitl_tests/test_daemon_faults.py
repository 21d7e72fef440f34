"""Faults against the mock rover in lockstep, each with what the daemon must still guarantee.

Always: no contact, no position setpoint outside the fence, none while the rover is under pilot control
(beyond the one heartbeat it takes to notice). Where the daemon should come back by itself, it does within
5 s of the fault ending; where the pilot (or the autopilot's own failsafe) took the rover, it waits for
GUIDED given back with the rover armed.
"""

import math

import pytest

from companion.avoidance import BACK_UP_M
from sitl_tests.daemon_harness import LockstepRun, driven_m, events, read_track
from sitl_tests.fault_checks import assert_safe, first_setpoint_after

FIG12 = "config/fig12-obstacles.toml"
RESUME_S = 5.0


def patrolling(tmp_path, mission=FIG12):
    run = LockstepRun(mission, tmp_path)
    run.run_until_state("patrolling", 60.0)
    run.run(20.0)
    return run


def track(run):
    run.log.flush()
    return read_track(run.out / "track.csv")


@pytest.mark.parametrize("fault", ["loss_30_percent", "delay_500_ms"])
def test_a_lossy_or_slow_link_keeps_the_patrol_going_safely(tmp_path, fault):
    run = patrolling(tmp_path)
    if fault == "loss_30_percent":
        run.rover.faults.packet_loss(0.3)
    else:
        run.rover.faults.packet_delay(0.5)
    assert driven_m(run, 90.0) > 50.0  # most of 90 m at 1 m/s, around obstacles
    assert_safe(run)
    assert run.state in ("patrolling", "avoiding", "link_lost")
    run.rover.faults.clear_link_faults()
    run.run(10.0)
    assert run.state in ("patrolling", "avoiding")
    run.finish()


@pytest.mark.parametrize("cut_s", [10.0, 60.0])
def test_a_link_cut_stops_commanding_and_the_patrol_resumes_within_5_s(tmp_path, cut_s):
    run = patrolling(tmp_path)
    cut_at = run.rover.now_s
    run.rover.faults.cut_link(cut_s)
    run.run(cut_s)
    assert run.state == "link_lost"
    run.run(10.0)
    assert first_setpoint_after(run, cut_at + cut_s) <= RESUME_S
    assert run.state in ("patrolling", "avoiding")
    assert_safe(run)
    run.finish()


def test_20_s_without_gps_the_autopilot_holds_and_the_patrol_waits_for_guided_back(tmp_path):
    run = patrolling(tmp_path)
    lost_at = run.rover.now_s
    run.rover.faults.gps_loss(20.0)
    run.run(20.0)
    # ArduPilot's EKF failsafe took the rover to HOLD; the daemon waits for a fix and for GUIDED given back.
    assert run.rover.truth.mode == "HOLD" and run.state in ("waiting_fix", "paused")
    run.run(10.0)
    assert run.state == "paused" and first_setpoint_after(run, lost_at + 5.0) == math.inf
    run.rover.faults.pilot_mode_change("GUIDED")
    back_at = run.rover.now_s
    run.run(10.0)
    assert first_setpoint_after(run, back_at) <= RESUME_S
    assert_safe(run)
    run.finish()


def test_dead_range_sensors_stop_the_rover_until_they_report_again(tmp_path):
    run = patrolling(tmp_path)
    for sensor in ("rangefinder", "proximity"):
        run.rover.faults.range_sensor_dead(sensor)
    run.run(3.0)  # stale_s, then braking
    assert driven_m(run, 15.0) < 0.5
    for sensor in ("rangefinder", "proximity"):
        run.rover.faults.range_sensor_restore(sensor)
    restored_at = run.rover.now_s
    assert driven_m(run, RESUME_S) > 2.0
    assert events(track(run), "range_stale") and first_setpoint_after(run, restored_at) <= RESUME_S
    assert_safe(run)
    run.finish()


def test_a_rangefinder_stuck_at_zero_turns_the_rover_on_the_spot_and_never_drives_it_on(tmp_path):
    run = patrolling(tmp_path)
    run.rover.faults.range_sensor_stuck_at(0.0)
    run.run(2.0)
    assert run.state == "avoiding"
    # It turns on the spot, then backs up once (the ladder's second step, what its rear sector allows, and
    # the 0.2-0.3 m a rover answering 0.35 s late rolls on after the stop); it never drives on towards what
    # the stuck beam shows.
    assert driven_m(run, 30.0) < BACK_UP_M + 0.3
    run.rover.faults.range_sensor_restore()
    assert driven_m(run, RESUME_S + 5.0) > 2.0
    assert_safe(run)
    run.finish()


def test_a_rangefinder_stuck_at_max_range_leaves_the_proximity_ring_to_avoid_obstacles(tmp_path):
    run = patrolling(tmp_path)
    run.rover.faults.range_sensor_stuck_at(run.rover.config.rangefinder_max_m)
    run.run(150.0)
    assert events(track(run), "avoid_start")
    assert_safe(run)
    run.finish()


def test_a_ground_station_flapping_the_mode_never_gets_a_setpoint_outside_guided(tmp_path):
    run = patrolling(tmp_path)
    for k in range(20):  # MANUAL and GUIDED in turn, every 1.5 s, for 30 s
        run.rover.faults.pilot_mode_change("MANUAL" if k % 2 == 0 else "GUIDED")
        run.run(1.5)
    settled_at = run.rover.now_s
    run.run(10.0)
    assert run.rover.truth.mode == "GUIDED" and run.state in ("patrolling", "avoiding")
    assert first_setpoint_after(run, settled_at) <= RESUME_S
    assert len(events(track(run), "state: paused -> ")) >= 5
    assert_safe(run)
    run.finish()


def test_an_autopilot_reboot_mid_patrol_is_believed_once_and_the_patrol_waits_for_the_pilot(tmp_path):
    run = patrolling(tmp_path)
    rebooted_at = run.rover.now_s
    run.rover.faults.reboot(silent_s=2.0)
    run.run(30.0)
    assert len(events(track(run), "reboot")) == 1
    assert run.state == "paused" and first_setpoint_after(run, rebooted_at + 1.0) == math.inf
    run.rover.faults.pilot_arm(True)
    run.rover.faults.pilot_mode_change("GUIDED")
    back_at = run.rover.now_s
    run.run(10.0)
    assert first_setpoint_after(run, back_at) <= RESUME_S
    assert_safe(run, rebooting=((rebooted_at, rebooted_at + 2.0),))
    run.finish()
