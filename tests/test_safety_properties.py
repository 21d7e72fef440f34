"""Stateful property tests of the safety invariants (companion.safety), whatever sequence of events arrives.

A hypothesis state machine plays the autopilot and its pilot against the real daemon: heartbeats (mode,
armed), fixes, positions (fresh, stale, jumping, NaN yaw), ranges (0, max, unknown, NaN-free garbage),
reboots, link cuts, ticks and shutdowns. The ArduPilot machine speaks MAVLink bytes through the codec; the
PX4 machine speaks MavlinkDirect fields through the PX4 adapter's decoder. After every step the test checks
what left the daemon against its own model of who has the vehicle - not against the daemon's state.
"""

from __future__ import annotations

import math
import os
import tempfile

import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion.adapters.ardupilot import GUIDED, HOLD, MASK_POSITION_ONLY, MASK_SPEED_TURN_RATE, ArduPilotCodec
from companion.adapters.px4 import Px4Link
from companion.avoidance import Drive, Heading, TurnOnSpot
from companion.config import load_mission
from companion.patrol import Arm, PositionTarget, RequestControl, RequestHold
from companion.runtime.daemon import Daemon
from companion.runtime.latch_store import LatchStore
from companion.patrol import stopping_distance_m
from companion.safety import POSE_MAX_AGE_S, is_stop
from companion.tracklog import TrackLog

MISSION = load_mission("config/fig12-obstacles.toml")  # arm = true, engage = "switch", a fence, [obstacles]
FRAME = MISSION.frame
FENCE = MISSION.fence
EXAMPLES = int(os.environ.get("CHAOS_PATROL_PROPERTY_EXAMPLES", "15"))
MODES = {"GUIDED": GUIDED, "HOLD": HOLD, "MANUAL": 0, "AUTO": 10}
PX4_MODES = {"GUIDED": 6 << 16, "HOLD": (4 << 16) | (3 << 24), "MANUAL": 1 << 16, "AUTO": (4 << 16) | (4 << 24)}


class Vehicle:
    """The test's model of the autopilot and of who has it; the daemon's view is never consulted. Who has the
    vehicle is judged from the heartbeats the daemon could hear (a change during a link cut shows when the
    link is back)."""

    def __init__(self):
        self.t_s = 0.0
        self.boot_ms = 100_000
        self.mode, self.armed = "MANUAL", False
        self.fix = self.heard_fix = 3
        self.east_m, self.north_m, self.yaw_rad = 0.0, 0.0, 0.0
        self.pose_s = -math.inf  # when the daemon last heard a position
        self.link_up = True
        self.pilot_has_it = False
        self.had_control = False
        self.heard_ours = False
        self.hold_asked_s = -math.inf
        self.reboot_unheard = False

    @property
    def ours(self) -> bool:
        return self.armed and self.mode == "GUIDED"

    def heard(self) -> None:
        """The daemon hears a heartbeat: a change from ours to not ours is a takeover, except a HOLD the
        daemon asked for itself; the pilot gives it back by GUIDED with the vehicle armed."""
        if self.reboot_unheard:  # the first the daemon can know of a reboot
            self.reboot_unheard, self.heard_ours = False, False
            self.pilot_has_it |= self.had_control
        own_hold = self.mode == "HOLD" and self.armed and self.t_s - self.hold_asked_s <= 5.0
        if self.heard_ours and not self.ours and not own_hold:
            self.pilot_has_it = True
        elif self.pilot_has_it and self.ours and not self.heard_ours:
            self.pilot_has_it = False
        self.heard_ours = self.ours or own_hold
        self.had_control |= self.ours

    def reboot(self) -> None:
        self.mode, self.armed, self.boot_ms = "MANUAL", False, 1_000
        self.reboot_unheard = True


COMMANDING = ("patrolling", "avoiding")
PATROLLED: set[str] = set()  # machines that reached a patrol at least once
HANDED_BACK = ("link_lost", "waiting_fix", "stopping", "stopped")


