import dataclasses
import math
import re

import numpy as np
import pytest

from companion.avoidance import LOOK_S, Drive, Heading, Steering, TurnOnSpot
from companion.config import load_mission
from companion.obstacles import Beams
from companion.patrol import (TRANSITIONS, Arm, DistanceSensor, Exit, Fault, Heartbeat, MeasuredFrom, NavStatus,
                              Note, Patrol, PatrolConfig, Position, PositionDoubted, PositionTarget, Rebooted,
                              RequestControl, RequestHold, ShutdownRequested, SpeedLimit, State, SteeringReport,
                              Tick)

MISSION = load_mission("config/fig12-obstacles.toml")  # engage = "switch", arm = true


def make(engage="switch", arm=True, prestream=False, steering="auto"):
    vehicle = dataclasses.replace(MISSION.vehicle, engage=engage, arm=arm, steering=steering)
    mission = dataclasses.replace(MISSION, vehicle=vehicle)
    return Patrol(mission, np.random.default_rng(1), PatrolConfig.from_mission(mission, prestream))


def of(intents, kind):
    return [i for i in intents if isinstance(i, kind)]


class Rover:
    """Feeds a patrol the events a rover would produce."""

    def __init__(self, patrol):
        self.p = patrol
        self.t = 0.0
        self.mode, self.armed = "MANUAL", False
        self.e, self.n = -3.0, 1.0  # off the midpoint of A and B, where Lorenz has its middle equilibrium
        self.yaw = 0.0
        self.speed = 0.0
        self.range_cm = 1201  # nothing within the rangefinder's 12 m
        self.all_round = False  # True: proximity sectors all round instead of one forward rangefinder
        self.turns = True  # False: a rover that does not turn when told to

    def tick(self, dt=0.1, heartbeat=True, follow=False):
        self.t += dt
        out = []
        if heartbeat:
            out += self.p.handle(Heartbeat(self.t, self.mode == "GUIDED", self.mode, self.armed))
        out += self.p.handle(NavStatus(self.t, True, True))
        out += self.p.handle(Position(self.t, self.e, self.n, self.yaw, self.speed))
        if self.all_round:
            for sector in range(8):
                out += self.p.handle(DistanceSensor(self.t, 10 + sector, sector, min(self.range_cm, 1001), 20, 1000))
        else:
            out += self.p.handle(DistanceSensor(self.t, 0, 0, self.range_cm, 20, 1200))
        out += self.p.handle(Tick(self.t))
        for turn in of(out, TurnOnSpot) if self.turns else ():  # as told (a stop is a turn at rate 0)
            self.yaw += turn.yaw_rate_rad_s * dt
        if follow:
            for i in of(out, PositionTarget):  # drives onto it, facing the way it went
                if math.hypot(i.east_m - self.e, i.north_m - self.n) > 1e-6:
                    self.yaw = math.atan2(i.north_m - self.n, i.east_m - self.e)
                self.e, self.n = i.east_m, i.north_m
        return out

    def run(self, seconds, **kw):
        out = []
        for _ in range(int(round(seconds / 0.1))):
            out += self.tick(**kw)
        return out


def engaged(engage="switch", arm=True, prestream=False, steering="auto", all_round=False):
    r = Rover(make(engage, arm, prestream, steering))
    r.all_round = all_round
    r.mode, r.armed = "GUIDED", True
    r.run(0.3)
    assert r.p.state is State.PATROLLING
    return r


def test_the_table_handles_what_each_state_must_and_nothing_once_stopped():
    handled = {state: {event for s, event in TRANSITIONS if s is state} for state in State}
    live = set(State) - {State.STOPPING, State.STOPPED}
    assert all({ShutdownRequested, Fault} <= handled[s] for s in live)  # always a way to stop
    assert all(Tick in handled[s] for s in set(State) - {State.CONNECTING, State.LINK_LOST, State.STOPPED})
    assert all(Heartbeat in handled[s] for s in (State.CONNECTING, State.PATROLLING, State.AVOIDING, State.PAUSED,
                                                   State.LINK_LOST, State.STOPPING))
    assert all(Rebooted in handled[s] for s in (State.WAITING_FIX, State.ENGAGING, State.PATROLLING,
                                                  State.AVOIDING, State.PAUSED))
    assert handled[State.STOPPED] == set()


