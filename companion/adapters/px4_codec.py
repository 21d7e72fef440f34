"""PX4 over plain MAVLink, sans-IO: what companion.adapters.px4 exchanges through mavsdk, as bytes, for the
lockstep simulation (companion.runtime.lockstep), where mavsdk's wall-clock threads cannot run.

It sends what mavsdk sends (MAVSDK `offboard_impl.cpp`, `system_impl.cpp`): the same Offboard setpoints
(companion.adapters.px4_offboard) with mavsdk's frames and type masks, the last one again every
RESEND_INTERVAL_S once one is set, until a HEARTBEAT shows the vehicle out of Offboard more than
OFFBOARD_GRACE_S after Offboard was asked for; Offboard, Hold and arming as COMMAND_LONG; the stream requests
and the CA_AIRFRAME read of the mavsdk driver. It decodes with the driver's own Px4Decoder. What it does not
do: mavsdk's command retries (the patrol asks again), and the failsafe-parameter note of the driver's log.
"""

from __future__ import annotations

import math
import struct

from pymavlink.dialects.v20 import common as mavlink2

from companion.adapters import COMPANION_COMPONENT_ID, PX4_STREAMS_US, LinkNote
from companion.adapters.px4 import steering_of_airframe
from companion.adapters.outbox import Outbox
from companion.adapters.px4_decode import MESSAGES, OFFBOARD_MAIN, Px4Decoder
from companion.adapters.px4_offboard import (SETPOINT_INTENTS, GlobalTarget, LocalTarget, OffboardSetpoints,
                                             VelocityTarget)
from companion.avoidance import StatusText
from companion.patrol import Arm, RequestControl, RequestHold, SteeringReport
from geo.enu import LocalFrame

RESEND_INTERVAL_S = 0.05  # mavsdk's SEND_INTERVAL_S
OFFBOARD_GRACE_S = 3.0  # mavsdk ignores heartbeats without Offboard this long after start()
AIRFRAME_ASK_S = 1.0
AIRFRAME_ASKS = 5
HOLD_MAIN, HOLD_SUB = 4, 3  # AUTO / LOITER
AUTOPILOT_COMPONENT = 1
# mavsdk's masks (offboard_impl.cpp): ignore accelerations and the yaw rate, and what the setpoint leaves out.
IGNORE_POSITION = 0b111
IGNORE_VELOCITY = 0b111 << 3
IGNORE_ACCELERATION = 0b111 << 6
IGNORE_YAW_RATE = 1 << 11
MASK_POSITION = IGNORE_VELOCITY | IGNORE_ACCELERATION | IGNORE_YAW_RATE
MASK_POSITION_VELOCITY = IGNORE_ACCELERATION | IGNORE_YAW_RATE
MASK_VELOCITY = IGNORE_POSITION | IGNORE_ACCELERATION | IGNORE_YAW_RATE
COMMANDS = {mavlink2.MAV_CMD_DO_SET_MODE: "mode", mavlink2.MAV_CMD_COMPONENT_ARM_DISARM: "arming"}


def airframe_of(param_value: float) -> int:
    """PX4 sends integer parameters bytewise: the int32's bytes read as a float."""
    return struct.unpack("<i", struct.pack("<f", param_value))[0]


