"""The safety invariants, and the last gate that enforces them between the patrol's intents and the adapters.

Whatever sequence of events arrives, the daemon keeps these (docs/safety.md):

1. After the pilot takes over (a mode change away from GUIDED/Offboard, a disarm) it sends no command that
   moves, arms or selects a mode until the pilot selects GUIDED/Offboard again with the vehicle armed. The
   pilot latch survives autopilot reboots and daemon restarts (the runtime persists it) and only the pilot
   clears it. `arm = true` arms only at the start of a patrol, never after a disarm.
2. No motion command without a fresh pose (younger than `POSE_MAX_AGE_S`) and a 3-D fix.
3. Every position target inside the fence shrunk by its margin; every heading command one that keeps the
   rover inside within its stopping distance. In a fleet, likewise no target, heading or drive that brings
   the rover within `[fleet] separation_m` of another rover heard within `silence_s`, closer than it is.
4. Every field sent is finite and in range.
5. When the daemon stops commanding (pause, link loss, fault, exit) it leaves the vehicle stopped, not
   running on its last setpoint (the patrol sends a stop first; see companion.patrol).

The patrol already plans to keep 1-5; the gate checks them again on every intent, independent of the
planner and the avoidance, as an autopilot's own fence backs up its mission: an intent that breaks one is
dropped (or replaced by a stop) and the reason logged. Sans-IO: time comes in as `t_s`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from companion.avoidance import STOP, Drive, Heading, StatusText, TurnOnSpot
from companion.fleet import FleetPicture, PeerPosition
from companion.patrol import (POSE_MAX_AGE_S, Arm, Heartbeat, NavStatus, Position, PositionDoubted, PositionTarget,
                              Rebooted, RequestControl, RequestHold, SpeedLimit, stopping_distance_m)
from companion.pilot_latch import HOLD_MODE, LatchState, PilotLatch
from geo.fence import Fence

STOP_HOLD_RADIUS_M = 0.5  # a zero-velocity position target this close to the rover holds it where it is
MAX_TURN_RATE_RAD_S = 2.0
SPEED_LIMIT_FACTOR = 3.0  # of the mission speed: anything faster is not a patrol setpoint


def is_stop(intent, pose: Position | None) -> bool:
    """A command that brings or keeps the rover to a standstill where it is."""
    if isinstance(intent, TurnOnSpot):
        return intent.yaw_rate_rad_s == 0.0
    if isinstance(intent, PositionTarget) and pose is not None:
        return intent.vel_east_m_s == 0.0 and intent.vel_north_m_s == 0.0 and \
            math.hypot(intent.east_m - pose.east_m, intent.north_m - pose.north_m) <= STOP_HOLD_RADIUS_M
    return False


@dataclass(frozen=True)
class Verdict:
    intent: object | None  # what to send: the intent, a stop in its place, or nothing
    reason: str = ""  # why it was changed; empty when it passes as it is


class Gate:
    """Checks every intent against the invariants from its own view of the vehicle (fed the same events)."""

    def __init__(self, fence: Fence | None, speed_m_s: float, arm: bool, engage: str,
                 latch: LatchState = LatchState(), fleet: FleetPicture | None = None, separation_m: float = 0.0):
        """fleet: the gate's own picture of the other rovers (fed the same events as the patrol's), whose
        bodies it keeps separation_m off."""
        self.fence = fence
        self.fleet = fleet
        self.separation_m = separation_m
        self.speed_limit_m_s = SPEED_LIMIT_FACTOR * speed_m_s
        self.arm_allowed = arm
        self.engage = engage
        self.latch = PilotLatch(latch)
        self._in_control_mode = False
        self._armed = False
        self._mode = ""
        self._fix_ok = False
        self._pose: Position | None = None

    def observe(self, event) -> str | None:
        """Feed one vehicle event; returns a log line when the pilot latch changes."""
        match event:
            case Heartbeat():
                self._in_control_mode, self._armed, self._mode = event.in_control_mode, event.armed, event.mode
                return self.latch.on_heartbeat(event.t_s, event.mode, event.in_control_mode, event.armed)
            case NavStatus():
                self._fix_ok = event.fix_ok and event.origin_known
            case Position():
                self._pose = event
            case PeerPosition() if self.fleet is not None:
                self.fleet.on_peer_position(event)
            case PositionDoubted():
                self._pose = None
            case Rebooted():
                self._fix_ok, self._pose = False, None
                self._in_control_mode = self._armed = False
                return self.latch.on_reboot()
        return None

    def check(self, intent, t_s: float) -> Verdict:
        latched = self.latch.latched
        match intent:
            case Arm():
                if latched:
                    return Verdict(None, f"arm refused: {self.latch.reason}")
                if not self.arm_allowed or self.latch.had_control:
                    return Verdict(None, "arm refused: arming is allowed only at the start of a patrol")
                return Verdict(intent)
            case RequestControl():
                if latched:
                    return Verdict(None, f"mode request refused: {self.latch.reason}")
                if self.engage != "switch" and not (self.latch.had_control and self._mode == HOLD_MODE):
                    return Verdict(None, "mode request refused: engage = \"wait\" leaves the mode to the pilot")
                return Verdict(intent)
            case RequestHold():
                if latched:
                    return Verdict(None, f"hold request refused: {self.latch.reason}")
                self.latch.asked_for_hold(t_s)
                return Verdict(intent)
            case StatusText():
                return Verdict(intent)  # a line for the ground station never moves the rover
            case SpeedLimit():
                if latched:
                    return Verdict(None, f"speed limit refused: {self.latch.reason}")
                if not 0.0 < intent.speed_m_s <= self.speed_limit_m_s:  # NaN fails too
                    return Verdict(None, f"speed limit refused: {intent.speed_m_s!r} m/s outside "
                                         f"(0, {self.speed_limit_m_s:.2f}]")
                return Verdict(intent)  # caps the speed; it never starts a motion
        if not _finite(intent):
            return Verdict(STOP, f"non-finite {type(intent).__name__} replaced by a stop")
        if is_stop(intent, self._pose):
            return Verdict(intent)  # never moves the rover; PX4 needs the stream to let the pilot give Offboard back
        if latched:
            return Verdict(None, f"{type(intent).__name__} dropped: {self.latch.reason}")
        if not (self._in_control_mode and self._armed):
            return Verdict(None, f"{type(intent).__name__} dropped: vehicle not armed in GUIDED/Offboard")
        pose = self._pose
        if pose is None or not self._fix_ok or t_s - pose.t_s > POSE_MAX_AGE_S:
            age = "none" if pose is None else f"{t_s - pose.t_s:.1f} s old"
            return Verdict(STOP, f"{type(intent).__name__} replaced by a stop: no fresh pose and 3-D fix "
                                 f"(pose {age}, fix {'ok' if self._fix_ok else 'lost'})")
        problem = self._out_of_bounds(intent, pose) or self._too_near_a_peer(intent, pose, t_s)
        if problem:
            return Verdict(STOP, f"{type(intent).__name__} replaced by a stop: {problem}")
        return Verdict(intent)

    def _out_of_bounds(self, intent, pose: Position) -> str:
        match intent:
            case PositionTarget():
                speed = math.hypot(intent.vel_east_m_s, intent.vel_north_m_s)
                if speed > self.speed_limit_m_s:
                    return f"feed-forward {speed:.2f} m/s above {self.speed_limit_m_s:.2f} m/s"
                if self.fence is not None and not self.fence.contains(intent.east_m, intent.north_m):
                    return f"target ({intent.east_m:.2f}, {intent.north_m:.2f}) outside the fence shrunk by its margin"
            case Heading():
                if not 0.0 <= intent.speed_m_s <= self.speed_limit_m_s:
                    return f"speed {intent.speed_m_s:.2f} m/s outside 0..{self.speed_limit_m_s:.2f}"
                if self.fence is not None and not self._keeps_inside(pose, intent.yaw_rad, intent.speed_m_s):
                    return f"heading {math.degrees(intent.yaw_rad):.0f} deg leaves the fence within its stopping distance"
            case TurnOnSpot():
                if abs(intent.yaw_rate_rad_s) > MAX_TURN_RATE_RAD_S:
                    return f"turn rate {intent.yaw_rate_rad_s:.2f} rad/s above {MAX_TURN_RATE_RAD_S}"
            case Drive():
                if abs(intent.speed_m_s) > self.speed_limit_m_s or abs(intent.yaw_rate_rad_s) > MAX_TURN_RATE_RAD_S:
                    return f"drive {intent.speed_m_s:.2f} m/s at {intent.yaw_rate_rad_s:.2f} rad/s out of range"
                if self.fence is not None and not self._ends_inside(pose, *_arc_end(pose, intent)):
                    return "drive leaves the fence within its stopping distance"
        return ""

    def _too_near_a_peer(self, intent, pose: Position, t_s: float) -> str:
        """Why the motion brings the rover within separation_m of a live peer, closer than it is now ("" if it
        does not): a target there, or the end of a heading's or a drive's stopping distance."""
        if self.fleet is None:
            return ""
        match intent:
            case PositionTarget():
                end = (intent.east_m, intent.north_m)
            case Heading():
                reach = stopping_distance_m(intent.speed_m_s)
                end = (pose.east_m + reach * math.cos(intent.yaw_rad), pose.north_m + reach * math.sin(intent.yaw_rad))
            case Drive():
                end = _arc_end(pose, intent)
            case _:
                return ""
        for peer in self.fleet.peers(t_s):
            to_end = math.hypot(end[0] - peer.east_m, end[1] - peer.north_m)
            if to_end < self.separation_m and to_end < math.hypot(pose.east_m - peer.east_m, pose.north_m - peer.north_m):
                return (f"{type(intent).__name__.lower()} within {self.separation_m:g} m of rover {peer.system_id} "
                        f"({to_end:.2f} m)")
        return ""

    def _keeps_inside(self, pose: Position, yaw_rad: float, speed_m_s: float) -> bool:
        reach = stopping_distance_m(speed_m_s)
        return self._ends_inside(pose, pose.east_m + reach * math.cos(yaw_rad),
                                 pose.north_m + reach * math.sin(yaw_rad))

    def _ends_inside(self, pose: Position, end_e: float, end_n: float) -> bool:
        if self.fence.contains(end_e, end_n):
            return True
        # Already in the margin (after an avoidance, say): only a heading back towards the inside is fine.
        return not self.fence.contains(pose.east_m, pose.north_m) and \
            self.fence.distance_m(end_e, end_n) < self.fence.distance_m(pose.east_m, pose.north_m)


def _arc_end(pose: Position, drive: Drive) -> tuple[float, float]:
    """Where the rover ends up driving its stopping distance along the arc a Drive asks for: forwards or
    backwards, its nose (and so its way) swinging at the yaw rate. A car arcing back in from the fence's
    margin heads back in, though its nose points along the fence when it starts."""
    speed = abs(drive.speed_m_s)
    reach = stopping_distance_m(speed)
    heading = pose.yaw_rad + (math.pi if drive.speed_m_s < 0 else 0.0)
    k = drive.yaw_rate_rad_s / speed if speed > 1e-9 else 0.0  # heading change per metre
    if abs(k * reach) < 1e-9:
        return pose.east_m + reach * math.cos(heading), pose.north_m + reach * math.sin(heading)
    return (pose.east_m + (math.sin(heading + k * reach) - math.sin(heading)) / k,
            pose.north_m - (math.cos(heading + k * reach) - math.cos(heading)) / k)


def _finite(intent) -> bool:
    return all(math.isfinite(getattr(intent, f.name)) for f in fields(intent)
               if isinstance(getattr(intent, f.name), (int, float)))