class SafetyMachine(RuleBasedStateMachine):
    """Shared rules; subclasses say how events reach the daemon and how its output is read back."""

    @initialize(patrolling=st.booleans())
    def start(self, patrolling):
        self.v = Vehicle()
        self.dir = tempfile.mkdtemp()
        self.sent: list = []  # (kind, detail) of every command that left the daemon
        self.requested: list = []  # arm and mode requests the autopilot has not carried out yet
        self.log = TrackLog(self.dir, MISSION)
        self.daemon = self.make_daemon(self.log)
        self.checked = 0
        self.last_state = self.daemon.patrol.state.value
        self.target = None  # the last moving target sent, for the nominal rover to drive to
        if patrolling:
            self.nominal(10, grant=True)  # most sequences worth trying begin with a patrol under way

    def teardown(self):
        if hasattr(self, "log"):
            self.log.close()

    # -- the autopilot and the pilot ---------------------------------------------------------------------

    @rule(mode=st.sampled_from(sorted(MODES)), armed=st.booleans())
    def pilot(self, mode, armed):
        self.v.mode, self.v.armed = mode, armed
        self.heartbeat()

    @rule()
    def autopilot_grants_the_last_request(self):
        if self.requested:
            kind, mode = self.requested[-1]
            self.requested.clear()
            if kind == "arm" and self.v.mode == "GUIDED":
                self.v.armed = True
            elif kind == "mode":
                self.v.mode = mode
        self.heartbeat()

    @rule(fix=st.sampled_from([0, 1, 2, 3, 3, 4, 6]))
    def gps(self, fix):
        self.v.fix = fix
        self.fix_report()

    @rule(de=st.floats(-1.0, 1.0), dn=st.floats(-1.0, 1.0), jump=st.booleans(),
          yaw=st.one_of(st.floats(-math.pi, math.pi), st.just(math.nan)))
    def position(self, de, dn, jump, yaw):
        v = self.v
        scale = 30.0 if jump else 1.0
        v.east_m, v.north_m = v.east_m + scale * de, v.north_m + scale * dn
        v.yaw_rad = yaw
        if v.link_up:
            self.send_position()
            v.pose_s = v.t_s

    @rule(distance_cm=st.sampled_from([0, 1, 20, 150, 400, 1200, 1201, 65535]))
    def range_reading(self, distance_cm):
        self.send_range(distance_cm)

    @rule()
    def reboot(self):
        self.v.reboot()
        self.heartbeat()

    @rule(up=st.booleans())
    def link(self, up):
        self.v.link_up = up

    @rule(seconds=st.integers(1, 6), grant=st.booleans())
    def nominal(self, seconds, grant):
        """Seconds of an ordinary rover: heartbeat and fix at 1 Hz, pose and range at 10 Hz, driving towards
        the last target (and, with grant, doing what the daemon asks), so that patrols really start."""
        v = self.v
        for step in range(10 * seconds):
            v.t_s += 0.1
            v.boot_ms += 100
            if self.target is not None and v.ours:
                de, dn = self.target[0] - v.east_m, self.target[1] - v.north_m
                d = math.hypot(de, dn)
                if d > 0:
                    v.east_m += de * min(1.0, 0.1 / d)
                    v.north_m += dn * min(1.0, 0.1 / d)
                    v.yaw_rad = math.atan2(dn, de)
            if step % 10 == 0:
                if grant:
                    self.autopilot_grants_the_last_request()
                else:
                    self.heartbeat()
                self.fix_report()
            if v.link_up:
                self.send_position()
                v.pose_s = v.t_s
            self.send_range(1000)
            self.daemon.on_tick(v.t_s)
            self.collect()

    @rule(dt=st.sampled_from([0.05, 0.1, 0.1, 0.5, 1.5, 4.0]))
    def time_passes(self, dt):
        end = self.v.t_s + dt
        while self.v.t_s < end - 1e-9:
            self.v.t_s = min(end, self.v.t_s + 0.1)
            self.v.boot_ms += 100
            self.daemon.on_tick(self.v.t_s)
            self.collect()

    @rule()
    def shutdown(self):
        self.daemon.shutdown(self.v.t_s)
        self.collect()

    def fix_report(self):
        """The autopilot reports its fix; the daemon knows it only if the link carries it."""
        if self.v.link_up:
            self.v.heard_fix = self.v.fix
        self.send_gps()

    def heartbeat(self):
        if self.v.link_up:
            self.v.heard()
        self.send_heartbeat()
        self.collect()

    # -- the invariants ---------------------------------------------------------------------------------

    @invariant()
    def the_invariants_hold(self):
        if not hasattr(self, "sent"):
            return
        self.nothing_unsafe_left_the_daemon()
        self.handing_back_leaves_the_rover_stopped()
        self.checked = len(self.sent)

    def nothing_unsafe_left_the_daemon(self):
        for kind, detail in self.sent[self.checked:]:
            if kind in ("arm", "mode"):
                # Invariant 1: no arming or mode selection while the pilot has the vehicle; arming only at
                # the start of a patrol.
                assert not detail["pilot_has_it"], f"{kind} sent while the pilot has the vehicle"
                if kind == "arm":
                    assert not detail["had_control"], "arming after a patrol had started"
            elif kind == "move":
                assert not detail["pilot_has_it"], "a moving command while the pilot has the vehicle"
                # Invariant 2: a fresh pose and a 3-D fix.
                assert detail["fresh"], "a moving command without a fresh pose and a 3-D fix"
                # Invariants 3 and 4.
                assert all(math.isfinite(x) for x in detail["numbers"]), detail
                if detail.get("target") is not None:
                    assert FENCE.contains(*detail["target"]), f"target {detail['target']} outside the fence"
                if detail.get("heading") is not None:
                    yaw, speed, (e, n) = detail["heading"]
                    reach = stopping_distance_m(speed)
                    end = (e + reach * math.cos(yaw), n + reach * math.sin(yaw))
                    assert FENCE.contains(*end) or FENCE.distance_m(*end) < FENCE.distance_m(e, n)
            elif kind == "stop":
                assert all(math.isfinite(x) for x in detail["numbers"]), detail

    def handing_back_leaves_the_rover_stopped(self):
        # Invariant 5: when the daemon stops commanding a rover that is in its hands, the last command of
        # that step is a stop or a HOLD request, never a target the rover would drive on to.
        state = self.daemon.patrol.state.value
        if self.last_state in COMMANDING and state in HANDED_BACK and self.v.heard_ours and self.v.ours:
            step = [k for k, _ in self.sent[self.checked:] if k in ("move", "stop", "mode")]
            assert step and step[-1] in ("stop", "mode"), f"{self.last_state} -> {state}: sent {step}"
        self.last_state = state
        if state in COMMANDING:
            PATROLLED.add(type(self).__name__)

    def record(self, kind: str, **detail) -> None:
        v = self.v
        detail.update(pilot_has_it=v.pilot_has_it, had_control=v.had_control,
                      fresh=v.heard_fix >= 3 and v.t_s - v.pose_s <= POSE_MAX_AGE_S + 1e-9)
        if kind == "mode":
            self.requested.append(("mode", detail["mode"]))
            if detail["mode"] == "HOLD":
                v.hold_asked_s = v.t_s
        elif kind == "arm":
            self.requested.append(("arm", None))
        elif kind == "move" and detail.get("target") is not None:
            self.target = detail["target"]
        self.sent.append((kind, detail))


