"""The patrol state machine: vehicle events in, intents out, one transition table (sans-IO, like h11).

    connecting -> waiting_fix -> engaging -> patrolling <-> avoiding
                                   ^  |          |   \\
                                   |  v          v    v
                               link_lost <-- paused   stopping -> stopped

The adapters turn MAVLink (or mavsdk) into the events below and the intents back into commands; they
decide nothing. This module decides everything and never reads a clock: every event carries `t_s`, the
daemon's time. Ticks come at the setpoint rate; the patrol answers each with at most one motion intent.

The reference is tied to the rover's progress: the target sent is the planner's setpoint `lead_s` ahead of
the plan clock; the rover's progress is the plan time of the sent path point nearest to it, and the plan
clock runs at full speed only while it is at most `lag_ok_s` ahead of that progress. It slows down and holds
as the rover falls behind (blocked, slow in turns), so the target never runs away. A rover held back or off
the path for `far_s` is re-seeded from where it is. The planner is told where the rover is at its progress,
so its rules count the visits the rover makes, not those the plan makes.

What the obstacle memory alone holds on the way ahead is steered round in stride (a detour: a re-seed from
where the rover is onto a path clear of it); only a return in the sector ahead, or a memory no detour
clears, stops the patrol for the paper's avoidance.

Returns seen again and again at one place are learned (companion.learned_yard) and, every LEARN_UPDATE_S,
the planner is given the declared area with them as keep-outs; their returns are then explained as a declared
keep-out's are. The safety gate, the avoidance and the breach check keep to the declared fence alone: a learned
obstacle guides the plan, and the range sensors still guard against it.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass
from enum import Enum
from typing import Callable

import numpy as np

from companion.avoidance import (LOOK_DWELL_S, STOP, STOPPED_SPEED_M_S, TURN_RATE_RAD_S, Avoidance, AvoidanceConfig,
                                  Drive, Heading, StatusText, Steering, Surroundings, TurnOnSpot, closes_in, look_turn)
from companion.beam_speed import curve_speed_m_s, max_curvature_1_m
from companion.carrot import turn_centre, within_turn_radius
from companion.cells import build_cells
from companion.config import Mission
from companion.fence_return import RETURN_MAX_M, faces_out, way_back_in
from companion.fleet import FleetPicture, PeerIntent, PeerPosition, mission_digest
from companion.learned_yard import CELL_M, LearnedYard, PlanArea, plan_area, shapes
from companion.lookahead import CANDIDATES, clear_zhat
from companion.obstacle_memory import ObstacleMemory, straight_path
from companion.obstacles import Beams, ObstacleView, Sector
from companion.pilot_latch import LatchState, PilotLatch
from companion.planner import Planner
from companion.seen_ground import SeenGround
from geo.angles import wrap_pi


HELD_RATE = 0.25  # a plan clock slowed below this fraction counts as held by the rover
POSE_MAX_AGE_S = 1.0  # a pose older than this is stale: the rover may have moved since (safety invariant 2)
# Stopping distance (reaction time at speed plus braking at a gentle deceleration): the safety gate's, and
# the margin beyond [fleet] separation_m at which another rover ahead starts an avoidance.
REACTION_S = 0.5
BRAKE_M_S2 = 1.0


def stopping_distance_m(speed_m_s: float) -> float:
    return speed_m_s * REACTION_S + speed_m_s ** 2 / (2 * BRAKE_M_S2)


def fleet_picture(mission: Mission) -> FleetPicture | None:
    """The picture of the mission's fleet, as this rover (its [vehicle] system_id) sees it; None alone."""
    f = mission.fleet
    if f is None:
        return None
    return FleetPicture(mission.vehicle.system_id, frozenset(f.system_ids), mission.pois, mission.visit_radius_m,
                        f.silence_s, mission_digest(mission))


class State(Enum):
    CONNECTING = "connecting"
    WAITING_FIX = "waiting_fix"
    ENGAGING = "engaging"
    PATROLLING = "patrolling"
    AVOIDING = "avoiding"
    PAUSED = "paused"
    LINK_LOST = "link_lost"
    STOPPING = "stopping"
    STOPPED = "stopped"


# -- events (what the vehicle or the operator did) ---------------------------------------------------

@dataclass(frozen=True)
class Heartbeat:
    t_s: float
    in_control_mode: bool  # GUIDED (ArduPilot) / OFFBOARD (PX4): the mode in which we may command
    mode: str
    armed: bool


@dataclass(frozen=True)
class NavStatus:
    t_s: float
    fix_ok: bool  # a 3-D GPS fix
    origin_known: bool  # the EKF has an origin (and so a position to report)


@dataclass(frozen=True)
class Position:
    t_s: float
    east_m: float
    north_m: float
    yaw_rad: float  # ENU: from east, counter-clockwise
    speed_m_s: float


@dataclass(frozen=True)
class PositionDoubted:
    """A fix contradicted the believed position by more than a rover can drive (a jump not yet confirmed): the
    rover may be where the last fix was or where this one is. Until a fix is believed again nothing says
    where it is, so nothing moves it (invariant 2)."""

    t_s: float


@dataclass(frozen=True)
class MeasuredFrom:
    """Where the rover was when a range message was measured, by the autopilot's stamps."""

    east_m: float
    north_m: float
    yaw_rad: float  # ENU: from east, counter-clockwise


@dataclass(frozen=True)
class DistanceSensor:
    t_s: float
    sensor_id: int
    orientation: int
    current_cm: int
    min_cm: int
    max_cm: int
    horizontal_fov_rad: float = 0.0
    measured_from: MeasuredFrom | None = None  # None: from the last position


@dataclass(frozen=True)
class ObstacleDistance:
    t_s: float
    distances_cm: tuple[int, ...]
    increment_deg: float
    increment_f_deg: float
    angle_offset_deg: float
    min_cm: int
    max_cm: int
    frame: int
    measured_from: MeasuredFrom | None = None  # None: from the last position


@dataclass(frozen=True)
class SteeringReport:
    """What the autopilot's parameters say about its steering ("skid" or "ackermann"), and which ones."""

    t_s: float
    steering: str
    source: str


@dataclass(frozen=True)
class Rebooted:
    t_s: float


@dataclass(frozen=True)
class Tick:
    t_s: float


@dataclass(frozen=True)
class ShutdownRequested:
    t_s: float


@dataclass(frozen=True)
class Fault:
    """The link to the autopilot broke inside the daemon (an adapter task died): stop, hold, exit."""

    t_s: float
    detail: str


Event = (Heartbeat | NavStatus | Position | PositionDoubted | DistanceSensor | ObstacleDistance | SteeringReport
         | Rebooted | Tick | ShutdownRequested | Fault | PeerPosition | PeerIntent)


# -- intents (what the adapters should make the vehicle do) ------------------------------------------

@dataclass(frozen=True)
class PositionTarget:
    """A moving position target in ENU, with the path's velocity and yaw for autopilots that take them."""

    east_m: float
    north_m: float
    vel_east_m_s: float
    vel_north_m_s: float
    yaw_rad: float


