"""PX4 through mavsdk (the native ctypes binding, mavsdk 4.x): Offboard setpoints, actions, raw telemetry.

How the messages reach us: everything the patrol reads - HEARTBEAT (mode, armed, link liveness),
GLOBAL_POSITION_INT, ATTITUDE, GPS_RAW_INT, HOME_POSITION / GPS_GLOBAL_ORIGIN and the range messages
DISTANCE_SENSOR and OBSTACLE_DISTANCE (72 sectors) - comes through mavsdk's MavlinkDirect plugin
(`mavsdk.asyncio.plugins.mavlink_direct`), on the same mavsdk connection as Offboard. MavlinkDirect hands
over every field as JSON, so there is no second MAVLink endpoint to route and no second parser to keep in
step; mavsdk's Telemetry plugin would drop the sensor id and has no OBSTACLE_DISTANCE at all.

What it relies on from PX4 and mavsdk:
- mavsdk identifies itself as a companion computer; the component id is set to 191;
- mavsdk's Offboard plugin re-sends the last setpoint at 20 Hz once one is set, which is the > 2 Hz
  stream PX4 needs before (and, COM_OF_LOSS_T, during) Offboard; `start()` switches to Offboard and
  fails while PX4 refuses; mavsdk stops streaming by itself 3 s after the vehicle left Offboard;
- patrol targets go as local NED position + velocity (feed-forward) + yaw about the EKF origin that
  GPS_GLOBAL_ORIGIN reports, and as global positions with yaw until it is known
  (companion.adapters.px4_offboard, which the lockstep codec shares);
- the steering is the control allocator's airframe, CA_AIRFRAME: 5 Rover (Ackermann), 6 Rover
  (Differential), read through mavsdk's Param plugin;
- HOLD is `action.hold()` (custom_mode 0x03040000, AUTO/LOITER).
This module translates only; when to start Offboard, arm or hold comes from the patrol.
"""

from __future__ import annotations

import asyncio
import json

from companion.adapters import COMPANION_COMPONENT_ID, PX4_STREAMS_US, LinkNote, mission_link
from companion.adapters.px4_decode import MESSAGES, Px4Decoder
from companion.adapters.px4_offboard import (SETPOINT_INTENTS, GlobalTarget, LocalTarget, OffboardSetpoints,
                                             VelocityTarget)
from companion.avoidance import StatusText
from companion.patrol import Arm, Fault, RequestControl, RequestHold, SpeedLimit, SteeringReport
from geo.enu import LocalFrame

AUTOPILOT_WAIT_S = 2.0
# What PX4 does on Offboard loss (COM_OBL_RC_ACT) and, with no RC, on RC loss (NAV_RCL_ACT).
PX4_ACTIONS = {
    "COM_OBL_RC_ACT": {0: "Position, or its RC-loss action without RC", 1: "Altitude", 2: "Manual", 3: "Return",
                       4: "Land", 5: "Hold", 6: "Terminate", 7: "Disarm"},
    "NAV_RCL_ACT": {0: "none", 1: "Hold", 2: "Return", 3: "Land", 5: "Terminate", 6: "Disarm"},
}
CA_AIRFRAME_STEERING = {5: "ackermann", 6: "skid"}


def steering_of_airframe(ca_airframe: int) -> str | None:
    """The steering a PX4 CA_AIRFRAME value means, None for anything that is not a 2-D rover frame."""
    return CA_AIRFRAME_STEERING.get(ca_airframe)