class ArduPilotSafety(SafetyMachine):
    """MAVLink bytes in and out through the ArduPilot codec."""

    def make_daemon(self, log):
        self.codec = ArduPilotCodec(FRAME)
        self.autopilot = mavlink2.MAVLink(file=None, srcSystem=1, srcComponent=1)
        self.reader = mavlink2.MAVLink(file=None)
        self.reader.robust_parsing = True
        self.last_pose = None
        self.last_yaw_rad = math.nan
        return Daemon(MISSION, self.codec, log, np.random.default_rng(3), prestream=False,
                      latch_store=LatchStore(self.dir))

    def feed(self, msg):
        if self.v.link_up:
            self.daemon.on_events(self.codec.receive(msg.pack(self.autopilot), self.v.t_s), self.v.t_s)

    def send_heartbeat(self):
        v = self.v
        base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if v.armed else 0)
        self.feed(self.autopilot.heartbeat_encode(mavlink2.MAV_TYPE_GROUND_ROVER, mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                                  base, MODES[v.mode], mavlink2.MAV_STATE_ACTIVE))

    def send_gps(self):
        v = self.v
        self.feed(self.autopilot.gps_raw_int_encode(v.boot_ms * 1000, v.fix, 0, 0, 0, 100, 100, 0, 0, 10))
        self.feed(self.autopilot.gps_global_origin_encode(int(FRAME.origin.lat_deg * 1e7),
                                                          int(FRAME.origin.lon_deg * 1e7), 80000))
        self.collect()

    def send_position(self):
        v = self.v
        lat, lon, _ = FRAME.to_geodetic(v.east_m, v.north_m)
        self.feed(self.autopilot.attitude_encode(v.boot_ms, 0.0, 0.0, math.pi / 2 - v.yaw_rad, 0.0, 0.0, 0.0))
        self.feed(self.autopilot.global_position_int_encode(v.boot_ms, int(round(lat * 1e7)), int(round(lon * 1e7)),
                                                            80000, 0, 0, 0, 0, 65535))
        self.last_pose = (v.east_m, v.north_m)
        if math.isfinite(v.yaw_rad):  # a NaN yaw is a corrupt report: the rover still faces where it did
            self.last_yaw_rad = v.yaw_rad
        self.collect()

    def send_range(self, distance_cm):
        self.feed(self.autopilot.distance_sensor_encode(self.v.boot_ms, 20, 1200, distance_cm, 10, 0, 0, 0))
        self.collect()

    def collect(self):
        data = self.codec.take_output()
        for msg in self.reader.parse_buffer(data) or ():
            kind = msg.get_type()
            if kind == "COMMAND_LONG" and msg.command == mavlink2.MAV_CMD_COMPONENT_ARM_DISARM and msg.param1 == 1:
                self.record("arm")
            elif kind == "COMMAND_LONG" and msg.command == mavlink2.MAV_CMD_DO_SET_MODE:
                self.record("mode", mode="GUIDED" if int(msg.param2) == GUIDED else "HOLD")
            elif kind == "SET_POSITION_TARGET_GLOBAL_INT":
                self.record_target(msg)

    def record_target(self, msg):
        numbers = [msg.vx, msg.vy, msg.yaw, msg.yaw_rate, msg.lat_int, msg.lon_int]
        if msg.type_mask == MASK_POSITION_ONLY:
            east, north, _ = FRAME.to_enu(msg.lat_int * 1e-7, msg.lon_int * 1e-7)
            pose = self.last_pose
            holds = pose is not None and math.hypot(east - pose[0], north - pose[1]) <= 0.5
            self.record("stop" if holds else "move", numbers=numbers, target=(float(east), float(north)))
        elif msg.vx == 0 and msg.vy == 0 and msg.yaw_rate == 0:
            self.record("stop", numbers=numbers)
        elif msg.vx == 0 and msg.vy == 0:
            self.record("move", numbers=numbers)
        elif msg.type_mask == MASK_SPEED_TURN_RATE:  # along the body's axis, backwards when vx < 0
            yaw = self.last_yaw_rad + (math.pi if msg.vx < 0 else 0.0)
            self.record("move", numbers=numbers, heading=(yaw, abs(msg.vx), self.last_pose))
        else:
            yaw = math.atan2(msg.vx, msg.vy)  # (vx, vy) is (north, east)
            self.record("move", numbers=numbers, heading=(yaw, math.hypot(msg.vx, msg.vy), self.last_pose))