def test_switch_requests_guided_retries_then_arms_then_patrols():
    r = Rover(make("switch", arm=True))
    out = r.run(0.2)
    assert r.p.state is State.ENGAGING
    out += r.run(5.0)
    # ArduPilot answers FAILED until its EKF is happy: the request is repeated, not given up.
    assert len(of(out, RequestControl)) >= 2
    assert not of(out, PositionTarget) and not of(out, Arm)
    r.mode = "GUIDED"
    out = r.run(2.5)
    assert of(out, Arm) and r.p.state is State.ENGAGING
    r.armed = True
    out = r.tick()
    assert r.p.state is State.PATROLLING
    assert of(out, PositionTarget)


def test_wait_mode_never_requests_the_mode_or_arms_without_being_asked():
    r = Rover(make("wait", arm=False))
    out = r.run(10.0)
    assert not of(out, RequestControl) and not of(out, Arm) and not of(out, PositionTarget)
    r.mode = "GUIDED"
    out = r.run(1.0)
    assert not of(out, Arm) and r.p.state is State.ENGAGING
    r.armed = True
    r.run(0.2)
    assert r.p.state is State.PATROLLING


def test_px4_prestreams_setpoints_before_asking_for_offboard():
    r = Rover(make("switch", arm=True, prestream=True))
    out = r.run(1.0)
    assert len(of(out, PositionTarget)) >= 8 and not of(out, RequestControl)
    out = r.run(1.0)
    assert of(out, RequestControl)


def test_setpoints_are_a_moving_target_ahead_of_the_rover():
    r = engaged()
    targets = of(r.run(3.0, follow=True), PositionTarget)
    assert len(targets) == 30
    moved = math.hypot(targets[-1].east_m - targets[0].east_m, targets[-1].north_m - targets[0].north_m)
    assert moved > 1.5  # a point moving along the path at about speed_m_s, not one point re-sent


def test_blocked_rover_holds_the_reference_then_is_reseeded():
    r = engaged(all_round=True)  # sensors all round: no curve of the plan slows its clock (beam_speed)
    c = r.p.config
    targets = of(r.run(c.far_s - 1.0), PositionTarget)  # the rover never moves
    assert r.p.plan_t_s == pytest.approx(c.lag_hold_s, abs=0.3)
    for target in targets:
        assert math.hypot(target.east_m - r.e, target.north_m - r.n) <= (c.lead_s + c.lag_hold_s) * 1.5
    out = r.run(c.far_s)
    assert any(isinstance(i, Note) and i.kind == "far_behind" for i in out)


def test_a_following_rover_keeps_the_plan_clock_running():
    r = engaged()
    r.run(30.0, follow=True)
    assert r.p.plan_t_s > 29.0


def test_far_behind_is_reseeded_from_the_rover():
    r = engaged()
    r.run(20.0, follow=True)
    # Pushed far away inside the fence (a wheel slipped, the rover was carried).
    r.e, r.n = (-15.0, -10.0) if math.hypot(r.e + 15.0, r.n + 10.0) > 10.0 else (15.0, 10.0)
    out = r.run(r.p.config.far_s + 1.0)
    assert any(isinstance(i, Note) and i.kind == "far_behind" for i in out)
    target = of(out, PositionTarget)[-1]
    assert math.hypot(target.east_m - r.e, target.north_m - r.n) < 3.0