@dataclass(frozen=True)
class RequestControl:
    """Select GUIDED / start Offboard."""


@dataclass(frozen=True)
class RequestHold:
    """Select HOLD: hand the rover back at a standstill."""


@dataclass(frozen=True)
class Arm:
    pass


@dataclass(frozen=True)
class SpeedLimit:
    """Cap the autopilot's own speed towards a position target (ArduPilot: DO_CHANGE_SPEED, which GUIDED
    keeps until the mode changes). Left alone, Rover chases a target 1.5 s ahead at WP_SPEED (5 m/s in
    SITL) and overshoots the mission speed, and a rover going faster needs further to stop."""

    speed_m_s: float


@dataclass(frozen=True)
class Note:
    """Something for the track log."""

    t_s: float
    kind: str
    detail: str


@dataclass(frozen=True)
class Exit:
    code: int


Intent = (PositionTarget | TurnOnSpot | Heading | Drive | RequestControl | RequestHold | Arm | SpeedLimit | StatusText
          | Note | Exit)
MOTION_INTENTS = (PositionTarget, TurnOnSpot, Heading, Drive)
LOOKAHEAD_S = 5.0  # a re-seed after an avoidance is checked this far along the new path
DETOUR_TURN_S = 1.5  # after a detour the rover turns onto the new path: its heading is not checked meanwhile
PATH_CHECK_S = 2.0  # while patrolling, the plan this far beyond the target is checked against the memory
# A skid-steer turns on the spot to face a target further off its nose than FACE_RAD (below Rover's own pivot
# angle, WP_PIVOT_ANGLE 60 degrees), until it is within FACED_RAD; a target nearer than FACE_MIN_M is not
# faced (its bearing swings as the rover reaches it).
FACE_RAD = math.radians(50.0)
FACED_RAD = math.radians(10.0)
FACE_MIN_M = 0.5
FACE_S = 5.0  # 180 degrees at TURN_RATE_RAD_S, with a second to spare
CURVE_SAMPLE_S = 0.1  # the plan's bends are measured on points this far apart in plan time ...
CURVE_PREVIEW_S = 0.5  # ... from the rover to this far beyond the target: the rover slows with the target
# The planned path keeps this much more than the clearance from remembered returns: a return is a speck of a
# surface, and a detour costs nothing, where an avoidance costs a real rover seconds of braking and starting.
PLAN_MARGIN_M = 0.5
SPEED_LIMIT_FACTOR = 1.25  # the autopilot may go this much faster than the mission speed, to catch up
# Rangefinders only: the body's disc (width_m / 2) plus this must lie on ground seen free, else a skid looks. A
# body's corners reach past that disc and the pose is centimetres off: 0.1 m left nothing to spare.
SEEN_MARGIN_M = 0.2
# A return within this of a declared keep-out is the keep-out's (range noise, a circle drawn as a polygon),
# judged at this many points across a beam's width.
KNOWN_TOLERANCE_M = 0.3
KNOWN_ARC_POINTS = 5
LEARN_UPDATE_S = 5.0  # the learned obstacles reach the planner at most this often


@dataclass(frozen=True)
class PatrolConfig:
    speed_m_s: float
    arm: bool
    engage: str  # "wait" | "switch"
    prestream: bool  # PX4: Offboard needs a setpoint stream before the switch
    lead_s: float = 1.5
    link_timeout_s: float = 3.0
    retry_s: float = 2.0
    prestream_s: float = 1.5  # PX4 wants > 1 s of > 2 Hz setpoints before Offboard
    hold_timeout_s: float = 3.0
    lag_ok_s: float = 1.0  # the plan clock runs at full speed while at most this far ahead of the rover ...
    lag_hold_s: float = 3.0  # ... slows down beyond, and holds this far ahead
    far_m: float = 3.0  # the rover this far from the path it is credited with ...
    far_s: float = 8.0  # ... or held back this long: re-seed from where it is
    history_s: float = 30.0  # plan history kept for the planner's look-back
    pose_max_age_s: float = POSE_MAX_AGE_S
    stop_s: float = 2.0  # on shutdown, brake this long (or to a standstill) before asking for HOLD
    require_range: bool = False  # [obstacles] is set: no patrol until a range sensor has reported
    waiting_note_s: float = 10.0

    @classmethod
    def from_mission(cls, mission: Mission, prestream: bool) -> "PatrolConfig":
        return cls(mission.speed_m_s, mission.vehicle.arm, mission.vehicle.engage, prestream,
                   require_range=mission.obstacles.given)

@dataclass
class _Vehicle:
    """What the patrol last heard; plain bookkeeping, updated before every transition."""

    heartbeat_s: float = -math.inf
    in_control_mode: bool = False
    mode: str = ""
    armed: bool = False
    fix_ok: bool = False
    origin_known: bool = False
    pose: Position | None = None


@dataclass
class Status:
    """A snapshot for the track log."""

    state: State
    target: PositionTarget | None = None
    cell: str = ""
    system: str = ""