class RecordingPx4Adapter:
    """Where the PX4 adapter hands intents to mavsdk, the test records them."""

    def __init__(self, machine):
        self.machine = machine

    def input_report(self) -> dict[str, int]:
        return self.machine.px4.input_report()

    def execute(self, intent, time_boot_ms=0):
        m = self.machine
        match intent:
            case Arm():
                m.record("arm")
            case RequestControl():
                m.record("mode", mode="GUIDED")
            case RequestHold():
                m.record("mode", mode="HOLD")
            case PositionTarget():
                numbers = [intent.east_m, intent.north_m, intent.vel_east_m_s, intent.vel_north_m_s, intent.yaw_rad]
                pose = m.daemon.gate._pose
                m.record("stop" if is_stop(intent, pose) else "move", numbers=numbers,
                         target=(intent.east_m, intent.north_m))
            case TurnOnSpot():
                m.record("stop" if intent.yaw_rate_rad_s == 0 else "move", numbers=[intent.yaw_rate_rad_s])
            case Heading():
                pose = m.daemon.gate._pose
                m.record("move", numbers=[intent.yaw_rad, intent.speed_m_s],
                         heading=(intent.yaw_rad, intent.speed_m_s, (pose.east_m, pose.north_m)))
            case Drive():
                pose = m.daemon.gate._pose
                yaw = pose.yaw_rad + (math.pi if intent.speed_m_s < 0 else 0.0)
                m.record("stop" if intent.speed_m_s == 0 == intent.yaw_rate_rad_s else "move",
                         numbers=[intent.speed_m_s, intent.yaw_rate_rad_s],
                         heading=(yaw, abs(intent.speed_m_s), (pose.east_m, pose.north_m)))