def test_pilot_takeover_stops_every_command_until_guided_again():
    r = engaged()
    r.run(5.0, follow=True)
    r.mode = "MANUAL"
    out = r.run(10.0)
    assert r.p.state is State.PAUSED
    assert not [i for i in out if not isinstance(i, Note)]
    r.mode = "GUIDED"
    out = r.run(0.3)
    assert r.p.state is State.PATROLLING and of(out, PositionTarget)
    assert any(isinstance(i, Note) and i.kind == "plan_reseed" for i in out)


def test_px4_paused_streams_hold_targets_so_the_pilot_can_give_offboard_back():
    r = engaged(prestream=True)
    r.run(3.0, follow=True)
    r.mode = "MANUAL"
    r.tick()
    r.e, r.n = 4.0, 3.0  # the pilot drives it somewhere
    out = r.run(2.0)
    assert r.p.state is State.PAUSED
    holds = of(out, PositionTarget)
    assert holds and all((h.east_m, h.north_m, h.vel_east_m_s) == (4.0, 3.0, 0.0) for h in holds[1:])
    assert not of(out, RequestControl) and not of(out, TurnOnSpot)


def test_link_lost_stops_commands_and_resumes_from_the_real_position():
    r = engaged()
    r.run(5.0, follow=True)
    out = r.run(10.0, heartbeat=False)
    assert r.p.state is State.LINK_LOST
    after = out[[i for i, x in enumerate(out) if isinstance(x, Note) and "link_lost" in x.detail][0]:]
    assert not of(after, PositionTarget)
    r.e, r.n = 3.0, -2.0
    out = r.run(0.5)
    assert r.p.state is State.PATROLLING
    first = of(out, PositionTarget)[0]
    assert math.hypot(first.east_m - 3.0, first.north_m + 2.0) < 2.5


def test_obstacle_ahead_triggers_figure_11_then_reseeds():
    r = engaged(steering="skid")
    r.run(2.0, follow=True)
    r.range_cm = 150
    out = r.tick()
    assert r.p.state is State.AVOIDING
    assert any(isinstance(i, Note) and i.kind == "avoid_start" for i in out)
    out = r.run(1.0)
    assert of(out, TurnOnSpot)[-1].yaw_rate_rad_s > 0  # turning left
    r.range_cm = 1201
    out = r.run(0.2)
    while not of(out, Heading):  # turning on until the remembered obstacle is out of the body's way
        r.yaw += 0.2
        out = r.tick()
    assert of(out, Heading)
    heading = of(out, Heading)[-1]
    for _ in range(40):
        r.e += 0.1 * math.cos(heading.yaw_rad)
        r.n += 0.1 * math.sin(heading.yaw_rad)
        out = r.tick()
        if r.p.state is State.PATROLLING:
            break
    assert r.p.state is State.PATROLLING
    assert any(isinstance(i, Note) and i.kind == "plan_reseed" for i in out)


def test_a_remembered_obstacle_on_the_path_is_steered_round_in_stride():
    # A post remembered on the path the rover was sent along: the chaos is re-seeded from where the rover is
    # onto a path clear of it, and the rover drives on without stopping or leaving the patrol.
    r = engaged(steering="ackermann")
    r.run(2.0, follow=True)
    ahead = r.p._path_ahead(r.p.pose)[-1]  # the plan 2 s beyond the target sent
    r.yaw += 1.0  # the forward beam looks away from the post, as after a swerve, and does not erase it
    r.p.memory.suppose(r.t, ahead)
    out = r.run(0.3)
    detours = [i for i in out if isinstance(i, Note) and i.kind == "detour"]
    assert detours and "re-seeded in stride" in detours[0].detail
    assert r.p.state is State.PATROLLING and not of(out, TurnOnSpot) and of(out, PositionTarget)
    assert not r.p.memory.path_blocked(r.t, r.p._path_ahead(r.p.pose), 0.5)