class Px4Codec(Outbox):
    """Bytes in -> patrol events; intents -> bytes (take_output); advance(now_s) keeps the setpoint stream."""

    def __init__(self, frame: LocalFrame):
        super().__init__()
        self.decoder = Px4Decoder(frame)
        self.frame = frame
        self.mav = mavlink2.MAVLink(None, srcSystem=1, srcComponent=COMPANION_COMPONENT_ID)
        self.mav.robust_parsing = True
        self.target_system: int | None = None
        self._setpoints = OffboardSetpoints()
        self._streaming = None  # the setpoint mavsdk would be repeating
        self._last_sent_s = -math.inf
        self._offboard_asked_s = -math.inf
        self._airframe_known = False
        self._airframe_asks = 0
        self._airframe_asked_s = -math.inf
        self._now_s = 0.0
        self._time_boot_ms = 0
        self._notes: list[LinkNote] = []  # what execute() has to report, handed over with the next events

    def use_frame(self, frame: LocalFrame) -> None:
        self.frame = frame
        self.decoder.use_frame(frame)

    def input_report(self) -> dict[str, int]:
        return self.decoder.input_report()

    # -- inbound ------------------------------------------------------------------------------------

    def receive(self, data: bytes, now_s: float) -> list:
        self._now_s = now_s
        events, self._notes = self._notes, []
        for msg in self.mav.parse_buffer(data) or ():
            events.extend(self._decode(msg, now_s))
        return events

    def _decode(self, msg, now_s: float) -> list:
        kind = msg.get_type()
        if kind == "HEARTBEAT" and self.target_system is None:
            if msg.type != mavlink2.MAV_TYPE_GROUND_ROVER or msg.autopilot != mavlink2.MAV_AUTOPILOT_PX4:
                return []
            self.target_system = msg.get_srcSystem()
            self.mav.srcSystem = self.target_system  # a companion shares its vehicle's system id
            self._request_streams()
        if msg.get_srcSystem() != self.target_system or msg.get_srcComponent() != AUTOPILOT_COMPONENT:
            return []
        if kind == "HEARTBEAT":
            self._follow_offboard(msg, now_s)
        if kind == "PARAM_VALUE":
            return self._param(msg, now_s)
        if kind == "COMMAND_ACK":
            return self._ack(msg, now_s)
        if kind not in MESSAGES:
            return []
        events = self.decoder.decode(kind, msg.to_dict(), now_s)
        if self.decoder.take_streams_wanted():
            self._request_streams()
        return events + self._ask_airframe(now_s)

    def _follow_offboard(self, msg, now_s: float) -> None:
        offboard = (msg.custom_mode >> 16) & 0xFF == OFFBOARD_MAIN
        if not offboard and self._streaming is not None and now_s - self._offboard_asked_s > OFFBOARD_GRACE_S:
            self._streaming = None

    def _ask_airframe(self, now_s: float) -> list:
        if self._airframe_known or now_s - self._airframe_asked_s < AIRFRAME_ASK_S:
            return []
        if self._airframe_asks >= AIRFRAME_ASKS:
            self._airframe_known = True
            return [LinkNote(now_s, "steering", "CA_AIRFRAME not read: no answer")]
        self._airframe_asks += 1
        self._airframe_asked_s = now_s
        self._send(self.mav.param_request_read_encode(self.target_system, AUTOPILOT_COMPONENT, b"CA_AIRFRAME", -1))
        return []

    def _param(self, msg, now_s: float) -> list:
        if msg.param_id != "CA_AIRFRAME" or self._airframe_known:
            return []
        self._airframe_known = True
        airframe = airframe_of(msg.param_value)
        steering = steering_of_airframe(airframe)
        if steering is None:
            return [LinkNote(now_s, "steering", f"CA_AIRFRAME {airframe} is no rover")]
        return [SteeringReport(now_s, steering, f"CA_AIRFRAME={airframe}")]

    def _ack(self, msg, now_s: float) -> list:
        what = COMMANDS.get(msg.command)
        if what is None or msg.result in (mavlink2.MAV_RESULT_ACCEPTED, mavlink2.MAV_RESULT_IN_PROGRESS):
            return []
        result = mavlink2.enums["MAV_RESULT"][msg.result].name if msg.result in mavlink2.enums["MAV_RESULT"] \
            else str(msg.result)
        return [LinkNote(now_s, "refused", f"{what} command: {result}")]

    # -- outbound -----------------------------------------------------------------------------------

    def advance(self, now_s: float) -> None:
        """Repeat the last setpoint as mavsdk's Offboard plugin does on its own timer."""
        self._now_s = now_s
        if self._streaming is not None and now_s - self._last_sent_s >= RESEND_INTERVAL_S - 1e-9:
            self._send_setpoint(self._streaming, now_s)

    def _request_streams(self) -> None:
        for msg_id, interval_us in PX4_STREAMS_US.items():
            self._command(mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL, msg_id, interval_us)

    def _command(self, command: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self._send(self.mav.command_long_encode(self.target_system, AUTOPILOT_COMPONENT, command, 0, *p))

    def execute(self, intent, time_boot_ms: int = 0) -> None:
        if self.target_system is None:
            return
        self._time_boot_ms = time_boot_ms
        if isinstance(intent, SETPOINT_INTENTS):
            target = self._setpoints.setpoint(intent, self.decoder.pose, self.frame, self.decoder.ekf_frame)
            if target is not None:
                self._streaming = target
                self._send_setpoint(target, self._now_s)
            return
        match intent:
            case StatusText():
                self._send(self.mav.statustext_encode(intent.severity, intent.text[:50].encode()))
            case RequestControl() if self._streaming is None:
                # mavsdk's start() refuses before any setpoint (NoSetpointSet): nothing goes out.
                self._notes.append(LinkNote(self._now_s, "refused", "RequestControl: no setpoint set"))
            case RequestControl():
                self._offboard_asked_s = self._now_s
                self._command(mavlink2.MAV_CMD_DO_SET_MODE, mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, OFFBOARD_MAIN)
            case RequestHold():
                self._command(mavlink2.MAV_CMD_DO_SET_MODE, mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, HOLD_MAIN,
                              HOLD_SUB)
            case Arm():
                self._command(mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    def _send_setpoint(self, target, now_s: float) -> None:
        self._last_sent_s = now_s
        boot_ms = self._time_boot_ms & 0xFFFFFFFF
        system, component = self.target_system, AUTOPILOT_COMPONENT
        match target:
            case GlobalTarget():
                self._send(self.mav.set_position_target_global_int_encode(
                    boot_ms, system, component, mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, MASK_POSITION,
                    round(target.lat_deg * 1e7), round(target.lon_deg * 1e7), 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                    math.radians(target.yaw_deg), 0.0))
            case LocalTarget():
                self._send(self.mav.set_position_target_local_ned_encode(
                    boot_ms, system, component, mavlink2.MAV_FRAME_LOCAL_NED, MASK_POSITION_VELOCITY,
                    target.north_m, target.east_m, 0.0, target.vel_north_m_s, target.vel_east_m_s, 0.0, 0.0, 0.0,
                    0.0, math.radians(target.yaw_deg), 0.0))
            case VelocityTarget():
                self._send(self.mav.set_position_target_local_ned_encode(
                    boot_ms, system, component, mavlink2.MAV_FRAME_LOCAL_NED, MASK_VELOCITY, 0.0, 0.0, 0.0,
                    target.vel_north_m_s, target.vel_east_m_s, 0.0, 0.0, 0.0, 0.0, math.radians(target.yaw_deg), 0.0))