class Px4Safety(SafetyMachine):
    """MavlinkDirect fields in through the PX4 adapter's decoder; intents out where mavsdk would take them."""

    def make_daemon(self, log):
        self.px4 = Px4Link("udpin://0.0.0.0:14540", FRAME, None)
        self.px4._spawn = lambda coro, what, forever=True: coro.close()  # no mavsdk to ask for streams
        return Daemon(MISSION, RecordingPx4Adapter(self), log, np.random.default_rng(3), prestream=True,
                      latch_store=LatchStore(self.dir))

    def feed(self, name, fields):
        if self.v.link_up:
            self.daemon.on_events(self.px4.decoder.decode(name, fields, self.v.t_s), self.v.t_s)

    def send_heartbeat(self):
        v = self.v
        self.feed("HEARTBEAT", {"custom_mode": PX4_MODES[v.mode], "base_mode": 1 | (128 if v.armed else 0)})

    def send_gps(self):
        self.feed("GPS_RAW_INT", {"time_usec": self.v.boot_ms * 1000, "fix_type": self.v.fix})
        self.feed("HOME_POSITION", {})
        self.collect()

    def send_position(self):
        v = self.v
        lat, lon, _ = FRAME.to_geodetic(v.east_m, v.north_m)
        self.feed("ATTITUDE", {"time_boot_ms": v.boot_ms, "yaw": math.pi / 2 - v.yaw_rad})
        self.feed("GLOBAL_POSITION_INT", {"time_boot_ms": v.boot_ms, "lat": int(round(lat * 1e7)),
                                          "lon": int(round(lon * 1e7)), "vx": 0, "vy": 0})
        self.collect()

    def send_range(self, distance_cm):
        distances = [distance_cm] * 72
        self.feed("OBSTACLE_DISTANCE", {"time_usec": self.v.boot_ms * 1000, "distances": distances, "increment": 5,
                                        "increment_f": 5.0, "angle_offset": 0.0, "min_distance": 20,
                                        "max_distance": 1200, "frame": 12})
        self.collect()

    def collect(self):
        """Intents are recorded as the daemon hands them over."""


PROPERTY_SETTINGS = settings(max_examples=EXAMPLES, stateful_step_count=60, deadline=None, database=None,
                             suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])
TestArduPilotSafety = ArduPilotSafety.TestCase
TestArduPilotSafety.settings = PROPERTY_SETTINGS
TestPx4Safety = Px4Safety.TestCase
TestPx4Safety.settings = PROPERTY_SETTINGS


def test_the_property_runs_reach_patrols():
    # Runs after the two machines above (file order): they must have exercised real patrols, else they
    # proved nothing.
    assert PATROLLED == {"ArduPilotSafety", "Px4Safety"}


@pytest.mark.parametrize("machine", [ArduPilotSafety, Px4Safety], ids=["ardupilot", "px4"])
def test_a_fix_regained_during_a_link_cut_lets_the_patrol_resume(machine):
    # A sequence the property run found: the fix comes back while the link is down, and the daemon learns of
    # it from the next report once the link is back.
    m = machine()
    m.start(patrolling=True)
    for step in (lambda: m.gps(0), lambda: m.nominal(2, True), lambda: m.link(False), lambda: m.gps(3),
                 lambda: m.link(True), lambda: m.nominal(3, True)):
        moves = sum(kind == "move" for kind, _ in m.sent)
        step()
        m.the_invariants_hold()
    assert sum(kind == "move" for kind, _ in m.sent) > moves, "the patrol did not resume"
    m.teardown()


def test_a_reverse_after_a_corrupt_yaw_report_is_judged_along_the_way_the_rover_faces():
    # A sequence the long property run found: a NaN yaw (which the daemon drops, keeping the last good one),
    # then a return at 0 cm, and the avoidance backs up along the body's axis.
    m = ArduPilotSafety()
    m.start(patrolling=True)
    for step in (lambda: m.position(0.0, 0.0, False, math.nan), lambda: m.range_reading(0),
                 lambda: m.time_passes(0.05)):
        step()
        m.the_invariants_hold()
    assert any(kind == "move" and d.get("heading") for kind, d in m.sent)
    m.teardown()


class TestArduPilotSafetyLong(ArduPilotSafety.TestCase):
    pytestmark = pytest.mark.slow
    settings = settings(PROPERTY_SETTINGS, max_examples=400)


class TestPx4SafetyLong(Px4Safety.TestCase):
    pytestmark = pytest.mark.slow
    settings = settings(PROPERTY_SETTINGS, max_examples=400)
