"""The daemon against the mock rover in lockstep: the paper's scenarios and the safety cases.

Long simulated runs (30 minutes of Figure 12) take seconds because the daemon and the rover share the
rover's simulated clock through a memory port; the socket tests are in test_daemon_sockets.py.
"""

import math

import pytest

from sitl_tests.daemon_harness import LockstepRun, driven_m, events, read_track

FIG10 = "config/fig10-five-pois.toml"
FIG12 = "config/fig12-obstacles.toml"
FIG13 = "config/fig13-loop.toml"


def test_figure_12_no_contact_in_30_minutes_both_pois_visited_avoidance_logged(tmp_path):
    run = LockstepRun(FIG12, tmp_path)
    run.run(1800.0)
    summary = run.finish()
    assert run.rover.truth.contacts == 0 and summary["contacts"] == 0
    assert summary["pois"]["A"]["visits"] >= 3 and summary["pois"]["B"]["visits"] >= 3
    rows = read_track(tmp_path / "track.csv")
    starts, ends = events(rows, "avoid_start"), events(rows, "avoid_end")
    assert len(starts) >= 5 and len(ends) >= len(starts) - 1
    # Every manoeuvre that ended re-seeded the chaos from where the rover was (section 4.2).
    assert len(events(rows, "plan_reseed")) >= len(ends)
    assert summary["time_avoiding_s"] > 0


def test_figure_10_all_five_pois_visited_within_one_schedule_cycle(tmp_path):
    run = LockstepRun(FIG10, tmp_path)
    cycle_s = 225 + 225 + 239 + 176 + 599  # the five auto cell times
    run.run(cycle_s + 20.0, until=lambda: len(run.log.summary()["pois"]) == 5 and all(
        p["visits"] > 0 for p in run.log.summary()["pois"].values()))
    summary = run.finish()
    rows = read_track(tmp_path / "track.csv")
    cells = events(rows, "plan_cell")
    # Still inside the first cycle: the schedule has not come back to POI1-POI2.
    assert not any("POI1-POI2" in r["event"] for r in cells)
    for name, poi in summary["pois"].items():
        assert poi["visits"] >= 1, name


def test_pilot_takeover_no_setpoint_until_guided_again(tmp_path):
    run = LockstepRun(FIG12, tmp_path)
    run.run_until_state("patrolling", 30.0)
    run.run(20.0)
    switched_s = run.rover.now_s
    run.rover.faults.pilot_mode_change("MANUAL")
    run.run(20.0)
    assert run.state == "paused"
    # The daemon learns of the switch from the next HEARTBEAT (1 Hz); from then on it sends nothing.
    late = run.port.setpoints(switched_s + 1.2, run.rover.now_s)
    assert late == []
    assert all(s.rover_mode == "GUIDED" for s in run.port.setpoints(0.0, switched_s))
    run.rover.faults.pilot_mode_change("GUIDED")
    back_s = run.rover.now_s
    assert driven_m(run, 20.0) > 5.0  # driven, wherever the chaos takes it (a loop may end where it began)
    assert run.state in ("patrolling", "avoiding")
    assert len(run.port.setpoints(back_s)) > 100
    rows = read_track(tmp_path / "track.csv")
    assert events(rows, "state: patrolling -> paused") or events(rows, "state: avoiding -> paused")
    run.finish()


def _px4_takeover(out):
    run = LockstepRun(FIG12, out, personality="px4")
    run.run_until_state("patrolling", 30.0)
    run.run(60.0)
    switched_s = run.rover.now_s
    run.rover.faults.pilot_mode_change("POSCTL")
    run.run(10.0)
    return run, switched_s


def test_px4_in_lockstep_patrols_offboard_yields_to_the_pilot_and_repeats_itself(tmp_path):
    # PX4 through the codec that sends what mavsdk would: the same seed gives the same track.
    run, switched_s = _px4_takeover(tmp_path / "a")
    assert run.state == "paused"
    assert {s.rover_mode for s in run.port.setpoints(0.0, switched_s) if s.t_s > 10.0} == {"OFFBOARD"}
    # From the next HEARTBEAT on, only holds where it stands: PX4 lets the pilot give Offboard back only while
    # setpoints stream.
    late = run.port.setpoints(switched_s + 1.2, run.rover.now_s)
    assert late and {(s.msg.vx, s.msg.vy) for s in late} == {(0.0, 0.0)}
    assert run.finish()["distance_m"] > 30.0
    again, _ = _px4_takeover(tmp_path / "b")
    again.finish()
    assert (tmp_path / "a" / "track.csv").read_bytes() == (tmp_path / "b" / "track.csv").read_bytes()


def test_link_cut_for_10_s_stops_commanding_then_resumes_from_the_rover(tmp_path):
    run = LockstepRun(FIG12, tmp_path)
    run.run_until_state("patrolling", 30.0)
    run.run(20.0)
    cut_s = run.rover.now_s
    run.rover.faults.cut_link(10.0)
    run.run(10.0)
    rows = read_track_now(run)
    # The position stream goes quiet first: the rover is braked within a second or so (invariant 2) ...
    stale = [r for r in rows if r["event"].endswith("position stream stale: stopped")]
    assert stale and float(stale[0]["t_s"]) - cut_s < 1.6
    # ... and the missing heartbeats end the commanding.
    lost = [r for r in rows if "-> link_lost" in r["event"]]
    assert lost, "the daemon did not notice the link loss"
    lost_s = float(lost[0]["t_s"])
    assert lost_s - cut_s < 4.5  # link_timeout_s after the last heartbeat
    assert run.port.setpoints(lost_s + 0.05, cut_s + 10.0) == []
    assert driven_m(run, 20.0) > 5.0
    assert run.state in ("patrolling", "avoiding")
    assert len(run.port.setpoints(cut_s + 10.0)) > 100
    rows = read_track_now(run)
    assert events(rows, "state: link_lost -> engaging")
    assert events(rows, "plan_reseed")
    run.finish()