def test_an_obstacle_no_detour_clears_is_avoided():
    # Remembered all round the rover: no re-seeded path keeps clear, so the paper's avoidance takes over.
    r = engaged(steering="ackermann")
    r.run(2.0, follow=True)
    r.range_cm = 140  # the forward beam sees the ring's near side (and so erases none of it)
    ring = [np.array([r.e + 1.5 * math.cos(a), r.n + 1.5 * math.sin(a)]) for a in np.linspace(0, math.tau, 36)]
    r.p.memory.suppose(r.t, *ring)
    out = r.run(0.3)
    assert r.p.state is State.AVOIDING
    assert not [i for i in out if isinstance(i, Note) and i.kind == "detour"]


def test_the_patrol_caps_the_autopilots_speed_whenever_it_starts_or_resumes():
    r = Rover(make())
    r.run(1.0)
    r.mode, r.armed = "GUIDED", True
    out = r.run(0.3)
    assert r.p.state is State.PATROLLING and of(out, SpeedLimit) == [SpeedLimit(1.25 * MISSION.speed_m_s)]
    assert not of(r.run(1.0), SpeedLimit)  # once per start, not per tick
    r.mode = "MANUAL"
    r.run(0.5)
    r.mode = "GUIDED"
    assert of(r.run(0.5), SpeedLimit)  # GUIDED entered again drives at WP_SPEED until told otherwise


def test_a_car_turning_round_near_the_fence_turns_the_way_that_keeps_it_inside():
    # Heading north-west 1 m inside the shrunk fence's north edge (north 14), the path behind it: turning
    # right, the shorter way, would swing it out over the fence; it turns left, away from the fence.
    from companion.carrot import turn_centre
    r = Rover(make(steering="ackermann"))
    r.e, r.n, r.yaw = 0.0, 13.0, math.radians(150.0)
    r.mode, r.armed = "GUIDED", True
    r.run(0.3)
    pose = Position(r.t, r.e, r.n, r.yaw, 0.5)
    behind = PositionTarget(r.e + 1.0, r.n - 2.0, 0.0, 0.0, 0.0)
    swung = r.p._reachable(pose, behind)
    left = math.atan2(swung.north_m - r.n, swung.east_m - r.e) - r.yaw
    assert math.remainder(left, math.tau) > 0
    assert MISSION.fence.contains(*turn_centre(pose, MISSION.vehicle.turn_radius_m, 1.0))


def test_a_car_like_rover_avoids_by_arcs_never_by_turning_on_the_spot():
    r = engaged()  # steering "auto" and nothing reported yet: Ackermann, which any rover can drive
    assert r.p.steering is Steering.ACKERMANN
    r.run(2.0, follow=True)
    r.range_cm = 150
    out = r.run(1.0)
    assert r.p.state is State.AVOIDING
    assert not [i for i in of(out, TurnOnSpot) if i.yaw_rate_rad_s != 0.0]
    assert of(out, Drive) and all(d.yaw_rate_rad_s > 0 for d in of(out, Drive))  # still turning left


def test_the_steering_reported_by_the_autopilot_is_used_and_logged():
    r = engaged()
    out = r.p.handle(SteeringReport(r.t, "skid", "SERVO1_FUNCTION=73"))
    assert r.p.steering is Steering.SKID
    assert [i for i in out if isinstance(i, Note) and i.kind == "steering" and "skid" in i.detail]
    # A configured steering wins over the report.
    fixed = engaged(steering="ackermann")
    fixed.p.handle(SteeringReport(fixed.t, "skid", "SERVO1_FUNCTION=73"))
    assert fixed.p.steering is Steering.ACKERMANN


def test_stale_range_data_stops_the_rover():
    r = engaged()
    r.run(1.0, follow=True)
    out = []
    for _ in range(20):  # range data stops arriving
        r.t += 0.1
        out += r.p.handle(Heartbeat(r.t, True, "GUIDED", True))
        out += r.p.handle(Position(r.t, r.e, r.n, 0.0, 0.0))
        out += r.p.handle(Tick(r.t))
    assert of(out, TurnOnSpot)[-1] == TurnOnSpot(0.0)
    assert any(isinstance(i, Note) and i.kind == "range_stale" for i in out)


