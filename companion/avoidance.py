"""Obstacle avoidance of the paper's section 4.2 / Figure 11, for the steering the rover has, as a small
sans-IO state machine that never freezes.

A return too close ahead: stop, turn left until the way ahead is clear beyond the clear distance, drive on
a short way, then hand back to the planner, which re-seeds the chaos from where the rover is. How the rover
turns left depends on its steering:
- skid-steer pivots on the spot (the paper's manoeuvre); one that sees only ahead turns its beam onto ground
  the way out would drive its body over and no beam has shown, and back, before it moves on (what the look
  does not show is taken to be an obstacle's);
- a car (Ackermann) cannot turn standing still: it drives a forward left arc of `turn_radius_m` when the arc
  is free, otherwise a three-point turn - back up with the wheels turned the other way (the nose still
  swings left), then forward on full left lock - reversing only a short way and slowly unless a rear
  sensor sees free space behind it. Without reverse (PX4) it has forward arcs only. A car still rolling
  when the avoidance starts turns into its first arc at once, at patrol speed, if the arc is free: stopping
  first costs a real rover a second and a metre each way.
Moving on, the way is judged again every tick: returns and the memory along the heading chosen, and for a
skid-steer that sees only ahead unseen ground along where its nose points, which drifts from that heading.
Every motion is checked against the obstacle memory with the whole body: no motion that brings the body
closer than half its width plus the clearance to a remembered return is started or continued; nor one that
leaves the fence (shrunk by its margin), which the safety gate would replace by a stop, so that near the
fence the rover turns towards the inside instead of pushing against the gate until the ladder runs out.

Nothing lasts for ever (an escalation ladder, `boxed_in_s` in all): the manoeuvre; then backing up further;
then heading for a way out (the one seen furthest, else the longest range), turning either way; then HOLD -
stand still, tell the ground station (STATUSTEXT) and keep watching, starting again on its own the moment a
way opens. Each step is reported in `notes` for the log. Unknown range data (stale) stops the rover in whatever phase it is in.

ENU conventions: yaw_rad from east counter-clockwise, so a left turn is a positive yaw rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from companion.beam_speed import curve_speed_m_s
from companion.obstacle_memory import ObstacleMemory, arc_path, inside_edges, spread_across, straight_path
from companion.obstacles import Sector, SectorView
from companion.seen_ground import SeenGround
from geo.angles import wrap_pi
from geo.fence import Fence

STOPPED_SPEED_M_S = 0.1
STOP_TIMEOUT_S = 3.0  # a rover that reports a small creep still turns after this long
STUCK_S = 3.0  # moving without getting anywhere for this long (pushing against something): try again
TURN_RATE_RAD_S = math.radians(45.0)
# A look turns faster: the beam still crosses every bearing it sweeps (about 6 degrees between Rover's 14 Hz
# DISTANCE_SENSOR messages, against a 10 degree beam), and a skid-steer seeing only ahead looks every few metres.
LOOK_TURN_RATE_RAD_S = math.radians(90.0)
ARC_SPEED_M_S = 0.4  # slow enough to stop within the clearance when something new shows up
ARC_CHECK_RAD = math.radians(45.0)  # an arc is started or continued only while this much of it is free
REVERSE_SLOW_M_S = 0.2  # backing up blind ...
REVERSE_BLIND_M = 0.5  # ... this far at most, and only over ground it has come forward over since it last backed up
MIN_REVERSE_M = 0.05  # less room than this behind: no backing up
REVERSE_FAST_M_S = 0.4  # backing up into space a rear sensor sees free ...
REVERSE_SEEN_MAX_M = 2.0  # ... up to this far
BACK_UP_M = 1.5  # the ladder's second step backs up this far (or what the rear sensor allows)
ALIGNED_RAD = math.radians(10.0)
OPENED_GAIN_M = 1.0  # a hold ends when a sensor sees this much further than it did when the hold began
WAY_HEADINGS = 24  # the headings a way out is looked for along (ENU, evenly spaced), besides the nose's
HOLD_LOOK_S = 1.0  # a hold looks for a way out this often
LOOK_S = 3.0  # a skid-steer turns to look at unseen ground (and back) for this long at most each way
LOOK_ALIGNED_RAD = math.radians(5.0)
# A look that has aimed the beam at a spot not yet shown free stands this long before it judges: on real
# ArduPilot the beam is placed from a yaw that lags the turn, so the last beams of a turn fell short of the spot
# and 8 of 12 spots a look did not show lay metres from any post.
LOOK_DWELL_S = 0.5
HELD_MATCH_RAD = math.radians(1.0)  # a beam is compared with the held beams covering its centre this closely
SETTLED_RAD = math.radians(1.0)  # a hold's baseline is what the beams see once the rover turns less than this a look
# A motion that starts in the fence's (or a keep-out's) margin may take the body this much further into it: a
# car arcing away from a keep-out first swings its nose a few millimetres towards it, and refusing that left
# every forward arc blocked and a car beside a wall end holding there for the rest of a run.
MARGIN_APPROACH_TOLERANCE_M = 0.05
SEVERITY_WARNING = 4  # MAV_SEVERITY_WARNING
SEVERITY_NOTICE = 5


class Steering(Enum):
    SKID = "skid"
    ACKERMANN = "ackermann"


@dataclass(frozen=True)
class TurnOnSpot:
    """Stand still and turn at yaw_rate_rad_s (ENU: positive = left); a rate of 0 brakes to a stop.
    Only skid-steer rovers can follow a non-zero rate."""

    yaw_rate_rad_s: float


@dataclass(frozen=True)
class Heading:
    """Drive along yaw_rad (ENU) at speed_m_s."""

    yaw_rad: float
    speed_m_s: float


@dataclass(frozen=True)
class Drive:
    """Drive at speed_m_s along the body's axis (negative: backwards) turning at yaw_rate_rad_s (ENU,
    positive = the nose swings left, whichever way the wheels roll): arcs and three-point turns."""

    speed_m_s: float
    yaw_rate_rad_s: float


@dataclass(frozen=True)
class StatusText:
    """A line for the ground station (MAVLink STATUSTEXT); severity as MAV_SEVERITY."""

    severity: int
    text: str


STOP = TurnOnSpot(0.0)


def look_turn(aim_rad: float, yaw_rad: float, looking_s: float) -> TurnOnSpot | None:
    """The turn on the spot that brings the beam onto aim_rad (ENU), the shorter way; None once it is there
    or the look has lasted LOOK_S."""
    off = wrap_pi(aim_rad - yaw_rad)
    if abs(off) > LOOK_ALIGNED_RAD and looking_s < LOOK_S:
        return TurnOnSpot(math.copysign(LOOK_TURN_RATE_RAD_S, off))
    return None


class Phase(Enum):
    STOPPING = "stopping"
    TURNING = "turning"  # on the spot (skid)
    ARCING = "arcing"  # forward arc (Ackermann)
    REVERSING = "reversing"
    MOVING_ON = "moving_on"
    LOOKING = "looking"  # on the spot (skid), at ground the way out would cross that no beam has shown, and back
    HOLDING = "holding"  # boxed in
    DONE = "done"


class Rung(Enum):
    """The escalation ladder, each step given a third of boxed_in_s."""

    MANOEUVRE = "manoeuvre"
    BACK_UP = "back up further"
    LONGEST_RANGE = "head for the longest range"


@dataclass(frozen=True)
class AvoidanceConfig:
    speed_m_s: float
    steering: Steering
    can_reverse: bool  # ArduPilot: velocity + yaw rate with vx < 0; PX4 rovers cannot reverse in Offboard
    turn_radius_m: float
    trigger_distance_m: float
    clear_distance_m: float
    move_on_m: float
    boxed_in_s: float
    sees_ahead_only: bool = False  # one forward beam: it does not look round an arc (beam_speed)


@dataclass(frozen=True)
class Surroundings:
    """What the avoidance sees in one tick: the live sectors and the obstacle memory."""

    t_s: float
    ahead: SectorView
    behind: SectorView
    longest: tuple[float, float] | None  # (body bearing clockwise from the nose, distance) seen furthest
    memory: ObstacleMemory
    fence: Fence | None = None
    # Every fresh beam: (body bearings clockwise from the nose, half-widths, distances), as ObstacleView has them.
    beams: tuple[np.ndarray, np.ndarray, np.ndarray] = (np.zeros(0), np.zeros(0), np.zeros(0))
    # A skid-steer that sees only ahead: the ground its beams have shown free, which its body (a disc of
    # seen_radius_m) keeps to. None for a rover that sees beside itself, and for a car, which cannot look.
    seen_ground: SeenGround | None = None
    seen_radius_m: float = 0.0
    # The other rovers of a fleet (ENU, one row each), moving obstacles whose bodies are kept peer_keep_m off.
    peers: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    peer_keep_m: float = 0.0

    def blocked(self, path: np.ndarray) -> bool:
        """The body moving along path (from where it is) comes too close to a remembered return or to another
        rover, or ends up further outside the fence than it starts (outside it only a way back in is open)."""
        if self.memory.path_blocked(self.t_s, path) or closes_in(path, self.peers, self.peer_keep_m):
            return True
        if self.fence is None:
            return False
        outside = self.fence.distances_m(path)
        return bool((outside[1:] > outside[0] + MARGIN_APPROACH_TOLERANCE_M).any())

    def beam_in_way(self, yaw_rad: float, heading_rad: float, length_m: float) -> bool:
        """A fresh return (anywhere across its beam's width) lies where the body driving length_m along
        heading_rad (ENU; the rover's nose along yaw_rad) would come within the memory's reach of it. A
        45 degree sector beside the way counts only if its return could lie in the body's path, not merely
        because it reaches into the sector ahead."""
        centre, half, distance = self.beams
        reach = self.memory.reach_m
        near = distance < length_m + reach
        if not near.any():
            return False
        bearing, count = spread_across(wrap_pi(yaw_rad - centre[near] - heading_rad), inside_edges(half[near]))
        d = np.repeat(distance[near], count)
        along, aside = d * np.cos(bearing), d * np.sin(bearing)
        return bool(((np.abs(aside) < reach) & (along > -reach) & (along <= length_m)).any())

    def seen_along_m(self, path: np.ndarray) -> float:
        """How far along path the body keeps to ground seen free; 0 for a rover that keeps no record of
        seen ground."""
        if self.seen_ground is None:
            return 0.0
        found = self.seen_ground.first_unseen(self.t_s, path, self.seen_radius_m)
        along = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(path, axis=0).T))])
        return float(along[-1] if found is None else along[max(found[0] - 1, 0)])

    def unseen(self, path: np.ndarray) -> np.ndarray | None:
        """The nearest spot of ground the body moving along path comes closer to that no beam has shown free,
        or None; None too for a rover that keeps no record of seen ground."""
        if self.seen_ground is None:
            return None
        found = self.seen_ground.first_unseen(self.t_s, path, self.seen_radius_m)
        return None if found is None else found[1]




CLOSING_M = 0.25  # a path that comes no more than this much closer to another rover does not close in on it


def closes_in(path: np.ndarray, points: np.ndarray, keep_m: float) -> bool:
    """Moving along path (from its first point) brings the body within keep_m of one of points, more than
    CLOSING_M closer than it starts: a rover already too near another may still move away from it, or pass
    it - two cars stopped side by side within each other's keep, each of whose every way out first came a
    few centimetres closer to the other, stood for good."""
    if not len(points):
        return False
    d = np.hypot(path[:, None, 0] - points[None, :, 0], path[:, None, 1] - points[None, :, 1])
    return bool(((d[1:] < keep_m) & (d[1:] < d[0] - CLOSING_M)).any())


@dataclass
class _Pose:
    east_m: float
    north_m: float
    yaw_rad: float
    speed_m_s: float


class Avoidance:
    """One avoidance; `step` once per control tick until `phase` is DONE. `notes` collects (kind, detail)
    pairs and `messages` StatusText lines for the caller to drain."""

    def __init__(self, now_s: float, config: AvoidanceConfig):
        self.config = config
        self.phase = Phase.STOPPING
        self.rung = Rung.MANOEUVRE
        self.started_s = now_s
        self._rung_since_s = now_s
        self._phase_since_s = now_s
        self._heading_rad = 0.0
        self._turn_sign = 1.0  # +1 left (the paper's way); the last rung may turn right
        self._target_yaw_rad: float | None = None
        self._from: tuple[float, float] = (0.0, 0.0)
        self._reverse_m = 0.0
        self._reverse_limit_m = 0.0
        self._reverse_speed_m_s = 0.0
        self._reverse_turn = 0.0
        self._backed_up = False
        # How far the rover may back up blind: the ground behind it that it has just come forward over (it came
        # into the avoidance driving forward). Backing up uses it up; going forward gives it back, and so does
        # each new step of the ladder (the "back up further").
        self._blind_m = REVERSE_BLIND_M
        # What each beam saw once the rover stood still in the hold: ENU yaw, half-width, distance.
        self._held_beams: tuple[np.ndarray, np.ndarray, np.ndarray] = (np.zeros(0), np.zeros(0), np.zeros(0))
        self._held_yaw_rad = 0.0
        self._settled = False  # the rover has come to rest in the hold and the baseline is taken
        self._looked_s = -math.inf
        self._moving_s = now_s  # last time the rover was seen moving while moving on
        self._look: tuple[np.ndarray, float, bool] | None = None  # (spot, heading to come back to, coming back)
        self._looked_at: np.ndarray | None = None  # the spot of the last look, until the turn goes on
        self._aimed_since_s: float | None = None  # a look's beam on its spot since
        self.turns = 0  # manoeuvres started, for the log
        self._flowing = False  # the first arc, begun in stride at patrol speed
        self.notes: list[tuple[str, str]] = []
        self.messages: list[StatusText] = []

    # -- bookkeeping --------------------------------------------------------------------------------

    def drain(self) -> tuple[list[tuple[str, str]], list[StatusText]]:
        notes, messages = self.notes, self.messages
        self.notes, self.messages = [], []
        return notes, messages

    def _enter(self, phase: Phase, now_s: float, pose: _Pose) -> None:
        moved_m = math.hypot(pose.east_m - self._from[0], pose.north_m - self._from[1])
        if self.phase is Phase.REVERSING:
            self._blind_m = max(self._blind_m - moved_m, 0.0)
        elif self.phase in (Phase.ARCING, Phase.MOVING_ON):
            self._blind_m = min(self._blind_m + moved_m, REVERSE_BLIND_M)
        self.phase = phase
        self._phase_since_s = now_s
        self._from = (pose.east_m, pose.north_m)
        self._moving_s = now_s

    def _climb(self, now_s: float) -> bool:
        """Move up the ladder when the current step has used its share of boxed_in_s; True once boxed in."""
        share = self.config.boxed_in_s / 3.0
        if now_s - self._rung_since_s < share:
            return False
        order = list(Rung)
        i = order.index(self.rung)
        if i + 1 < len(order):
            self.rung = order[i + 1]
            self._rung_since_s = now_s
            self._target_yaw_rad = None
            self._blind_m = REVERSE_BLIND_M  # each step of the ladder may back up once more, as far
            self.notes.append(("avoid_escalate", f"{self.rung.value} after {now_s - self.started_s:.0f} s"))
            return False
        return True

    def _restart(self, now_s: float) -> None:
        self.rung = Rung.MANOEUVRE
        self.started_s = self._rung_since_s = now_s
        self._target_yaw_rad = None
        self._turn_sign = 1.0
        self._backed_up = False
        # A way opened after a hold: the ladder starts again as at first, one short blind reverse included
        # (without it a car standing at a wall with nothing seen behind it would hold there for good).
        self._blind_m = REVERSE_BLIND_M

    # -- geometry -----------------------------------------------------------------------------------

    def _heading_free(self, s: Surroundings, pose: _Pose, yaw_rad: float, loose: bool = False) -> bool:
        """The way along yaw_rad is open for the body: no fresh return and no remembered one within its
        reach along clear_distance_m (or, loose, the move-on or trigger distance)."""
        c = self.config
        length = c.clear_distance_m if not loose else max(c.move_on_m, c.trigger_distance_m)
        path = straight_path(pose.east_m, pose.north_m, yaw_rad, length)
        return not s.beam_in_way(pose.yaw_rad, yaw_rad, length) and not s.blocked(path)

    def _arc_free(self, s: Surroundings, pose: _Pose, speed_sign: float, turn_sign: float, sweep_rad: float) -> bool:
        path = arc_path(pose.east_m, pose.north_m, pose.yaw_rad, self.config.turn_radius_m, speed_sign, turn_sign,
                        sweep_rad)
        return not s.blocked(path)

    def _ways(self, s: Surroundings, pose: _Pose) -> dict[int, float]:
        """The headings a way out may lie along, by heading key, with how far a beam sees along each (inf
        where none looks: only a turn can show what is there). A way is one where the body's path for the
        move-on distance keeps clear of the memory and the fence and no beam looking along it sees a return
        within that path and the body's reach."""
        c = self.config
        length = max(c.move_on_m, c.trigger_distance_m)
        centre, half, distance = s.beams
        beam_yaw = pose.yaw_rad - centre
        ways: dict[int, float] = {}
        for yaw in [pose.yaw_rad, *np.linspace(-math.pi, math.pi, WAY_HEADINGS, endpoint=False)]:
            looking = np.abs(wrap_pi(beam_yaw - yaw)) <= np.maximum(half, math.pi / WAY_HEADINGS)
            seen_m = float(distance[looking].min()) if looking.any() else math.inf
            if seen_m > length + s.memory.reach_m and \
                    not s.blocked(straight_path(pose.east_m, pose.north_m, float(yaw), length)):
                ways[_heading_key(float(yaw))] = seen_m
        return ways

    def _snapshot(self, s: Surroundings, pose: _Pose) -> None:
        """Remember what the beams see from here, to tell later whether a way has opened."""
        centre, half, distance = s.beams
        self._held_beams = (wrap_pi(pose.yaw_rad - centre), half, distance)
        self._held_yaw_rad = pose.yaw_rad

    def _seen_further(self, s: Surroundings, pose: _Pose) -> tuple[float, float] | None:
        """(distance, body bearing) of a beam now seeing OPENED_GAIN_M further than every beam that covered
        its direction when the hold began; None if none does."""
        held_yaw, held_half, held_m = self._held_beams
        centre, _, distance = s.beams
        for bearing, d in zip(centre, distance):
            covering = np.abs(wrap_pi(held_yaw - (pose.yaw_rad - bearing))) <= held_half + HELD_MATCH_RAD
            if covering.any() and d >= held_m[covering].min() + OPENED_GAIN_M:
                return float(d), float(bearing)
        return None

    def _reverse_path(self, pose: _Pose, length_m: float, turn: float) -> np.ndarray:
        """Body centres backing up length_m, straight (turn 0) or with the wheels turned so that the nose
        swings towards turn."""
        if turn:
            return arc_path(pose.east_m, pose.north_m, pose.yaw_rad, self.config.turn_radius_m, -1.0, turn,
                            length_m / self.config.turn_radius_m)
        return straight_path(pose.east_m, pose.north_m, pose.yaw_rad, -length_m)

    def _reverse_allowance(self, s: Surroundings, pose: _Pose, wanted_m: float, turn: float) -> tuple[float, float]:
        """(distance, speed) the rover may back up: fast and further where a rear sensor sees free space,
        else slow: a short way over ground it has just come forward over, or (a rover that keeps a record of
        seen ground) as far as the body keeps to ground seen free (the way it came into a pocket, say). Blind
        reverses one after another would otherwise take it as far back as they like."""
        reach = s.memory.reach_m
        if s.behind.state in (Sector.CLEAR, Sector.NEAR) and s.behind.nearest_m is not None:
            room = s.behind.nearest_m - reach - 0.2
            if room > REVERSE_BLIND_M:
                return min(wanted_m, REVERSE_SEEN_MAX_M, room), REVERSE_FAST_M_S
        seen_m = s.seen_along_m(self._reverse_path(pose, min(wanted_m, REVERSE_SEEN_MAX_M), turn))
        return min(wanted_m, max(min(REVERSE_BLIND_M, self._blind_m), seen_m)), REVERSE_SLOW_M_S

    # -- the state machine --------------------------------------------------------------------------

    def step(self, s: Surroundings, east_m: float, north_m: float, yaw_rad: float,
             speed_m_s: float) -> TurnOnSpot | Heading | Drive | None:
        """The motion command for this tick; None once DONE."""
        pose = _Pose(east_m, north_m, yaw_rad, speed_m_s)
        now = s.t_s
        if s.ahead.state is Sector.UNKNOWN and self.phase is not Phase.HOLDING:
            return STOP
        if self.phase is Phase.HOLDING:
            return self._hold(s, pose)
        rung = self.rung
        if self.phase is not Phase.MOVING_ON and self._climb(now):
            self._enter(Phase.HOLDING, now, pose)
            self._snapshot(s, pose)
            self._settled = False
            self._looked_s = now
            text = f"boxed in at ({east_m:.1f}, {north_m:.1f}) for {now - self.started_s:.0f} s: holding"
            self.notes.append(("boxed_in", text))
            self.messages.append(StatusText(SEVERITY_WARNING, f"chaos-patrol: {text}"))
            return STOP
        if self.rung is not rung and self.phase in (Phase.TURNING, Phase.ARCING, Phase.LOOKING):
            # The next step of the ladder is chosen standing, like the first: a rover still turning from the
            # last one would never head for its way out.
            return self._stop_then(s, pose)
        if self.phase is Phase.STOPPING:
            if self.turns == 0 and self._flows_into_arc(s, pose):
                self.turns += 1
                self._start_arc(s, pose)
                self._flowing = True
                return self._arcing(s, pose)
            if abs(speed_m_s) >= STOPPED_SPEED_M_S and now - self._phase_since_s < STOP_TIMEOUT_S:
                return STOP
            self.turns += 1
            return self._choose(s, pose)
        if self.phase is Phase.TURNING:
            return self._turning(s, pose)
        if self.phase is Phase.ARCING:
            return self._arcing(s, pose)
        if self.phase is Phase.REVERSING:
            return self._reversing(s, pose)
        if self.phase is Phase.MOVING_ON:
            return self._moving_on(s, pose)
        if self.phase is Phase.LOOKING:
            return self._looking(s, pose)
        return None

    def _flows_into_arc(self, s: Surroundings, pose: _Pose) -> bool:
        """A car still rolling forward when the avoidance starts turns left at once, without stopping first,
        if the arc is free."""
        return self.config.steering is Steering.ACKERMANN and pose.speed_m_s >= STOPPED_SPEED_M_S and \
            self._arc_free(s, pose, 1.0, self._turn_sign, ARC_CHECK_RAD)

    def _flowing_speed_m_s(self, s: Surroundings) -> float:
        """The first arc's speed: the patrol's, or as fast as a single forward beam shows the arc in time."""
        c = self.config
        if not c.sees_ahead_only:
            return c.speed_m_s
        return curve_speed_m_s(1.0 / c.turn_radius_m, s.memory.reach_m, c.speed_m_s)

    def _stop_then(self, s: Surroundings, pose: _Pose) -> TurnOnSpot:
        self._flowing = False
        self._enter(Phase.STOPPING, s.t_s, pose)
        return STOP

    def _choose(self, s: Surroundings, pose: _Pose):
        """Standing: pick the next motion for the current step of the ladder."""
        c, now = self.config, s.t_s
        if self.rung is Rung.BACK_UP and not self._backed_up and \
                self._start_reverse(s, pose, BACK_UP_M, straight=c.steering is Steering.SKID):
            self._backed_up = True
            self.notes.append(("avoid_reverse", f"backing up {self._reverse_limit_m:.1f} m"))
            return self._reversing(s, pose)
        if self.rung is Rung.LONGEST_RANGE and self._target_yaw_rad is None:
            self._aim_for_a_way(s, pose)
        if c.steering is Steering.SKID:
            self._enter(Phase.TURNING, now, pose)
            return self._turning(s, pose)
        if self._way_ahead_open(s, pose):  # a hold has just ended, say, or the last step aims straight ahead
            return self._start_moving_on(s, pose)
        if self._arc_free(s, pose, 1.0, self._turn_sign, ARC_CHECK_RAD):
            self._start_arc(s, pose)
            return self._arcing(s, pose)
        if self._start_reverse(s, pose, REVERSE_SEEN_MAX_M, straight=False):
            return self._reversing(s, pose)
        # The last step heads for its way out turning either way: the long way round when the short arc is
        # blocked (a PX4 car, which cannot back up, stood 80 s by a wall end with a free arc on its other side).
        if self.rung is Rung.LONGEST_RANGE and self._arc_free(s, pose, 1.0, -self._turn_sign, ARC_CHECK_RAD):
            self._turn_sign = -self._turn_sign
            self._start_arc(s, pose)
            return self._arcing(s, pose)
        # No room behind and the arc is blocked: nothing on this step of the ladder can move the rover, so
        # the next one starts now rather than after the rest of this one's share spent standing.
        if self.rung is not Rung.LONGEST_RANGE:
            self._rung_since_s = now - self.config.boxed_in_s / 3.0
        return STOP

    def _aim_for_a_way(self, s: Surroundings, pose: _Pose) -> None:
        """The last step's target: the way out seen furthest (a beam looking along it), else the way no beam
        looks along that is the shortest turn away (turning there shows it), else the longest range seen."""
        ways = self._ways(s, pose)
        seen = {k: d for k, d in ways.items() if math.isfinite(d)}
        if seen:
            key = max(seen, key=lambda k: (seen[k], -abs(wrap_pi(_key_heading(k) - pose.yaw_rad))))
            target, why = _key_heading(key), f"a way out seen {seen[key]:.1f} m"
        elif ways:
            key = min(ways, key=lambda k: abs(wrap_pi(_key_heading(k) - pose.yaw_rad)))
            target, why = _key_heading(key), "a way out no sensor looks along"
        elif s.longest is not None:
            bearing, distance = s.longest
            target, why = wrap_pi(pose.yaw_rad - bearing), f"the longest range, {distance:.1f} m"
        else:
            return
        self._target_yaw_rad = target
        self._turn_sign = 1.0 if wrap_pi(target - pose.yaw_rad) >= 0 else -1.0
        self.notes.append(("avoid_longest", f"{why}, {_off_nose_deg(pose, _heading_key(target)):.0f} deg "
                                            f"from the nose"))

    def _start_arc(self, s: Surroundings, pose: _Pose) -> None:
        self._enter(Phase.ARCING, s.t_s, pose)

    def _start_reverse(self, s: Surroundings, pose: _Pose, wanted_m: float, straight: bool) -> bool:
        """Start backing up as far as allowed; False, and nothing started, if the rover cannot reverse or
        has less than MIN_REVERSE_M of room."""
        if not self.config.can_reverse:
            return False
        turn = 0.0 if straight else self._turn_sign
        limit_m, speed_m_s = self._reverse_allowance(s, pose, wanted_m, turn)
        if limit_m < MIN_REVERSE_M:
            return False
        self._reverse_turn, self._reverse_limit_m, self._reverse_speed_m_s = turn, limit_m, speed_m_s
        self._reverse_m = limit_m
        self._enter(Phase.REVERSING, s.t_s, pose)
        return True

    def _aligned_or_clear(self, s: Surroundings, pose: _Pose) -> bool:
        """The turn may end here: heading for the longest range (last step), or the paper's clear view."""
        if self._target_yaw_rad is not None:
            if not self._aimed(pose):
                return False
            if self._heading_free(s, pose, pose.yaw_rad, loose=True):
                return True
            self._target_yaw_rad = None  # nothing that way after all: keep scanning
            return False
        return self._heading_free(s, pose, pose.yaw_rad)

    def _way_ahead_open(self, s: Surroundings, pose: _Pose) -> bool:
        """A car standing may drive straight on: the way ahead is free, by the looser measure if the last
        step has aimed the nose at it (as `_aligned_or_clear` judges the end of a turn)."""
        return self._heading_free(s, pose, pose.yaw_rad, loose=self._aimed(pose))

    def _aimed(self, pose: _Pose) -> bool:
        """The nose points along the last step's target."""
        return self._target_yaw_rad is not None and abs(wrap_pi(self._target_yaw_rad - pose.yaw_rad)) <= ALIGNED_RAD

    def _start_moving_on(self, s: Surroundings, pose: _Pose) -> Heading:
        self._enter(Phase.MOVING_ON, s.t_s, pose)
        self._heading_rad = pose.yaw_rad
        return Heading(self._heading_rad, self.config.speed_m_s)

    def _turning(self, s: Surroundings, pose: _Pose):
        looked_at, self._looked_at = self._looked_at, None
        if looked_at is not None and not s.seen_ground.shown(s.t_s, looked_at):
            # The look did not show it free: taken to be an obstacle's, and the turn goes on.
            s.memory.suppose(s.t_s, looked_at)
            self.notes.append(("avoid_unseen", f"ground at ({looked_at[0]:.1f}, {looked_at[1]:.1f}) not seen free "
                                               f"after a look: an obstacle's"))
            return TurnOnSpot(self._turn_sign * TURN_RATE_RAD_S)
        if not self._aligned_or_clear(s, pose):
            return TurnOnSpot(self._turn_sign * TURN_RATE_RAD_S)
        spot = self._unseen_ahead(s, pose)
        if spot is None:
            return self._start_moving_on(s, pose)
        return self._start_look(s, pose, spot)

    def _unseen_ahead(self, s: Surroundings, pose: _Pose) -> np.ndarray | None:
        """Ground no beam has shown free that moving on from here would drive the body over (skid-steer
        seeing only ahead: its beam proves free only the thin cone along the nose), as far as moving on
        itself looks: a shorter look let the turn end where moving on stops at once, over and over."""
        c = self.config
        length = min(c.move_on_m + c.trigger_distance_m, c.clear_distance_m)
        return s.unseen(straight_path(pose.east_m, pose.north_m, pose.yaw_rad, length))

    def _start_look(self, s: Surroundings, pose: _Pose, spot: np.ndarray):
        self._look = (spot, pose.yaw_rad, False)
        self._enter(Phase.LOOKING, s.t_s, pose)
        self.notes.append(("avoid_look", f"ground at ({spot[0]:.1f}, {spot[1]:.1f}) not seen yet: turning to look"))
        return self._looking(s, pose)

    def _looking(self, s: Surroundings, pose: _Pose):
        """Turn the beam onto the spot (aimed from where the rover is now), then back to the way chosen, and
        judge that way again with what the beam showed on the way."""
        spot, heading, back = self._look
        aim = heading if back else math.atan2(spot[1] - pose.north_m, spot[0] - pose.east_m)
        turn = look_turn(aim, pose.yaw_rad, s.t_s - self._phase_since_s)
        if turn is not None:
            return turn
        if not back:
            if not s.seen_ground.shown(s.t_s, spot) and s.t_s - self._aimed_s(s.t_s) < LOOK_DWELL_S:
                return STOP
            self._aimed_since_s = None
            self._look = (spot, heading, True)
            self._phase_since_s = s.t_s
            return self._looking(s, pose)
        self._look, self._looked_at = None, spot
        self._enter(Phase.TURNING, s.t_s, pose)
        return self._turning(s, pose)

    def _aimed_s(self, t_s: float) -> float:
        """Since when a look has had the beam on its spot."""
        if self._aimed_since_s is None:
            self._aimed_since_s = t_s
        return self._aimed_since_s

    def _arcing(self, s: Surroundings, pose: _Pose):
        if self._aligned_or_clear(s, pose):
            return self._start_moving_on(s, pose)
        if not self._arc_free(s, pose, 1.0, self._turn_sign, ARC_CHECK_RAD) or s.ahead.state is Sector.BLOCKED \
                and s.ahead.nearest_m is not None and s.ahead.nearest_m < s.memory.reach_m + 0.2:
            return self._stop_then(s, pose)
        speed = self._flowing_speed_m_s(s) if self._flowing else min(ARC_SPEED_M_S, self.config.speed_m_s)
        return Drive(speed, self._turn_sign * speed / self.config.turn_radius_m)

    def _reversing(self, s: Surroundings, pose: _Pose):
        done = math.hypot(pose.east_m - self._from[0], pose.north_m - self._from[1])
        speed = self._reverse_speed_m_s
        yaw_rate = self._reverse_turn * speed / self.config.turn_radius_m
        path = self._reverse_path(pose, max(self._reverse_m - done, 0.1), self._reverse_turn)
        blocked = s.behind.state is Sector.BLOCKED and s.behind.nearest_m is not None \
            and s.behind.nearest_m < s.memory.reach_m + 0.2
        stuck = s.t_s - self._phase_since_s > STUCK_S and done < 0.05
        if stuck:
            s.memory.bump(s.t_s, pose.east_m, pose.north_m, pose.yaw_rad + math.pi)
        if done >= self._reverse_m or blocked or stuck or s.blocked(path):
            return self._after_reverse(s, pose)
        return Drive(-speed, yaw_rate)

    def _after_reverse(self, s: Surroundings, pose: _Pose):
        """Backed up: forward again on full lock (a car), or turn on the spot (skid), once stopped."""
        if abs(pose.speed_m_s) >= STOPPED_SPEED_M_S:
            return STOP
        if self.config.steering is Steering.SKID:
            self._enter(Phase.TURNING, s.t_s, pose)
            return self._turning(s, pose)
        if self._way_ahead_open(s, pose):
            return self._start_moving_on(s, pose)
        if self._arc_free(s, pose, 1.0, self._turn_sign, ARC_CHECK_RAD):
            self._start_arc(s, pose)
            return self._arcing(s, pose)
        # Neither way free from here: stand; the ladder moves on within its time.
        self._enter(Phase.STOPPING, s.t_s, pose)
        return STOP

    def _moving_on(self, s: Surroundings, pose: _Pose):
        c = self.config
        moved = math.hypot(pose.east_m - self._from[0], pose.north_m - self._from[1])
        left_m = c.move_on_m - moved
        if left_m <= 0:
            self.phase = Phase.DONE
            return None
        length = min(left_m + c.trigger_distance_m, c.clear_distance_m)
        blocked = s.beam_in_way(pose.yaw_rad, self._heading_rad, length) or \
            s.blocked(straight_path(pose.east_m, pose.north_m, self._heading_rad, length))
        if blocked:
            return self._stop_then(s, pose)
        # The way was judged along the heading chosen; the body goes where the nose points, which drifts.
        spot = s.unseen(straight_path(pose.east_m, pose.north_m, pose.yaw_rad, length))
        if spot is not None:
            self.notes.append(("avoid_unseen", f"ground at ({spot[0]:.1f}, {spot[1]:.1f}) ahead not seen free: "
                                               f"stopping"))
            return self._stop_then(s, pose)
        if abs(pose.speed_m_s) >= STOPPED_SPEED_M_S:
            self._moving_s = s.t_s
        elif s.t_s - self._moving_s >= STUCK_S:
            s.memory.bump(s.t_s, pose.east_m, pose.north_m, self._heading_rad)
            self.notes.append(("avoid_stuck", "not moving on: an unseen obstacle ahead remembered"))
            return self._stop_then(s, pose)
        return Heading(self._heading_rad, c.speed_m_s)

    def _hold(self, s: Surroundings, pose: _Pose):
        """Boxed in: stand still and watch for a way out, by any sensor the rover has: the way ahead clear,
        or a beam seeing clearly further than it did once the rover stood still. After boxed_in_s of
        standing, the ways out the memory no longer blocks are tried as well, those no beam looks along
        among them (a rover with a forward rangefinder cannot see its sides while it stands, and turning
        shows them) and those the ladder failed to take (a car in a U): its memory of the place has changed
        since. The ladder's clearance checks then decide how to get there. Without fresh range data
        nothing shows a way: the hold goes on."""
        if s.ahead.state is Sector.UNKNOWN:
            return STOP
        if self._heading_free(s, pose, pose.yaw_rad):
            return self._resume(s, pose, "the way ahead is clear")
        if s.t_s - self._looked_s < HOLD_LOOK_S:
            return STOP
        self._looked_s = s.t_s
        if not self._settled:
            # Still coming to rest (a skid-steer's turn runs on after the stop): what it saw while it moved
            # is no baseline for what a standing rover sees. Once at rest the baseline stays.
            self._settled = abs(wrap_pi(pose.yaw_rad - self._held_yaw_rad)) <= SETTLED_RAD and \
                abs(pose.speed_m_s) < STOPPED_SPEED_M_S
            if not self._settled:
                self._snapshot(s, pose)
                return STOP
        further = self._seen_further(s, pose)
        if further is not None:
            return self._resume(s, pose, f"{further[0]:.1f} m seen {math.degrees(further[1]):.0f} deg from the nose")
        # Ways the memory alone opens are only tried after boxed_in_s: it forgets returns seen from where the
        # rover was before, which is no sign that they have gone, so that a hold is a hold.
        if s.t_s - self._phase_since_s < self.config.boxed_in_s:
            return STOP
        ways = self._ways(s, pose)
        if ways:
            key = min(ways, key=lambda k: abs(wrap_pi(_key_heading(k) - pose.yaw_rad)))
            return self._resume(s, pose, f"a way out {_off_nose_deg(pose, key):.0f} deg from the nose")
        return STOP

    def _resume(self, s: Surroundings, pose: _Pose, why: str):
        self.notes.append(("boxed_in_clear", f"a way opened after {s.t_s - self._phase_since_s:.0f} s ({why}): "
                                             f"resuming"))
        self.messages.append(StatusText(SEVERITY_NOTICE, "chaos-patrol: a way opened, patrol resumes"))
        self._restart(s.t_s)
        self._enter(Phase.STOPPING, s.t_s, pose)
        return STOP


def _heading_key(yaw_rad: float) -> int:
    """A heading rounded to a degree, so that the same way out is the same key from one look to the next."""
    return round(math.degrees(wrap_pi(yaw_rad))) % 360


def _key_heading(key: int) -> float:
    return wrap_pi(math.radians(key))


def _off_nose_deg(pose: _Pose, key: int) -> float:
    """The heading of a key as a body bearing (clockwise from the nose), for the log."""
    return math.degrees(wrap_pi(pose.yaw_rad - _key_heading(key)))