class Patrol:
    def __init__(self, mission: Mission, rng: np.random.Generator, config: PatrolConfig,
                 latch: LatchState = LatchState(), learned_cells: frozenset = frozenset()):
        """learned_cells: the cells of the yard learned in earlier runs (companion.learned_yard)."""
        self.mission = mission
        self.config = config
        self.state = State.CONNECTING
        self.latch = PilotLatch(latch)
        self.exit_code = 0
        self.view = ObstacleView.from_spec(mission.obstacles)
        self.memory = ObstacleMemory(mission.obstacles.memory_s, mission.vehicle.width_m / 2,
                                     mission.obstacles.clearance_m)
        self.seen = SeenGround(mission.obstacles.memory_s)
        self.learned = LearnedYard(learned_cells)
        self._cells = build_cells(mission)  # the POI pairs a learned obstacle must leave a way between
        self._area = PlanArea(mission.fence, (), ())  # what the planner keeps the path in
        self._area_revision: int | None = None  # the learned yard's revision _area was made from
        self._next_learn_s = -math.inf
        self._look: tuple[np.ndarray, float, float | None] | None = None  # (spot to look at, since, aimed at since)
        self._facing_since_s: float | None = None  # since when a skid-steer turns on the spot to face its target
        self._returning = False  # bringing the rover back in after a curve carried it past the fence
        self._reported_steering: Steering | None = None
        self.planner: Planner | None = None
        self.plan_t_s = 0.0
        self.target: PositionTarget | None = None
        self.avoidance: Avoidance | None = None
        self._rng = rng
        self._v = _Vehicle()
        self._out: list[Intent] = []
        self._state_since_s = 0.0
        self._last_tick_s: float | None = None
        self._last_request_s = -math.inf
        self._last_arm_s = -math.inf
        self._far_since_s: float | None = None
        self._detoured_s: float | None = None  # when the last detour re-seeded the plan
        self._progress_t_s = 0.0  # plan time the rover has really reached
        self._path: deque = deque()  # (plan t_s, east_m, north_m) sent and not yet passed
        self._stale_noted = False
        self._link_back_s = -math.inf
        self._waiting_noted_s: dict[str, float] = {}  # kind -> when a repeated "not patrolling" note last went out
        self._hold_since_s = math.inf  # when the first HOLD request of a shutdown went out
        self.fleet = fleet_picture(mission)  # on the daemon's clock: the bodies kept clear of
        # The planner's own, on plan time (its clock, which holds while the rover is held back): the draw asks
        # it about idleness and held POIs at plan times.
        self._plan_fleet = fleet_picture(mission)

    # -- the one entry point ----------------------------------------------------------------------

    def handle(self, event: Event) -> list[Intent]:
        self._out = []
        self._observe(event)
        if isinstance(event, Tick) and event.t_s >= self._next_learn_s and self.mission.obstacles.learn:
            self._plan_round_learned(event.t_s)
        handler = TRANSITIONS.get((self.state, type(event)))
        if handler is not None:
            handler(self, event)
        return self._out

    @property
    def pose(self) -> Position | None:
        return self._v.pose

    @property
    def status(self) -> Status:
        target = self.target if self.state is State.PATROLLING else None
        if self.planner is None:
            return Status(self.state, target)
        sp = self.planner.setpoint_at(self.plan_t_s)
        return Status(self.state, target, f"{sp.a}-{sp.b}", sp.system)

    # -- bookkeeping common to all states ----------------------------------------------------------

    def _observe(self, event: Event) -> None:
        v = self._v
        match event:
            case Heartbeat():
                v.heartbeat_s = event.t_s
                v.in_control_mode, v.mode, v.armed = event.in_control_mode, event.mode, event.armed
                change = self.latch.on_heartbeat(event.t_s, event.mode, event.in_control_mode, event.armed)
                if change:
                    self._note(event.t_s, "pilot", change)
            case NavStatus():
                v.fix_ok, v.origin_known = event.fix_ok, event.origin_known
            case PositionDoubted():
                v.pose = None
            case Position():
                last, v.pose = v.pose, event
                self.memory.standing(event.t_s, last is not None and _still(last, event))
                if self._keeps_to_seen_ground:
                    self.seen.occupy(event.t_s, event.east_m, event.north_m, self.mission.vehicle.width_m / 2)
            case DistanceSensor():
                self._remember(self.view.distance_sensor(event.t_s, event.sensor_id, event.orientation,
                                                         event.current_cm, event.min_cm, event.max_cm,
                                                         event.horizontal_fov_rad), event.measured_from)
            case ObstacleDistance():
                at = event.measured_from or v.pose
                heading = 0.0 if at is None else math.pi / 2 - at.yaw_rad
                self._remember(self.view.obstacle_distance(event.t_s, event.distances_cm, event.increment_deg,
                                                           event.increment_f_deg, event.angle_offset_deg,
                                                           event.min_cm, event.max_cm, event.frame, heading),
                               event.measured_from)
            case SteeringReport():
                self._reported_steering = Steering(event.steering)
                self._note(event.t_s, "steering", f"{event.steering} ({event.source}); in use: "
                                                  f"{self.steering.value}")
            case Rebooted():
                v.fix_ok = v.origin_known = False
                v.pose = None
                change = self.latch.on_reboot()
                if change:
                    self._note(event.t_s, "pilot", change)
            case PeerPosition() if self.fleet is not None:
                self.fleet.on_peer_position(event)
                self._plan_fleet.on_peer_position(dataclasses.replace(event, t_s=self._plan_clock_s()))
            case PeerIntent() if self.fleet is not None:
                self.fleet.on_peer_intent(event)
                self._plan_fleet.on_peer_intent(dataclasses.replace(event, t_s=self._plan_clock_s()))

    def _remember(self, beams, measured_from: MeasuredFrom | None) -> None:
        """Beams placed from where they were measured, else from the last position (never without one)."""
        pose = self._v.pose
        if beams is None or pose is None:
            return
        at = measured_from or pose
        declared, fence = self.mission.fence, self._area.fence
        if fence is not None and fence.keep_outs:
            # Declared or learned, the plan keeps a margin off it: no avoidance beyond the view's floor.
            self.view.explain(beams, _explained(beams, fence, at.east_m, at.north_m, at.yaw_rad))
        if declared is not None and declared.keep_outs:
            # What a declared keep-out explains is known already: nothing to learn or remember from it. A
            # learned obstacle's returns are still learned from and remembered: its outline is only what the
            # beams have shown on three passes, and the memory guards the body beside the rest.
            known = beams.known if not self._area.learned else \
                _explained(beams, declared, at.east_m, at.north_m, at.yaw_rad)
            beams = Beams(beams.t_s, beams.centre_rad, beams.half_width_rad, beams.distance_m, beams.hit & ~known)
        if self.mission.obstacles.learn:
            self.learned.observe(beams, at.east_m, at.north_m, at.yaw_rad)
        self.memory.record(beams, at.east_m, at.north_m, at.yaw_rad)
        if self._keeps_to_seen_ground:
            self.seen.paint(beams, at.east_m, at.north_m, at.yaw_rad)

    @property
    def learned_revision(self) -> int | None:
        """The learned yard's revision the planner keeps to: it changes when the learned obstacles do."""
        return self._area_revision

    @property
    def learned_keep_outs(self) -> tuple:
        """The learned obstacles the planner keeps the path off (KeepOut, learned=True)."""
        return self._area.learned

    def _plan_round_learned(self, t_s: float) -> None:
        """Give the planner the declared area with the obstacles learned since, and say what changed."""
        self._next_learn_s = t_s + LEARN_UPDATE_S
        if self.learned.revision == self._area_revision:
            return
        self._area_revision = self.learned.revision
        before = self._area
        area = plan_area(self.mission.fence, self.mission.pois, shapes(self.learned.learned_cells), self._cells)
        for line in area.dropped:
            if line not in before.dropped:
                self._note(t_s, "learned_dropped", line)
        if area.learned != before.learned:
            names = "; ".join(z.name for z in area.learned) or "none"
            self._note(t_s, "learned", f"{len(self.learned.learned_cells)} cell(s) of {CELL_M:g} m learned; "
                                       f"planned round: {names}")
        self._area = area
        if self.planner is not None:
            self.planner.use_fence(area.fence)

    @property
    def _keeps_to_seen_ground(self) -> bool:
        """A skid-steer that sees only straight ahead keeps to ground it has looked across: its beam is
        narrower than its body, and an obstacle beside the path is never in it, so it turns on the spot to
        look first. (Side rangefinders or a view all round see the flanks.) A car cannot look without driving
        there: asking it for seen ground near every return it had seen kept it avoiding 50-60 % of the time
        among SITL's posts; it keeps to the obstacle memory with PLAN_MARGIN_M to spare instead."""
        return self.view.sees_ahead_only and self.steering is Steering.SKID

    @property
    def steering(self) -> Steering:
        """The mission's [vehicle] steering, else what the autopilot reported; until then Ackermann, whose
        manoeuvres a skid-steer rover can drive as well."""
        configured = self.mission.vehicle.steering
        if configured != "auto":
            return Steering(configured)
        return self._reported_steering or Steering.ACKERMANN

    def _go(self, state: State, t_s: float, why: str = "") -> None:
        self._out.append(Note(t_s, "state", f"{self.state.value} -> {state.value}" + (f": {why}" if why else "")))
        self.state = state
        self._state_since_s = t_s

    def _emit(self, intent: Intent) -> None:
        self._out.append(intent)

    def _note(self, t_s: float, kind: str, detail: str) -> None:
        self._out.append(Note(t_s, kind, detail))

    def _note_waiting(self, t_s: float, kind: str, detail: str) -> None:
        """A reason the patrol does not start, repeated every waiting_note_s while it lasts."""
        if t_s - self._waiting_noted_s.get(kind, -math.inf) >= self.config.waiting_note_s:
            self._waiting_noted_s[kind] = t_s
            self._note(t_s, kind, detail)

    def _link_lost(self, t_s: float) -> bool:
        """No HEARTBEAT for link_timeout_s: go to LINK_LOST (commands stop) and say so."""
        if t_s - self._v.heartbeat_s <= self.config.link_timeout_s:
            return False
        self.avoidance = None
        self._go(State.LINK_LOST, t_s, "no heartbeat: commands stop")
        if self._ours():
            # A last stop, in case the link is half up, and so that PX4's re-sent setpoint is a standstill.
            self._emit(STOP)
        return True

    def _nav_ready(self, t_s: float) -> bool:
        """A 3-D fix, the EKF origin and a fresh pose: without them nothing may move (invariant 2)."""
        v = self._v
        return v.fix_ok and v.origin_known and v.pose is not None and t_s - v.pose.t_s <= self.config.pose_max_age_s

    def _ours(self) -> bool:
        return self._v.in_control_mode and self._v.armed and not self.latch.latched

    def _nav_lost(self, t_s: float) -> bool:
        """The fix or the pose stream went away while commanding: stop and wait for it."""
        if self._nav_ready(t_s):
            return False
        self.avoidance = None
        v = self._v
        why = "3-D fix lost" if not v.fix_ok else "no EKF origin" if not v.origin_known else \
            "position in doubt" if v.pose is None else "position stream stale"
        self._go(State.WAITING_FIX, t_s, f"{why}: stopped")
        self._emit(STOP)
        return True

    # -- transitions --------------------------------------------------------------------------------

    def _outside_fence(self, pose: Position) -> bool:
        """Beyond the fence itself or inside a keep-out itself, not just in a margin: no plan can start there."""
        fence = self.mission.fence
        return fence is not None and fence.breached(pose.east_m, pose.north_m)

    def _car_faces_out(self, pose: Position) -> bool:
        """A car back inside the fence but facing out: its turn round would take it out again."""
        return self.steering is Steering.ACKERMANN and faces_out(self.mission.fence, pose.east_m, pose.north_m,
                                                                 pose.yaw_rad)

    def _overshot(self, pose: Position) -> bool:
        """Carried a little way past the fence during this patrol (fence_return), not found far outside."""
        return self.planner is not None and \
            0.0 < self.mission.fence.beyond_fence_m(pose.east_m, pose.north_m) <= RETURN_MAX_M

    def _left_fence(self, t_s: float) -> bool:
        """The rover is outside the fence (a position jump, a push): stop, and wait for it to be brought back."""
        if not self._outside_fence(self._v.pose):
            return False
        self.avoidance = None
        self._go(State.ENGAGING, t_s, "the rover is outside the fence: stopped")
        self._emit(STOP)
        return True

    def _connecting_heartbeat(self, ev: Heartbeat) -> None:
        self._go(State.WAITING_FIX, ev.t_s, f"autopilot found, mode {ev.mode}")

    def _waiting_tick(self, ev: Tick) -> None:
        if self._link_lost(ev.t_s):
            return
        if self._nav_ready(ev.t_s):
            self._go(State.ENGAGING, ev.t_s, "position fix and EKF origin")
        elif self._ours() and self.planner is not None:
            self._emit(STOP)  # lost the position mid-patrol: keep the rover braked, not on its last target

    def _engaging_tick(self, ev: Tick) -> None:
        c, v, t = self.config, self._v, ev.t_s
        if self._link_lost(t):
            return
        if self.latch.latched:
            self._go(State.PAUSED, t, f"{self.latch.reason}: waiting for GUIDED/Offboard with the vehicle armed")
            return
        if not self._nav_ready(t):
            self._go(State.WAITING_FIX, t, "position lost")
            return
        if c.require_range and not self.view.has_sensors:
            self._note_waiting(t, "range_missing", "[obstacles] is set but no DISTANCE_SENSOR or OBSTACLE_DISTANCE "
                                                   "has arrived: not patrolling blind")
            if c.prestream:
                self._emit(self._hold_here())
            return
        if self._ours() and v.pose.t_s >= self._link_back_s:
            if self._outside_fence(v.pose) or self._returning and self._car_faces_out(v.pose):
                if self._overshot(v.pose) or self._returning and not self._outside_fence(v.pose):
                    self._returning = True
                    self._note_waiting(t, "outside_fence", f"rover at ({v.pose.east_m:.1f}, {v.pose.north_m:.1f}) "
                                                           "is just outside the fence: bringing it back in")
                    self._emit(way_back_in(self.mission.fence, self.memory, t, v.pose.east_m, v.pose.north_m,
                                           v.pose.yaw_rad, self.steering, self._avoidance_config().can_reverse,
                                           self.mission.vehicle.turn_radius_m))
                    return
                self._note_waiting(t, "outside_fence", f"rover at ({v.pose.east_m:.1f}, {v.pose.north_m:.1f}) is "
                                                       "outside the fence: not patrolling until it is brought back inside")
                self._emit(STOP)
                return
            self._start_patrol(t)
            return
        if c.prestream:
            self._emit(self._hold_here())
        streamed_enough = not c.prestream or t - self._state_since_s >= c.prestream_s
        if c.engage == "switch" and not v.in_control_mode and streamed_enough \
                and t - self._last_request_s >= c.retry_s:
            # ArduPilot answers DO_SET_MODE with FAILED until its EKF is happy: keep asking.
            self._last_request_s = t
            self._emit(RequestControl())
        # Arming only ever starts a patrol: after a disarm the pilot arms (invariant 1).
        if c.arm and not self.latch.had_control and v.in_control_mode and not v.armed \
                and t - self._last_arm_s >= c.retry_s:
            self._last_arm_s = t
            self._emit(Arm())

    def _patrol_tick(self, ev: Tick) -> None:
        t = ev.t_s
        if self._link_lost(t) or self._nav_lost(t) or self._left_fence(t):
            return
        pose = self._v.pose
        self.planner.rover_at(self._progress_t_s, pose.east_m, pose.north_m)
        ahead = self.view.ahead(t)
        dt = self._tick_dt(t)
        if self.view.has_sensors and ahead.state is Sector.UNKNOWN:
            # Stale range data is not "clear": stop and wait with the plan clock held.
            if not self._stale_noted:
                self._note(t, "range_stale", "no fresh range data ahead: stopped")
                self._stale_noted = True
            self._emit(STOP)
            return
        if self._stale_noted:
            self._note(t, "range_fresh", "range data back")
            self._stale_noted = False
        path = self._path_ahead(pose)  # both checks below read it; the plan does not move between them
        why, remembered = self._too_close(t, path)
        if why and not (remembered and self._detour(t, pose, why)):
            self._start_avoidance(t, why)
            return
        if self._keeps_to_seen_ground and self._looking(t, pose, path):
            return
        self._advance_plan(t, dt, pose)

    def _turning_onto_detour(self, t_s: float) -> bool:
        return self._detoured_s is not None and t_s - self._detoured_s < DETOUR_TURN_S

    def _reachable(self, pose: Position, target: PositionTarget) -> PositionTarget:
        """A car's target: swung so that it needs no turn tighter than the car's. A target the car must turn
        round to reach is swung to the side whose turn keeps further inside the fence (pure pursuit would
        take the shorter way round, which near the fence can lead out of it). A swing is never taken out of
        the fence: the gate would stop the rover there, and the same turn would come round again after every
        re-seed. The path's own point is inside."""
        radius, fence = self.mission.vehicle.turn_radius_m, self.mission.fence
        side = None
        if fence is not None:
            room = {s: _turn_room_m(fence, pose, radius, s) for s in (1.0, -1.0)}
            side = max(room, key=room.get) if min(room.values()) < 0 else None
        swung = within_turn_radius(pose, target, radius, side)
        if fence is None or fence.contains(swung.east_m, swung.north_m):
            return swung
        return target

    def _detour(self, t_s: float, pose: Position, why: str) -> bool:
        """Steer round what the memory holds without stopping: re-seed the chaos from where the rover is, in
        stride, with a zhat whose next LOOKAHEAD_S of path keeps PLAN_MARGIN_M more than the clearance from
        every remembered return and heads roughly the rover's way (lookahead.clear_zhat). False, and nothing
        changed, when no draw does: the paper's avoidance then takes over."""
        zhat, rejected = clear_zhat(self.mission, self.planner, self.plan_t_s, self.memory, self._rng, pose.east_m,
                                    pose.north_m, pose.yaw_rad, LOOKAHEAD_S * self.config.speed_m_s,
                                    PLAN_MARGIN_M)
        if rejected >= CANDIDATES:
            return False
        self._note(t_s, "detour", f"{why}: re-seeded in stride at ({pose.east_m:.2f}, {pose.north_m:.2f}), "
                                  f"zhat {zhat:.2f} after {rejected} rejected draw(s)")
        self._reseed(pose, zhat)
        self._detoured_s = t_s
        return True

    def _patrol_range(self, ev: DistanceSensor | ObstacleDistance) -> None:
        # React to a return at once rather than at the next tick: at 1 m/s a tick is 10 cm of travel. The
        # memory's body-clearance checks wait for the tick. A single far reading cannot block the way.
        if isinstance(ev, DistanceSensor) and ev.current_cm >= 100 * self.mission.obstacles.trigger_distance_m:
            return
        ahead = self.view.ahead(ev.t_s)
        if ahead.state is Sector.BLOCKED:
            self._start_avoidance(ev.t_s, f"obstacle {ahead.nearest_m:.2f} m ahead")

    def _too_close(self, t_s: float, path: np.ndarray) -> tuple[str, bool]:
        """Why the rover must avoid now ("" if it need not), and whether only the memory says so (which a
        detour may settle): a return closer than the trigger in the sector ahead, or a remembered one within
        the body's reach along the next trigger distance of its heading or of the path it was sent along."""
        ahead = self.view.ahead(t_s)
        if ahead.state is Sector.BLOCKED:
            return f"obstacle {ahead.nearest_m:.2f} m ahead", False
        pose = self._v.pose
        peer = self._peer_ahead(t_s, pose, path)
        if peer:
            return peer, False
        if pose is None or not len(self.memory.points(t_s)):
            return "", False  # nothing remembered: no path can be blocked (the usual case on open ground)
        trigger = self.mission.obstacles.trigger_distance_m
        heading = straight_path(pose.east_m, pose.north_m, pose.yaw_rad, trigger)
        # Right after a detour the nose still points the old way: the new path, checked below, is what counts.
        if not self._turning_onto_detour(t_s) and self.memory.path_blocked(t_s, heading):
            return f"remembered obstacle within {trigger:g} m ahead", True
        # The path sent and not yet passed, and the next seconds of the plan beyond it.
        if self.memory.path_blocked(t_s, path, PLAN_MARGIN_M):
            return "remembered obstacle on the path", True
        return "", False

    # -- the other rovers of a fleet -----------------------------------------------------------------

    def _plan_clock_s(self) -> float:
        """The plan time the planner has reached: the patrol asks it this far beyond the plan clock."""
        return self.plan_t_s + self.config.lead_s + PATH_CHECK_S

    def _peer_keep_m(self) -> float:
        """How far another rover's body is kept when the patrol steers: separation_m, plus a stopping distance
        at patrol speed for each of the two, which may be closing head on, so that both have turned away
        before either gate has to stop its rover."""
        if self.fleet is None:
            return 0.0
        return self.mission.fleet.separation_m + 2 * stopping_distance_m(self.config.speed_m_s)

    def _peers_xy(self, t_s: float) -> np.ndarray:
        if self.fleet is None:
            return np.zeros((0, 2))
        return np.array([(p.east_m, p.north_m) for p in self.fleet.peers(t_s)]).reshape(-1, 2)

    def _peer_ahead(self, t_s: float, pose: Position | None, path: np.ndarray) -> str:
        """Why another rover makes the patrol avoid now ("" if it need not): a live peer within the keep
        (_peer_keep_m) and the target's lead, with the rover's heading over its stopping distance or the path
        it was sent along bringing it within the keep of it, closer than it is now."""
        peers = self._peers_xy(t_s)
        if pose is None or not len(peers):
            return ""
        d = np.hypot(peers[:, 0] - pose.east_m, peers[:, 1] - pose.north_m)
        keep = self._peer_keep_m()
        near = peers[d < keep + self.config.lead_s * self.config.speed_m_s]
        if not len(near):
            return ""
        heading = straight_path(pose.east_m, pose.north_m, pose.yaw_rad, stopping_distance_m(self.config.speed_m_s))
        if not closes_in(heading, near, keep) and not closes_in(path, near, keep):
            return ""
        return f"another rover {float(d.min()):.2f} m away, in the way"

    @property
    def cell(self) -> tuple[str, str] | None:
        """The POI names of the cell patrolled now; None before the patrol starts."""
        if self.planner is None:
            return None
        sp = self.planner.setpoint_at(self.plan_t_s)
        return sp.a, sp.b

    def _path_ahead(self, pose: Position) -> np.ndarray:
        """Body centres from the rover along the path sent and not yet passed, and the next seconds of the
        plan beyond it."""
        ahead_s = self.plan_t_s + self.config.lead_s + np.arange(0.5, PATH_CHECK_S + 0.01, 0.5)
        planned = self.planner.positions_at(ahead_s.tolist())
        return np.array([(pose.east_m, pose.north_m)] + [(e, n) for _, e, n in self._path] + planned)

    # -- a skid-steer that sees only straight ahead: keeping to seen ground ---------------------------

    def _unseen(self, t_s: float, path: np.ndarray):
        """The nearest spot of ground not seen free that the body would cover along the first
        trigger_distance_m of path, before it reaches a keep-out, or None."""
        points = _resampled(path, self.mission.obstacles.trigger_distance_m)
        fence = self._area.fence
        if fence is not None and fence.keep_outs:
            # Ground the body would cover only once it reaches a keep-out (declared or learned) is the
            # planner's to keep off, not the rover's to look at: the keep-out shows no ground free, and the
            # look would end in an avoidance of it.
            reach = fence.near_keep_out(points, self._seen_radius_m() + KNOWN_TOLERANCE_M)
            points = points[:int(np.argmax(reach))] if reach.any() else points
            if not len(points):
                return None
        found = self.seen.first_unseen(t_s, points, self._seen_radius_m())
        return None if found is None else found[1]

    def _seen_radius_m(self) -> float:
        return self.mission.vehicle.width_m / 2 + SEEN_MARGIN_M

    def _unseen_on_the_way(self, t_s: float, pose: Position, path: np.ndarray):
        """_unseen along the path sent, or else along the rover's heading: in the next metres the body goes
        where its nose points as much as where the plan bends, and cuts a bend's inside."""
        spot = self._unseen(t_s, path)
        if spot is None:
            heading = straight_path(pose.east_m, pose.north_m, pose.yaw_rad, self.mission.obstacles.trigger_distance_m)
            spot = self._unseen(t_s, heading)
        return spot

    def _looking(self, t_s: float, pose: Position, path: np.ndarray) -> bool:
        """A skid-steer about to drive onto ground no beam has looked across turns on the spot to look at it
        first, the plan clock held; True while it does. A spot a look did not show free is an obstacle's; one it
        did show may leave others beside it to look at."""
        if self._look is not None:
            spot, since, aimed_s = self._look
            # Aimed from where the rover is now: it may still be rolling to a stop when the look begins.
            turn = look_turn(math.atan2(spot[1] - pose.north_m, spot[0] - pose.east_m), pose.yaw_rad, t_s - since)
            if turn is not None and aimed_s is None:
                self._emit(turn)
                return True
            shown = self.seen.shown(t_s, spot)
            if not shown and (aimed_s is None or t_s - aimed_s < LOOK_DWELL_S):
                # Aimed: stand a moment for the beam to catch up (look_dwell).
                self._look = (spot, since, t_s if aimed_s is None else aimed_s)
                self._emit(STOP)
                return True
            self._look = None
            if not shown:
                # Remembered as an obstacle's, so that the avoidance keeps the body clear of it rather than
                # turning until its beam is clear and driving over it.
                self.memory.suppose(t_s, spot)
                self._start_avoidance(t_s, f"ground at ({spot[0]:.1f}, {spot[1]:.1f}) not seen free after a look")
                return True
        spot = self._unseen_on_the_way(t_s, pose, path)
        if spot is None:
            return False
        self._look = (spot, t_s, None)
        self._note(t_s, "look", f"ground at ({spot[0]:.1f}, {spot[1]:.1f}) not seen yet: turning to look")
        return self._looking(t_s, pose, path)

    def _avoidance_config(self) -> AvoidanceConfig:
        o, v = self.mission.obstacles, self.mission.vehicle
        # PX4 rovers cannot reverse in Offboard (velocity setpoints backwards make a car circle forward).
        return AvoidanceConfig(self.config.speed_m_s, self.steering, v.autopilot == "ardupilot", v.turn_radius_m,
                               o.trigger_distance_m, o.clear_distance_m, self._move_on_m(), o.boxed_in_s,
                               self.view.sees_ahead_only)

    def _start_avoidance(self, t_s: float, why: str) -> None:
        pose = self._v.pose
        self._look = None
        self.avoidance = Avoidance(t_s, self._avoidance_config())
        self._go(State.AVOIDING, t_s, why)
        self._note(t_s, "avoid_start", f"{why} at ({pose.east_m:.2f}, {pose.north_m:.2f}), "
                                       f"{self.steering.value} steering")
        self._emit(STOP)

    def _avoid_tick(self, ev: Tick) -> None:
        t = ev.t_s
        if self._link_lost(t) or self._nav_lost(t) or self._left_fence(t):
            return
        self._tick_dt(t)
        pose = self._v.pose
        self.planner.rover_at(self._progress_t_s, pose.east_m, pose.north_m)  # a pass while avoiding counts
        a = self.avoidance
        seen = Surroundings(t, self.view.ahead(t), self.view.behind(t), self.view.longest_range(t), self.memory,
                            self.mission.fence, self.view.fresh_beams(t),
                            self.seen if self._keeps_to_seen_ground else None, self._seen_radius_m(),
                            self._peers_xy(t), self._peer_keep_m())
        command = a.step(seen, pose.east_m, pose.north_m, pose.yaw_rad, pose.speed_m_s)
        notes, messages = a.drain()
        for kind, detail in notes:
            self._note(t, kind, detail)
        for message in messages:
            self._emit(message)
        if command is not None:
            self._emit(command)
            return
        zhat, rejected = clear_zhat(self.mission, self.planner, self.plan_t_s, self.memory, self._rng,
                                    pose.east_m, pose.north_m, pose.yaw_rad, LOOKAHEAD_S * self.config.speed_m_s)
        self._note(t, "avoid_end", f"after {t - a.started_s:.1f} s, {a.turns} manoeuvre(s); re-seeded at "
                                   f"({pose.east_m:.2f}, {pose.north_m:.2f}), zhat {zhat:.2f} after "
                                   f"{rejected} rejected draw(s)")
        self.avoidance = None
        self._reseed(pose, zhat)
        self._go(State.PATROLLING, t, "obstacle left behind")
        self._advance_plan(t, 0.0, pose)

    def _patrol_heartbeat(self, ev: Heartbeat) -> None:
        if not self._ours():
            self.avoidance = None
            why = f"mode {ev.mode}" if not ev.in_control_mode else "disarmed"
            self._go(State.PAUSED, ev.t_s, f"{why}: control taken over, commands stop")

    def _paused_heartbeat(self, ev: Heartbeat) -> None:
        if self._ours():
            self._go(State.ENGAGING, ev.t_s, f"mode {ev.mode} given back with the vehicle armed")

    def _paused_tick(self, ev: Tick) -> None:
        if self._link_lost(ev.t_s):
            return
        if self.config.prestream and self._v.pose is not None:
            # PX4 lets the pilot give Offboard back only while setpoints stream, and ignores them in any
            # other mode; a hold-where-you-are target makes the hand-back a standstill.
            self._emit(self._hold_here())

    def _link_lost_heartbeat(self, ev: Heartbeat) -> None:
        self._link_back_s = ev.t_s
        if self._ours():
            self._go(State.ENGAGING, ev.t_s, "link back: resume from the rover's position")
        else:
            self._go(State.PAUSED, ev.t_s, f"link back in mode {ev.mode}")

    def _position_doubted(self, ev: PositionDoubted) -> None:
        self._nav_lost(ev.t_s)  # at once: a range event before the next tick must not start an avoidance blind

    def _rebooted(self, ev: Rebooted) -> None:
        self.avoidance = None
        self._go(State.WAITING_FIX, ev.t_s, "autopilot rebooted")

    def _shutdown(self, ev: ShutdownRequested) -> None:
        self._stop_and_hold(ev.t_s, "shutdown", 0)

    def _fault(self, ev: Fault) -> None:
        self._note(ev.t_s, "fault", ev.detail)
        self._stop_and_hold(ev.t_s, f"fault ({ev.detail})", 1)

    def _stop_and_hold(self, t_s: float, why: str, code: int) -> None:
        """Hand the rover back at a standstill: brake while still in control, then ask for HOLD (invariant 5).
        After a link loss the last mode seen is still ours and the rover drives on to its last target, so
        both are worth trying in case the link is half up."""
        self.exit_code = code
        self.avoidance = None
        holding = self.state in (State.PATROLLING, State.AVOIDING, State.ENGAGING, State.LINK_LOST,
                                 State.WAITING_FIX) and self._ours()
        if holding:
            self._go(State.STOPPING, t_s, f"{why}: brake, then hold")
            self._last_request_s = -math.inf
            self._hold_since_s = math.inf
            self._emit(STOP)
        else:
            self._finish(t_s, why)

    def _stopping_tick(self, ev: Tick) -> None:
        c, v, t = self.config, self._v, ev.t_s
        if not v.in_control_mode or t - self._hold_since_s >= c.hold_timeout_s:
            self._finish(t, "hold" if not v.in_control_mode else "hold not confirmed")
            return
        moving = v.pose is None or abs(v.pose.speed_m_s) >= STOPPED_SPEED_M_S
        if self._hold_since_s == math.inf and moving and t - self._state_since_s < c.stop_s:
            self._emit(STOP)  # brake while still in control, so the hand-back is a standstill
            return
        if t - self._last_request_s >= 1.0:
            self._last_request_s = t
            self._hold_since_s = min(self._hold_since_s, t)
            self.latch.asked_for_hold(t)
            self._emit(RequestHold())

    def _stopping_heartbeat(self, ev: Heartbeat) -> None:
        if not ev.in_control_mode:
            self._finish(ev.t_s, f"mode {ev.mode}")

    def _finish(self, t_s: float, why: str) -> None:
        self.latch.patrol_ended()
        self._go(State.STOPPED, t_s, why)
        self._emit(Exit(self.exit_code))

    # -- the moving target --------------------------------------------------------------------------

    def _tick_dt(self, t_s: float) -> float:
        dt = 0.0 if self._last_tick_s is None else min(max(t_s - self._last_tick_s, 0.0), 0.5)
        self._last_tick_s = t_s
        return dt

    def _move_on_m(self) -> float:
        o = self.mission.obstacles
        return o.clear_distance_m - o.trigger_distance_m

    def _hold_here(self) -> PositionTarget:
        p = self._v.pose
        return PositionTarget(p.east_m, p.north_m, 0.0, 0.0, p.yaw_rad)

    def _start_patrol(self, t_s: float) -> None:
        pose = self._v.pose
        self._returning = False
        if self.planner is None:
            self.planner = Planner(self.mission, self._rng, pose.east_m, pose.north_m, 0.0, fleet=self._plan_fleet)
            self.planner.use_fence(self._area.fence)
            self.plan_t_s = 0.0
            why = "patrol starts"
        else:
            self._reseed(pose)
            why = "patrol resumes from the rover's position"
        self._last_tick_s = t_s
        self._restart_progress(pose)
        self._go(State.PATROLLING, t_s, why)
        self._emit(SpeedLimit(SPEED_LIMIT_FACTOR * self.config.speed_m_s))
        self._advance_plan(t_s, 0.0, pose)

    def _clear_zhat(self, pose: Position) -> float:
        return clear_zhat(self.mission, self.planner, self.plan_t_s, self.memory, self._rng, pose.east_m,
                          pose.north_m, pose.yaw_rad, LOOKAHEAD_S * self.config.speed_m_s)[0]

    def _reseed(self, pose: Position, zhat: float | None = None) -> None:
        self.planner.reseed(self.plan_t_s, pose.east_m, pose.north_m, zhat)
        self._restart_progress(pose)

    def _restart_progress(self, pose: Position) -> None:
        self._far_since_s = None
        self._progress_t_s = self.plan_t_s
        self._path = deque([(self.plan_t_s, pose.east_m, pose.north_m)])

    def _progress(self, pose: Position) -> float:
        """Plan time of the path point nearest the rover, searched forward from its last progress; returns
        the rover's distance from that point. The path is what was sent, so a blocked rover is credited
        with nothing however the path winds around it later."""
        path = self._path
        best_i, best_d2 = 0, math.inf
        for i, (_, e, n) in enumerate(path):
            d2 = (e - pose.east_m) ** 2 + (n - pose.north_m) ** 2
            if d2 < best_d2:
                best_i, best_d2 = i, d2
        for _ in range(best_i):
            path.popleft()
        self._progress_t_s = max(self._progress_t_s, path[0][0])
        return math.sqrt(best_d2)

    @property
    def _curves_unseen(self) -> bool:
        """A car that sees only ahead: its beam does not look round the curves it takes, and it cannot turn
        on the spot to look first (a skid-steer keeps to seen ground instead)."""
        return self.view.sees_ahead_only and self.steering is Steering.ACKERMANN

    def _curve_speed_m_s(self) -> float:
        """How fast the plan may carry the car along the path from the rover to just beyond its target
        (beam_speed): the target slows at a bend and the rover, following it, has slowed by the time it gets there."""
        end_s = self.plan_t_s + self.config.lead_s + CURVE_PREVIEW_S
        path = np.array(self.planner.positions_at(np.arange(self._progress_t_s, end_s, CURVE_SAMPLE_S).tolist()))
        return curve_speed_m_s(max_curvature_1_m(path), self.memory.reach_m, self.config.speed_m_s)

    def _facing_turn(self, t_s: float, pose: Position, sp) -> TurnOnSpot | None:
        """A skid-steer whose next target lies far off its nose turns on the spot to face it first, rather
        than leave the turn to Rover: Rover pivots (WP_PIVOT_ANGLE) with its input-shaped target frozen where
        it was, and afterwards chases that target's old position and velocity (AR_WPNav::update skips the
        shaping while pivoting), a loop of metres off the path at up to 1.5 m/s on real SITL. A turn that
        has not brought the target round within FACE_S is left to Rover."""
        d_e, d_n = sp.east_m - pose.east_m, sp.north_m - pose.north_m
        off = wrap_pi(math.atan2(d_n, d_e) - pose.yaw_rad)
        facing = self._facing_since_s is not None
        if math.hypot(d_e, d_n) < FACE_MIN_M or abs(off) <= (FACED_RAD if facing else FACE_RAD) or \
                facing and t_s - self._facing_since_s > FACE_S:
            self._facing_since_s = None
            return None
        if not facing:
            self._facing_since_s = t_s
        return TurnOnSpot(math.copysign(TURN_RATE_RAD_S, off))

    def _advance_plan(self, t_s: float, dt_s: float, pose: Position) -> None:
        c, planner = self.config, self.planner
        off_path_m = self._progress(pose)
        lag_s = self.plan_t_s - self._progress_t_s
        rate = min(max((c.lag_hold_s - lag_s) / (c.lag_hold_s - c.lag_ok_s), 0.0), 1.0)
        if self._curves_unseen:
            rate = min(rate, self._curve_speed_m_s() / c.speed_m_s)
        if self.steering is Steering.SKID:
            ahead = planner.setpoint_at(self.plan_t_s + c.lead_s)
            turn = self._facing_turn(t_s, pose, ahead)
            if turn is not None:
                # The plan clock waits for the turn; the target it faces is the one the patrol heads for.
                self.target = PositionTarget(ahead.east_m, ahead.north_m, 0.0, 0.0, ahead.yaw_rad)
                self._emit(turn)
                return
        self.plan_t_s += rate * dt_s
        if off_path_m > c.far_m or rate < HELD_RATE:
            if self._far_since_s is None:
                self._far_since_s = t_s
            elif t_s - self._far_since_s >= c.far_s:
                why = f"{off_path_m:.1f} m off the path" if off_path_m > c.far_m else f"held for {c.far_s:g} s"
                self._note(t_s, "far_behind", f"{why}: re-seeding from the rover's position")
                sent_on = self.target is not None and math.hypot(
                    self.target.east_m - pose.east_m, self.target.north_m - pose.north_m) > 0.5 * c.lead_s * c.speed_m_s
                if sent_on and abs(pose.speed_m_s) < STOPPED_SPEED_M_S:
                    # Standing while sent on: something no sensor shows is holding it. Remember it, and
                    # re-seed on a path that keeps clear of it. (A target at its wheels is no errand.)
                    self.memory.bump(t_s, pose.east_m, pose.north_m, pose.yaw_rad)
                self._reseed(pose, self._clear_zhat(pose))
        else:
            self._far_since_s = None
        sp = planner.setpoint_at(self.plan_t_s + c.lead_s)
        for e in planner.drain_events():
            self._note(t_s, f"plan_{e.kind}", e.detail)
        planner.forget_before(self.plan_t_s - c.history_s)
        self._path.append((sp.t_s, sp.east_m, sp.north_m))
        target = PositionTarget(sp.east_m, sp.north_m, sp.vel_east_m_s * rate, sp.vel_north_m_s * rate, sp.yaw_rad)
        if self.steering is Steering.ACKERMANN:
            target = self._reachable(pose, target)
        self.target = target
        self._emit(self.target)