def test_shutdown_brakes_then_holds_then_exits_zero():
    r = engaged()
    r.run(3.0, follow=True)
    r.speed = 1.0
    out = r.p.handle(ShutdownRequested(r.t))
    assert of(out, TurnOnSpot) == [TurnOnSpot(0.0)] and r.p.state is State.STOPPING
    out = r.run(0.5)
    # Still moving: keep braking while in control, no HOLD yet (PX4 would otherwise fall into its failsafe).
    assert not of(out, RequestHold) and of(out, TurnOnSpot)[-1] == TurnOnSpot(0.0)
    r.speed = 0.0
    out = r.tick()
    assert of(out, RequestHold) and not of(out, PositionTarget)
    r.mode = "HOLD"
    out = r.tick()
    assert of(out, Exit) == [Exit(0)] and r.p.state is State.STOPPED
    assert not of(r.tick(), PositionTarget)


def test_shutdown_without_control_exits_at_once_without_hold():
    r = Rover(make())
    r.run(0.5)
    out = r.p.handle(ShutdownRequested(r.t))
    assert of(out, Exit) == [Exit(0)] and not of(out, RequestHold)


def test_shutdown_gives_up_waiting_for_hold():
    r = engaged()
    r.p.handle(ShutdownRequested(r.t))
    out = r.run(r.p.config.hold_timeout_s + 0.2)
    assert len(of(out, RequestHold)) >= 2 and of(out, Exit) == [Exit(0)]


def test_reboot_waits_for_a_fix_again():
    r = engaged()
    r.p.handle(Rebooted(r.t))
    assert r.p.state is State.WAITING_FIX
    assert r.p.pose is None


@pytest.mark.parametrize("seconds", [0.0, 1.0])
def test_no_setpoints_before_engaged(seconds):
    r = Rover(make("wait", arm=False))
    assert not of(r.run(seconds + 0.1), PositionTarget)


def test_shutdown_during_a_link_loss_still_asks_for_hold():
    r = engaged()
    r.run(5.0, heartbeat=False)
    assert r.p.state is State.LINK_LOST
    out = r.p.handle(ShutdownRequested(r.t))
    assert of(out, TurnOnSpot) == [TurnOnSpot(0.0)] and r.p.state is State.STOPPING
    out = r.run(r.p.config.stop_s + r.p.config.hold_timeout_s + 0.2, heartbeat=False)
    assert of(out, RequestHold) and of(out, Exit) == [Exit(0)]


def test_a_lost_fix_brakes_the_rover_and_the_patrol_resumes_when_it_is_back():
    r = engaged()
    r.run(2.0, follow=True)
    out = r.p.handle(NavStatus(r.t, False, True))
    out += r.tick()
    # The tick's own NavStatus says the fix is fine again; lose it for good in this rover's feed instead.
    r.p.handle(NavStatus(r.t, False, True))
    out += r.p.handle(Tick(r.t + 0.1))
    assert r.p.state is State.WAITING_FIX and of(out, TurnOnSpot)[-1] == TurnOnSpot(0.0)
    out = r.run(1.0)
    assert r.p.state is State.PATROLLING and of(out, PositionTarget)


def test_a_position_in_doubt_brakes_the_rover_and_the_patrol_resumes_from_the_next_believed_fix():
    r = engaged()
    r.run(2.0, follow=True)
    out = r.p.handle(PositionDoubted(r.t))
    assert r.p.state is State.WAITING_FIX and of(out, TurnOnSpot)[-1] == TurnOnSpot(0.0)
    out += r.p.handle(DistanceSensor(r.t, 0, 0, 50, 20, 1200))  # an obstacle now: nothing to avoid it from
    assert r.p.state is State.WAITING_FIX and not of(out, PositionTarget)
    assert [i for i in out if isinstance(i, Note) and "position in doubt" in i.detail]
    out = r.run(1.0)  # fixes are believed again
    assert r.p.state is State.PATROLLING and of(out, PositionTarget)