def commands_sent(run, command, start_s=0.0):
    return [s for s in run.port.sent if s.type == "COMMAND_LONG" and s.msg.command == command and s.t_s >= start_s]


def test_reboot_mid_patrol_requests_streams_again_and_waits_for_the_pilot(tmp_path):
    run = LockstepRun(FIG12, tmp_path)
    run.run_until_state("patrolling", 30.0)
    run.run(10.0)
    intervals_before = len(commands_sent(run, 511))
    reboot_s = run.rover.now_s
    run.rover.faults.reboot()
    run.run(40.0)
    assert len(commands_sent(run, 511)) > intervals_before
    # The reboot disarmed the rover: the daemon neither re-arms it nor selects GUIDED (invariant 1) ...
    assert run.state == "paused" and not run.rover.truth.armed
    assert not commands_sent(run, 400, reboot_s) and not commands_sent(run, 176, reboot_s)
    assert run.port.setpoints(reboot_s + 0.5) == [] or all(s.rover_mode != "GUIDED" for s in
                                                          run.port.setpoints(reboot_s + 0.5))
    rows = read_track_now(run)
    # The latch is set by the reboot or, when the new boot's first HEARTBEAT comes first, by its disarm.
    assert events(rows, "reboot") and [r for r in rows if float(r["t_s"]) >= reboot_s and r["event"].startswith(
        "pilot: ") and ("rebooted" in r["event"] or "disarmed" in r["event"])]
    # ... until the pilot arms it and gives GUIDED back.
    run.rover.faults.pilot_arm(True)
    run.rover.faults.pilot_mode_change("GUIDED")
    back_s = run.rover.now_s
    run.run(20.0)
    assert run.state in ("patrolling", "avoiding")
    assert len(run.port.setpoints(back_s)) > 100
    run.finish()


def test_pilot_disarm_in_guided_is_never_undone_by_the_daemon(tmp_path):
    run = LockstepRun(FIG12, tmp_path)  # arm = true, engage = "switch"
    run.run_until_state("patrolling", 30.0)
    run.run(10.0)
    disarm_s = run.rover.now_s
    assert run.rover.faults.pilot_arm(False)
    run.run(30.0)
    assert run.state == "paused" and not run.rover.truth.armed and run.rover.truth.mode == "GUIDED"
    assert not commands_sent(run, 400, disarm_s)
    assert run.port.setpoints(disarm_s + 1.2) == []
    # A restart of the daemon remembers that the pilot has the rover.
    run.restart_daemon()
    run.run(30.0)
    assert run.state == "paused" and not run.rover.truth.armed
    assert not commands_sent(run, 400, disarm_s) and not commands_sent(run, 176, disarm_s)
    # The pilot arms: the rover is in GUIDED and armed again, and only now the patrol resumes.
    run.rover.faults.pilot_arm(True)
    run.run(10.0)
    assert run.state in ("patrolling", "avoiding")
    run.finish()


def read_track_now(run):
    run.log.flush()
    return read_track(run.out / "track.csv")


@pytest.mark.parametrize("seed", [7, 4] + [pytest.param(s, marks=pytest.mark.slow) for s in (1, 2, 3, 5, 6, 8, 9, 10,
                                                                                               11, 12)])
def test_figure_13_14_loop_forced_by_obstacles_is_detected_and_left(tmp_path, seed):
    # The mission's own seed and another by default; twelve seeds in the slow run, so the escape is not a
    # lucky draw.
    mission = tmp_path / "fig13.toml"
    mission.write_text(open(FIG13, encoding="utf-8").read().replace("seed = 7", f"seed = {seed}"), encoding="utf-8")
    run = LockstepRun(mission, tmp_path)

    def detected():
        return run.log.summary()["events"].get("plan_periodic_switch", 0) > 0

    run.run(1200.0, until=detected)
    assert detected(), "the loop was never detected"
    detected_s = run.rover.now_s
    run.run(300.0)
    rows = read_track_now(run)
    assert [r for r in events(rows, "avoid_start") if float(r["t_s"]) < detected_s]  # the obstacles did the forcing
    # Left: within minutes the rover is far from every point of the loop it was driving.
    driven = [r for r in rows if not r["event"] and r["east_m"]]
    loop = [(float(r["east_m"]), float(r["north_m"])) for r in driven if detected_s - 60.0 <= float(r["t_s"]) <= detected_s]
    after = [(float(r["east_m"]), float(r["north_m"])) for r in driven if float(r["t_s"]) > detected_s]
    far = max(min(math.hypot(e - le, n - ln) for le, ln in loop) for e, n in after)
    assert far > 5.0
    summary = run.finish()
    assert summary["contacts"] == 0


@pytest.mark.slow
def test_figure_12_two_hours_no_contact(tmp_path):
    run = LockstepRun(FIG12, tmp_path)
    run.run(7200.0)
    summary = run.finish()
    assert summary["contacts"] == 0
    assert min(p["visits"] for p in summary["pois"].values()) >= 10