STILL_M = 0.02  # a pose this close to the last one, at a standstill and ...
STILL_YAW_RAD = math.radians(1.0)  # ... turned no more than this, is the rover standing still


def _still(last: Position, now: Position) -> bool:
    return (abs(now.speed_m_s) < STOPPED_SPEED_M_S and math.hypot(now.east_m - last.east_m, now.north_m - last.north_m)
            < STILL_M and abs(wrap_pi(now.yaw_rad - last.yaw_rad)) < STILL_YAW_RAD)


def _explained(beams, fence, east_m: float, north_m: float, yaw_rad: float) -> np.ndarray:
    """Which returns a declared keep-out explains: some point of the beam's arc at the return's distance lies
    within KNOWN_TOLERANCE_M of one (a wide sector's return may come from anywhere across it)."""
    across = np.linspace(-1.0, 1.0, KNOWN_ARC_POINTS)
    bearings = beams.centre_rad[:, None] + beams.half_width_rad[:, None] * across[None, :]
    enu = yaw_rad - bearings  # body bearings are clockwise from the nose
    distance = np.nan_to_num(beams.distance_m, nan=0.0)[:, None]
    points = np.stack([east_m + distance * np.cos(enu), north_m + distance * np.sin(enu)], axis=-1)
    near = fence.near_keep_out(points.reshape(-1, 2), KNOWN_TOLERANCE_M).reshape(points.shape[:2])
    return beams.hit & ~np.isnan(beams.distance_m) & near.any(axis=1)