def test_a_stale_pose_brakes_the_rover_and_never_drives_on_it():
    r = engaged()
    r.run(2.0, follow=True)
    out = []
    for _ in range(15):  # heartbeats and ranges go on, positions stop
        r.t += 0.1
        out += r.p.handle(Heartbeat(r.t, True, "GUIDED", True))
        out += r.p.handle(DistanceSensor(r.t, 0, 0, 1000, 20, 1200))
        out += r.p.handle(Tick(r.t))
    assert r.p.state is State.WAITING_FIX
    after = out[[i for i, x in enumerate(out) if isinstance(x, Note) and "position stream stale" in x.detail][0]:]
    assert not of(after, PositionTarget) and of(after, TurnOnSpot)


def test_a_fault_brakes_holds_and_exits_one():
    r = engaged()
    out = r.p.handle(Fault(r.t, "sending setpoints failed"))
    assert r.p.state is State.STOPPING and of(out, TurnOnSpot) == [TurnOnSpot(0.0)]
    out = r.tick()
    assert of(out, RequestHold)
    r.mode = "HOLD"
    assert of(r.tick(), Exit) == [Exit(1)]


def test_obstacles_set_means_no_patrol_until_a_range_sensor_reports():
    r = Rover(make())
    r.mode, r.armed = "GUIDED", True
    out = []
    for _ in range(30):
        r.t += 0.1
        out += r.p.handle(Heartbeat(r.t, True, "GUIDED", True))
        out += r.p.handle(NavStatus(r.t, True, True))
        out += r.p.handle(Position(r.t, r.e, r.n, 0.0, 0.0))
        out += r.p.handle(Tick(r.t))
    assert r.p.state is State.ENGAGING and not of(out, PositionTarget)
    assert any(isinstance(i, Note) and i.kind == "range_missing" for i in out)
    r.run(0.3)
    assert r.p.state is State.PATROLLING


def test_arm_true_arms_at_the_start_only_never_after_a_pilot_disarm():
    r = Rover(make("switch", arm=True))
    r.mode = "GUIDED"
    out = r.run(0.5)
    assert of(out, Arm)
    r.armed = True
    r.run(2.0, follow=True)
    r.armed = False  # the pilot's disarm switch, still in GUIDED
    out = r.run(10.0)
    assert r.p.state is State.PAUSED and not of(out, Arm) and not of(out, RequestControl)
    assert not of(out, PositionTarget)


@pytest.mark.parametrize("steering, limited", [("ackermann", True), ("skid", False)])
def test_a_car_is_never_asked_for_a_turn_tighter_than_its_turn_radius(steering, limited):
    from companion.carrot import asked_curvature
    r = engaged(steering=steering, all_round=True)  # a skid-steer seeing all round drives the plan as it is
    worst = 0.0
    for step in range(300):
        # The rover's nose swings round regardless of the path, so that many targets lie well off it.
        r.yaw = math.remainder(step * 0.7, math.tau)
        for target in of(r.tick(), PositionTarget):
            pose = Position(r.t, r.e, r.n, r.yaw, r.speed)
            worst = max(worst, abs(asked_curvature(pose, target.east_m, target.north_m)))
    max_curvature = 1.0 / MISSION.vehicle.turn_radius_m
    assert (worst <= max_curvature + 1e-9) is limited, f"worst asked curvature {worst:.2f} 1/m"


def test_a_car_near_the_fence_is_never_sent_out_of_it_to_keep_its_turn_radius():
    # Facing the fence 1.5 m inside its shrunk edge while the path bends away: swinging the target towards
    # the nose would put it outside, the gate would stop the rover, and every re-seed would do it again.
    r = Rover(make(steering="ackermann"))
    r.e, r.n, r.yaw = 0.0, 12.5, math.pi / 2  # the shrunk fence of Figure 12 ends at north 14
    r.mode, r.armed = "GUIDED", True
    targets = []
    for step in range(200):
        r.yaw = math.pi / 2 + 0.3 * math.sin(step / 7)
        targets += of(r.tick(), PositionTarget)
    assert targets and all(MISSION.fence.contains(t.east_m, t.north_m) for t in targets)