class Px4Link:
    """The mavsdk side of the daemon; offers what the asyncio shell drives (next_events, flush, heartbeat)."""

    def __init__(self, url: str, frame: LocalFrame, clock):
        self.decoder = Px4Decoder(frame)
        self.url = url
        self.frame = frame
        self.clock = clock
        self._events: asyncio.Queue = asyncio.Queue()
        self._intents: asyncio.Queue = asyncio.Queue()
        self._tasks: list[asyncio.Task] = []
        self._mavsdk = None
        self._system = None
        self._offboard = self._action = self._direct = None
        self._target_system: int | None = None
        self._setpoints = OffboardSetpoints()

    @classmethod
    async def connect(cls, url: str, frame: LocalFrame, clock) -> "Px4Link":
        from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
        from mavsdk.logging import LogLevel, log_subscribe

        # mavsdk's own debug and info lines would swamp the daemon's stderr; warnings and errors stay.
        log_subscribe(lambda level, message, file, line: level < LogLevel.WARN)
        link = cls(url, frame, clock)
        config = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
        config.component_id = COMPANION_COMPONENT_ID
        link._mavsdk = Mavsdk(config)
        await link._mavsdk.add_any_connection(url)
        link._spawn(link._attach(), "attaching to the autopilot", forever=False)
        return link

    def _spawn(self, coro, what: str, forever: bool = True) -> None:
        """Run a mavsdk task under supervision: should it fail (or, being meant to run for ever, end), the
        patrol hears a Fault and stops the rover, instead of the link going quiet in silence."""
        task = asyncio.create_task(coro)
        self._tasks.append(task)

        def done(t: asyncio.Task) -> None:
            if t.cancelled():
                return
            exc = t.exception()
            if exc is not None:
                detail = f"{what} failed: {type(exc).__name__}: {exc}"
            elif forever:
                detail = f"{what} ended"
            else:
                return
            self._events.put_nowait([Fault(self.clock.now_s(), detail)])

        task.add_done_callback(done)

    async def _attach(self) -> None:
        from mavsdk.asyncio.plugins.action import ActionAsync
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync
        from mavsdk.asyncio.plugins.offboard import OffboardAsync

        while self._system is None:
            self._system = await self._mavsdk.first_autopilot(timeout_s=AUTOPILOT_WAIT_S)
        self._target_system = await self._system.get_system_id()
        self._offboard = OffboardAsync(self._system)
        self._action = ActionAsync(self._system)
        self._direct = MavlinkDirectAsync(self._system)
        for name in MESSAGES:
            self._spawn(self._listen(name), f"listening to {name}")
        for name in mission_link.MISSION_MESSAGES:
            self._spawn(self._listen_mission(name), f"listening to {name}")
        self._spawn(self._perform_intents(), "sending setpoints")
        await self._request_streams()
        await self._read_failsafe_params()
        await self._read_steering()

    async def _read_steering(self) -> None:
        from mavsdk.asyncio.plugins.param import ParamAsync, ParamError

        param = ParamAsync(self._system)
        try:
            airframe = await param.get_param_int("CA_AIRFRAME")
        except ParamError as exc:
            self._events.put_nowait([LinkNote(self.clock.now_s(), "steering", f"CA_AIRFRAME not read: {exc}")])
            return
        finally:
            param.destroy()
        steering = steering_of_airframe(airframe)
        if steering is None:
            self._events.put_nowait([LinkNote(self.clock.now_s(), "steering", f"CA_AIRFRAME {airframe} is no rover")])
        else:
            self._events.put_nowait([SteeringReport(self.clock.now_s(), steering, f"CA_AIRFRAME={airframe}")])

    # -- inbound ------------------------------------------------------------------------------------

    async def _listen(self, name: str) -> None:
        async for message in self._direct.subscribe_message(name):
            if message.system_id != self._target_system or message.component_id != 1:
                continue
            events = self.decoder.decode_json(name, message.fields_json, self.clock.now_s())
            if self.decoder.take_streams_wanted():
                self._spawn(self._request_streams(), "requesting streams", forever=False)
            if events:
                self._events.put_nowait(events)

    async def _listen_mission(self, name: str) -> None:
        """The mission protocol's answers, as records for the yard (companion.runtime.yard)."""
        async for message in self._direct.subscribe_message(name):
            if message.system_id != self._target_system or message.component_id != 1:
                continue
            record = mission_link.decode(name, json.loads(message.fields_json))
            if record is not None:
                self._events.put_nowait([record])

    def send_mission(self, records) -> None:
        """Send mission-protocol requests through MavlinkDirect (dropped until the autopilot is attached:
        the download asks again after its timeout)."""
        if records and self._direct is not None:
            self._spawn(self._send_mission(list(records)), "sending mission requests", forever=False)

    async def _send_mission(self, records) -> None:
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectError, MavlinkMessage

        for record in records:
            name, fields = mission_link.encode(record, self._target_system, 1)
            try:
                await self._direct.send_message(MavlinkMessage(name, 0, 0, self._target_system, 1,
                                                               json.dumps(fields)))
            except MavlinkDirectError as exc:
                self._events.put_nowait([LinkNote(self.clock.now_s(), "refused", f"{name}: {exc}")])

    def use_frame(self, frame: LocalFrame) -> None:
        """Targets and positions about another mission origin from now on (a mission read anew)."""
        self.frame = frame
        self.decoder.use_frame(frame)

    async def _read_failsafe_params(self) -> None:
        """Log what PX4 does if this daemon stops: leave Offboard after COM_OF_LOSS_T, then its actions."""
        from mavsdk.asyncio.plugins.param import ParamAsync
        from mavsdk.exceptions import MavsdkError

        param = ParamAsync(self._system)
        values = []
        for name, getter in (("COM_OF_LOSS_T", param.get_param_float), ("COM_OBL_RC_ACT", param.get_param_int),
                             ("NAV_RCL_ACT", param.get_param_int)):
            try:
                value = await getter(name)
                values.append(f"{name} = {value:g}" + (f" ({PX4_ACTIONS[name].get(int(value), 'other')})"
                                                       if name in PX4_ACTIONS else " s"))
            except MavsdkError:
                values.append(f"{name} unknown")
        param.destroy()
        self._events.put_nowait([LinkNote(self.clock.now_s(), "failsafe",
                                          "if this daemon stops, PX4 drives on to its last setpoint and leaves "
                                          "Offboard after " + "; then ".join(values))])

    async def _request_streams(self) -> None:
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectError, MavlinkMessage

        for msg_id, interval_us in PX4_STREAMS_US.items():
            fields = {"target_system": self._target_system, "target_component": 1, "command": 511,
                      "confirmation": 0, "param1": msg_id, "param2": interval_us, "param3": 0, "param4": 0,
                      "param5": 0, "param6": 0, "param7": 0}
            try:
                await self._direct.send_command(MavlinkMessage("COMMAND_LONG", 0, 0, self._target_system, 1,
                                                               json.dumps(fields)))
            except MavlinkDirectError as exc:
                self._events.put_nowait([LinkNote(self.clock.now_s(), "ack", f"interval {msg_id}: {exc}")])

    async def next_events(self, now_s) -> list:
        return await self._events.get()

    def input_report(self) -> dict[str, int]:
        """Input dropped so far, by rule (for the run's summary)."""
        return self.decoder.input_report()

    # -- outbound -----------------------------------------------------------------------------------

    def execute(self, intent, time_boot_ms: int = 0) -> None:
        if self._offboard is not None:
            self._intents.put_nowait(intent)

    async def _perform_intents(self) -> None:
        from mavsdk.asyncio.plugins.offboard import PositionGlobalYaw, PositionNedYaw, VelocityNedYaw
        from mavsdk.exceptions import MavsdkError

        while True:
            intent = await self._intents.get()
            if isinstance(intent, SETPOINT_INTENTS) and not self._intents.empty():
                continue  # a newer command is queued behind this setpoint: it is stale already
            try:
                if isinstance(intent, SETPOINT_INTENTS):
                    match self._setpoints.setpoint(intent, self.decoder.pose, self.frame, self.decoder.ekf_frame):
                        case GlobalTarget() as t:
                            await self._offboard.set_position_global(PositionGlobalYaw(
                                t.lat_deg, t.lon_deg, 0.0, t.yaw_deg, PositionGlobalYaw.AltitudeType.REL_HOME))
                        case LocalTarget() as t:
                            await self._offboard.set_position_velocity_ned(
                                PositionNedYaw(t.north_m, t.east_m, 0.0, t.yaw_deg),
                                VelocityNedYaw(t.vel_north_m_s, t.vel_east_m_s, 0.0, t.yaw_deg))
                        case VelocityTarget() as t:
                            await self._offboard.set_velocity_ned(VelocityNedYaw(t.vel_north_m_s, t.vel_east_m_s,
                                                                                 0.0, t.yaw_deg))
                match intent:
                    case StatusText():
                        await self._statustext(intent)
                    case RequestControl():
                        await self._offboard.start()
                    case RequestHold():
                        await self._action.hold()
                    case Arm():
                        await self._action.arm()
                    case SpeedLimit():
                        pass  # Offboard follows the velocity feed-forward sent with every setpoint
            except MavsdkError as exc:
                self._events.put_nowait([LinkNote(self.clock.now_s(), "refused", f"{type(intent).__name__}: {exc}")])

    async def _statustext(self, intent: StatusText) -> None:
        from mavsdk.asyncio.plugins.mavlink_direct import MavlinkMessage

        fields = {"severity": intent.severity, "text": intent.text[:50], "id": 0, "chunk_seq": 0}
        await self._direct.send_message(MavlinkMessage("STATUSTEXT", 0, 0, 0, 0, json.dumps(fields)))

    def flush(self) -> None:
        """Intents are performed by the worker task as they come."""

    def heartbeat(self) -> None:
        """mavsdk sends the companion's HEARTBEAT itself."""

    async def close(self) -> None:
        for task in self._tasks:
            task.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        for plugin in (self._offboard, self._action, self._direct):
            if plugin is not None:
                plugin.destroy()
        if self._mavsdk is not None:
            self._mavsdk.destroy()