def _turn_room_m(fence, pose: Position, radius_m: float, side: float) -> float:
    """How far the car's tightest turn to `side` keeps inside the fence (negative: it leaves it)."""
    e, n = turn_centre(pose, radius_m, side)
    inside = fence.contains(e, n)
    return (fence.clearance_m(e, n) if inside else -fence.distance_m(e, n)) - radius_m


def _any(states, event_type, handler) -> dict:
    return {(s, event_type): handler for s in states}


_LIVE = (State.CONNECTING, State.WAITING_FIX, State.ENGAGING, State.PATROLLING, State.AVOIDING, State.PAUSED,
         State.LINK_LOST)

# The transition table: (state, event type) -> handler. Anything else only updates the bookkeeping.
TRANSITIONS: dict[tuple[State, type], Callable[[Patrol, Event], None]] = {
    (State.CONNECTING, Heartbeat): Patrol._connecting_heartbeat,
    (State.WAITING_FIX, Tick): Patrol._waiting_tick,
    (State.ENGAGING, Tick): Patrol._engaging_tick,
    (State.PATROLLING, Tick): Patrol._patrol_tick,
    (State.PATROLLING, Heartbeat): Patrol._patrol_heartbeat,
    (State.PATROLLING, DistanceSensor): Patrol._patrol_range,
    (State.PATROLLING, ObstacleDistance): Patrol._patrol_range,
    (State.AVOIDING, Tick): Patrol._avoid_tick,
    **_any((State.PATROLLING, State.AVOIDING), PositionDoubted, Patrol._position_doubted),
    (State.AVOIDING, Heartbeat): Patrol._patrol_heartbeat,
    (State.PAUSED, Heartbeat): Patrol._paused_heartbeat,
    (State.PAUSED, Tick): Patrol._paused_tick,
    (State.LINK_LOST, Heartbeat): Patrol._link_lost_heartbeat,
    (State.STOPPING, Tick): Patrol._stopping_tick,
    (State.STOPPING, Heartbeat): Patrol._stopping_heartbeat,
    **_any((State.WAITING_FIX, State.ENGAGING, State.PATROLLING, State.AVOIDING, State.PAUSED), Rebooted,
           Patrol._rebooted),
    **_any(_LIVE, ShutdownRequested, Patrol._shutdown),
    **_any(_LIVE, Fault, Patrol._fault),
}


def _resampled(path: np.ndarray, length_m: float, step_m: float = 0.1) -> np.ndarray:
    """Points every step_m along the polyline path, for its first length_m."""
    seg = np.hypot(*np.diff(path, axis=0).T)
    along = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.arange(0.0, min(length_m, along[-1]) + 1e-9, step_m)
    return np.column_stack([np.interp(s, along, path[:, 0]), np.interp(s, along, path[:, 1])])