def looks(intents):
    return [i for i in intents if isinstance(i, Note) and i.kind == "look"]


def test_a_skid_steer_with_a_rangefinder_only_turns_to_look_before_driving_onto_ground_not_seen():
    r = Rover(make(steering="skid"))  # standing, its one beam looking east: its flanks and the path's bend unseen
    r.mode, r.armed = "GUIDED", True
    out = r.run(0.5)
    assert r.p.state is State.PATROLLING and looks(out)
    out = r.run(0.5)
    assert of(out, TurnOnSpot) and not of(out, PositionTarget)
    plan_t_s = r.p.plan_t_s
    r.run(1.0)
    assert r.p.plan_t_s == plan_t_s  # the plan waits while it looks


def test_a_look_that_shows_nothing_makes_the_unseen_ground_an_obstacle():
    r = engaged(steering="skid")
    r.turns = False
    out = r.run(LOOK_S + 1.0)  # this rover never turns: the look shows nothing new
    assert r.p.state is State.AVOIDING
    starts = [i.detail for i in out if isinstance(i, Note) and i.kind == "avoid_start"]
    assert len(starts) == 1 and "not seen free after a look" in starts[0]
    # The avoidance keeps the body clear of it: it is in the obstacle memory, where the ground was.
    spot = [float(x) for x in re.search(r"ground at \((\S+), (\S+)\)", starts[0]).groups()]
    assert min(math.dist(p, spot) for p in r.p.memory.points(r.t)) <= 0.05 + 1e-9  # the note rounds to 0.1 m


def test_a_look_is_aimed_from_where_the_rover_is_now():
    # A look begins while the rover may still be rolling to a stop; turning towards the spot's bearing from
    # where it began would look past the spot.
    r = Rover(make(steering="skid"))
    r.mode, r.armed = "GUIDED", True
    started = looks(r.run(0.3))  # it starts looking at once: the plan bends off its one beam
    assert started
    spot = [float(x) for x in re.search(r"ground at \((\S+), (\S+)\)", started[0].detail).groups()]
    for side in (1.0, -1.0):
        bearing = r.yaw + side * math.radians(60.0)  # put the rover where the spot lies 60 degrees to that side
        r.e, r.n = spot[0] - 1.0 * math.cos(bearing), spot[1] - 1.0 * math.sin(bearing)
        turns = of(r.tick(), TurnOnSpot)
        assert turns and math.copysign(1.0, turns[-1].yaw_rate_rad_s) == side


def test_a_skid_steer_looks_along_its_heading_as_well_as_along_the_plan():
    # The body goes where the nose points as much as where the plan bends: ground ahead of the nose that no
    # beam has shown is looked at even when the plan's path keeps clear of it.
    r = engaged(steering="skid")
    r.p._look = None  # whatever it was looking at, it now faces north
    r.yaw = math.pi / 2
    pose = Position(r.t, r.e, r.n, r.yaw, 0.0)
    path = r.p._path_ahead(pose)
    spot = np.array([r.e + 0.3, r.n + 1.2])  # ahead of the nose, beside the heading's path
    assert np.hypot(*(path - spot).T).min() > 1.0
    gap = math.atan2(spot[1] - r.n, spot[0] - r.e)
    for b in np.radians(np.arange(-180.0, 180.0, 0.5)):  # all ground seen free, but for the spot's bearing
        if abs(math.remainder(b - gap, math.tau)) > 0.1:
            r.p.seen.paint(Beams(r.t, np.array([r.yaw - b]), np.array([math.radians(0.5)]), np.array([8.0]),
                                 np.array([False])), r.e, r.n, r.yaw)
    out = r.run(0.1)
    aimed = [float(x) for x in re.search(r"ground at \((\S+), (\S+)\)", looks(out)[0].detail).groups()]
    assert abs(math.remainder(math.atan2(aimed[1] - r.n, aimed[0] - r.e) - gap, math.tau)) < 0.15


def test_a_rover_that_sees_beside_itself_or_a_car_drives_without_looking():
    for r in (engaged(steering="skid", all_round=True), engaged(steering="ackermann")):
        out = r.run(2.0, follow=True)
        assert not looks(out) and of(out, PositionTarget)


def test_a_return_is_placed_from_where_it_was_measured_not_from_the_last_position():
    r = engaged(steering="skid")
    r.range_cm = 1201
    r.yaw = 0.0
    r.tick()  # the last position report: facing east
    # The rover has turned a quarter left since its last position report: the return lies north of it.
    r.p.handle(DistanceSensor(r.t, 0, 0, 300, 20, 1200, measured_from=MeasuredFrom(r.e, r.n, math.pi / 2)))
    points = r.p.memory.points(r.t)
    assert len(points) and all(abs(e - r.e) < 0.5 and n - r.n > 2.9 for e, n in points)


def test_a_car_that_sees_only_ahead_is_carried_slower_through_the_plan_s_bends():
    # The same plan driven by a car chasing its targets at up to the mission speed, with one forward
    # rangefinder and with sensors all round: the single beam does not look round a bend (beam_speed), so
    # the plan clock slows at the bends; all round it runs at full speed.
    def chase(r, seconds):
        for _ in range(int(seconds / 0.1)):
            for target in of(r.tick(), PositionTarget):
                d = math.hypot(target.east_m - r.e, target.north_m - r.n)
                if d > 1e-6:
                    r.yaw = math.atan2(target.north_m - r.n, target.east_m - r.e)
                    step = min(d, 0.1 * r.p.mission.speed_m_s)
                    r.e, r.n = r.e + step * math.cos(r.yaw), r.n + step * math.sin(r.yaw)
        return r.p.plan_t_s

    ahead = chase(engaged(steering="ackermann"), 60.0)
    around = chase(engaged(steering="ackermann", all_round=True), 60.0)
    assert 0.5 * around < ahead < 0.97 * around


def test_a_car_carried_just_past_the_fence_is_brought_back_in_and_patrols_again():
    r = engaged(steering="ackermann", all_round=True)
    fence = r.p.mission.fence
    # Put the rover 0.5 m beyond the fence's east edge, nose pointing out (east): it backs up, swinging in.
    east_edge = max(e for e, _ in fence.polygon_enu)
    r.e, r.n, r.yaw, r.speed = east_edge + 0.5, 0.0, 0.0, 0.0
    out = r.run(0.2)
    assert r.p.state is State.ENGAGING
    drives = of(out, Drive)
    assert drives and drives[-1].speed_m_s < 0
    assert any(i.kind == "outside_fence" and "bringing it back in" in i.detail for i in of(out, Note))
    # Back inside the fence but still facing out, it goes on backing up, its nose swinging in; once it no
    # longer faces out the patrol resumes from where the rover is.
    r.e = east_edge - 0.2
    out = r.run(0.3)
    assert r.p.state is State.ENGAGING and of(out, Drive)[-1].speed_m_s < 0
    r.yaw = math.radians(100.0)
    r.run(0.3)
    assert r.p.state is State.PATROLLING


def test_a_rover_found_far_outside_the_fence_is_not_driven_anywhere():
    r = engaged(steering="ackermann", all_round=True)
    east_edge = max(e for e, _ in r.p.mission.fence.polygon_enu)
    r.e, r.n, r.yaw = east_edge + 10.0, 0.0, math.pi  # facing in, but too far out for an overshoot
    out = r.run(1.0)
    assert r.p.state is State.ENGAGING and not of(out, Drive) and not of(out, PositionTarget)
    assert all(i == TurnOnSpot(0.0) for i in of(out, TurnOnSpot))
