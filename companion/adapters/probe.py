"""Read an autopilot's parameters, state and streams off a MAVLink link for `chaos-patrol doctor`.

pymavlink for both autopilots: ArduPilot's links are the daemon's own, and PX4 speaks plain MAVLink on the
UDP port mavsdk uses, so one reader sees both the same way (mavsdk's plugins hide the parameter index and
type, and the rate at which each message arrives). The probe speaks as the daemon does: a companion's
HEARTBEAT (component 191) on the vehicle's system id once it is known, the daemon's SET_MESSAGE_INTERVAL
requests, and the mission's signing key when it has one.

In order: the autopilot's first HEARTBEAT; PARAM_REQUEST_LIST, with PARAM_REQUEST_READ of every index still
missing when the list stops; then a window over which every message is counted. A link that yields no
autopilot, or an autopilot that answers no parameter read, is a `ProbeError`: one line.
"""

from __future__ import annotations

import os
import struct
import time
from collections import Counter
from dataclasses import dataclass, field

from companion.adapters import COMPANION_COMPONENT_ID
from companion.link_url import SERIAL, Endpoint
from companion.preflight import ARDUPILOT, PX4, Observation

HEARTBEAT_WAIT_S = 5.0  # no autopilot HEARTBEAT within this: nothing to doctor
PARAM_FIRST_WAIT_S = 3.0  # no PARAM_VALUE at all within this: the autopilot refuses parameter reads
PARAM_QUIET_S = 0.5  # the list has stopped when nothing new came for this long ...
PARAM_READ_ROUNDS = 3  # ... then the missing indices are read one by one, this many times at most
WINDOW_S = 3.0  # streams are counted over this long, after the parameters
HEARTBEAT_PERIOD_S = 1.0
AUTOPILOT_COMPONENT = 1  # MAV_COMP_ID_AUTOPILOT1
AUTOPILOTS = {3: ARDUPILOT, 12: PX4}  # HEARTBEAT autopilot: MAV_AUTOPILOT_ARDUPILOTMEGA, MAV_AUTOPILOT_PX4
MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, MAV_STATE_ACTIVE = 18, 8, 4
MISSION_TYPE_FENCE = 1
CMD_REQUEST_MESSAGE, CMD_SET_MESSAGE_INTERVAL, CMD_RUN_PREARM_CHECKS = 512, 511, 401
AUTOPILOT_VERSION, HOME_POSITION, GPS_GLOBAL_ORIGIN = 148, 242, 49
INT_PARAM_TYPES = {1: "<B", 2: "<b", 3: "<H", 4: "<h", 5: "<I", 6: "<i"}  # MAV_PARAM_TYPE -> struct format


class ProbeError(Exception):
    """The link yields nothing to doctor: one line saying what was heard instead."""


@dataclass
class Probe:
    """An Observation and what the report's header says about the link."""

    observation: Observation
    system_id: int
    params_read: int
    params_total: int
    firmware: str | None
    elapsed_s: float
    unread: list[int] = field(default_factory=list)  # parameter indices never answered


def mavutil_device(endpoint: Endpoint) -> tuple[str, dict]:
    """The pymavlink connection string (and options) of an endpoint."""
    if endpoint.kind == SERIAL:
        return endpoint.host, {"baud": endpoint.port}
    return f"{endpoint.kind}:{endpoint.host}:{endpoint.port}", {}


def decode_param(autopilot: str, value: float, param_type: int) -> float:
    """PX4 sends integer parameters bytewise (the integer's bytes read as a float); ArduPilot casts them."""
    fmt = INT_PARAM_TYPES.get(param_type)
    if autopilot != PX4 or fmt is None:
        return float(value)
    raw = struct.pack("<f", value)[:struct.calcsize(fmt)]
    return float(struct.unpack(fmt, raw)[0])


def probe(endpoint: Endpoint, url: str, streams_us: dict[int, int], signing_key: bytes | None = None) -> Probe:
    """Connect, ask for the streams the daemon asks for (message id -> interval, us), read, count; ProbeError
    (one line) when there is nothing to doctor."""
    os.environ.setdefault("MAVLINK20", "1")  # before pymavlink's mavutil loads its dialect: message ids > 255
    from pymavlink import mavutil

    device, options = mavutil_device(endpoint)
    try:
        link = mavutil.mavlink_connection(device, source_system=1, source_component=COMPANION_COMPONENT_ID,
                                          retries=0, **options)
    except (OSError, ValueError) as exc:
        raise ProbeError(f"cannot open {url}: {getattr(exc, 'strerror', None) or exc}") from None
    try:
        return _Reader(link, mavutil.mavlink, url, streams_us, signing_key).read()
    finally:
        link.close()


class _Reader:
    def __init__(self, link, dialect, url: str, streams_us: dict[int, int], signing_key: bytes | None):
        self.link, self.url, self.streams_us = link, url, streams_us
        self.streams_hz = {dialect.mavlink_map[i].msgname: 1e6 / us for i, us in streams_us.items()}
        self.keyed = signing_key is not None
        if self.keyed:
            # Accept every frame, so that frames signed with another key are seen and counted, not dropped.
            link.setup_signing(signing_key, sign_outgoing=True, allow_unsigned_callback=lambda mav, msg_id: True)
        self.start_s = time.monotonic()
        self.last_heartbeat_s = -1e9
        self.target: tuple[int, int] | None = None
        self.autopilot: str | None = None
        self.vehicle_type = 0
        self.strangers: dict[tuple[int, int], str] = {}
        self.params: dict[int, tuple[str, float]] = {}
        self.param_count: int | None = None
        self.last_param_s: float | None = None
        self.version: int | None = None
        self.counting = False
        self.counts: Counter = Counter()
        self.state: dict = {"texts": [], "distance_sensors": {}, "mavlink2": None, "signed": 0, "unsigned": 0}

    # -- the steps ---------------------------------------------------------------------------------------
    def read(self) -> Probe:
        self._pump_until(lambda: self.target is not None, HEARTBEAT_WAIT_S)
        if self.target is None:
            raise ProbeError(self._no_autopilot())
        self._ask()
        self._read_params()
        self.counting = True
        window_start = time.monotonic()
        self._pump_until(lambda: False, WINDOW_S)
        elapsed = time.monotonic() - window_start
        return self._result(elapsed)

    def _no_autopilot(self) -> str:
        if self.strangers:
            heard = ", ".join(f"system {s} component {c} ({what})" for (s, c), what in self.strangers.items())
            return f"no autopilot on {self.url} within {HEARTBEAT_WAIT_S:g} s, only {heard}"
        if self.keyed and self.link.mav.signing.badsig_count:
            return f"no autopilot on {self.url} within {HEARTBEAT_WAIT_S:g} s: frames arrive signed with another key"
        return f"no autopilot HEARTBEAT on {self.url} within {HEARTBEAT_WAIT_S:g} s (nothing answered)"

    def _ask(self) -> None:
        system, component = self.target
        mav = self.link.mav
        mav.param_request_list_send(system, component)
        for msg_id, interval_us in self.streams_us.items():
            mav.command_long_send(system, component, CMD_SET_MESSAGE_INTERVAL, 0, msg_id, interval_us, 0, 0, 0, 0, 0)
        for msg_id in (AUTOPILOT_VERSION, HOME_POSITION, GPS_GLOBAL_ORIGIN):
            mav.command_long_send(system, component, CMD_REQUEST_MESSAGE, 0, msg_id, 0, 0, 0, 0, 0, 0)
        mav.command_long_send(system, component, CMD_RUN_PREARM_CHECKS, 0, 0, 0, 0, 0, 0, 0, 0)
        mav.mission_request_list_send(system, component, MISSION_TYPE_FENCE)

    def _read_params(self) -> None:
        asked_s = time.monotonic()
        self._pump_until(lambda: self.params, PARAM_FIRST_WAIT_S / 2)
        if not self.params:  # the first request may have crossed the autopilot's boot or a lost datagram
            self.link.mav.param_request_list_send(*self.target)
            self._pump_until(lambda: self.params, PARAM_FIRST_WAIT_S - (time.monotonic() - asked_s))
        if not self.params:
            raise ProbeError(f"the {self.autopilot} autopilot (system {self.target[0]}) on {self.url} answered no "
                             f"parameter read within {PARAM_FIRST_WAIT_S:g} s (PARAM_REQUEST_LIST)")
        for _ in range(PARAM_READ_ROUNDS + 1):
            self._pump_until(self._params_quiet, 30.0)
            missing = self._missing()
            if not missing:
                return
            for index in missing:
                self.link.mav.param_request_read_send(*self.target, b"", index)
            self.last_param_s = time.monotonic()

    def _params_quiet(self) -> bool:
        return not self._missing() or time.monotonic() - self.last_param_s > PARAM_QUIET_S

    def _missing(self) -> list[int]:
        return [i for i in range(self.param_count or 0) if i not in self.params]

    # -- the link ----------------------------------------------------------------------------------------
    def _pump_until(self, done, timeout_s: float) -> None:
        deadline = time.monotonic() + max(0.0, timeout_s)
        while not done():
            now = time.monotonic()
            if now >= deadline:
                return
            if now - self.last_heartbeat_s >= HEARTBEAT_PERIOD_S:
                self.last_heartbeat_s = now
                self.link.mav.heartbeat_send(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0,
                                             MAV_STATE_ACTIVE)
            try:
                msg = self.link.recv_match(blocking=True, timeout=min(0.1, deadline - now))
            except (OSError, ValueError):  # a TCP peer that went away, a serial device unplugged
                raise ProbeError(f"the link {self.url} closed") from None
            if msg is not None and msg.get_type() != "BAD_DATA":
                self._take(msg)

    def _take(self, msg) -> None:
        ids = (msg.get_srcSystem(), msg.get_srcComponent())
        kind = msg.get_type()
        if self.target is None:
            if kind == "HEARTBEAT":
                self._first_heartbeat(msg, ids)
            return
        if ids != self.target:
            return
        if self.counting:
            self.counts[kind] += 1
        s = self.state
        s["mavlink2"] = msg.get_msgbuf()[0] == 0xFD
        s["signed" if getattr(msg, "_signed", False) else "unsigned"] += 1
        if kind == "PARAM_VALUE":
            self._param(msg)
        elif kind == "GPS_RAW_INT":
            s["gps_fix_type"] = msg.fix_type
        elif kind == "GPS_GLOBAL_ORIGIN":
            s["origin_known"] = True
        elif kind == "HOME_POSITION":
            s["home_known"] = True
        elif kind == "SYS_STATUS":
            s["sensors_present"], s["sensors_health"] = (msg.onboard_control_sensors_present,
                                                         msg.onboard_control_sensors_health)
        elif kind == "STATUSTEXT":
            s["texts"].append(msg.text)
        elif kind == "DISTANCE_SENSOR":
            s["distance_sensors"][msg.id] = msg.orientation
        elif kind == "OBSTACLE_DISTANCE":
            s["obstacle_distance"] = True
        elif kind == "MISSION_COUNT" and msg.mission_type == MISSION_TYPE_FENCE:
            s["fence_items"] = msg.count
        elif kind == "GLOBAL_POSITION_INT" and (msg.lat or msg.lon):
            s["position"] = (msg.lat * 1e-7, msg.lon * 1e-7)
        elif kind == "AUTOPILOT_VERSION":
            self.version = msg.flight_sw_version

    def _first_heartbeat(self, msg, ids: tuple[int, int]) -> None:
        autopilot = AUTOPILOTS.get(msg.autopilot)
        if autopilot is None or ids[1] != AUTOPILOT_COMPONENT:
            self.strangers[ids] = f"MAV_TYPE {msg.type}, autopilot {msg.autopilot}"
            return
        self.target, self.autopilot, self.vehicle_type = ids, autopilot, msg.type
        self.link.mav.srcSystem = ids[0]  # a companion shares its vehicle's system id, as the daemon does

    def _param(self, msg) -> None:
        self.last_param_s = time.monotonic()
        if msg.param_index >= msg.param_count:  # PX4's _HASH_CHECK, outside the list
            return
        self.param_count = msg.param_count
        self.params[msg.param_index] = (msg.param_id, decode_param(self.autopilot, msg.param_value, msg.param_type))

    def _result(self, window_s: float) -> Probe:
        s = self.state
        signing = self.link.mav.signing
        if self.keyed:  # frames with a wrong signature were let through, and counted as unsigned too
            signed, bad, unsigned = signing.goodsig_count, signing.badsig_count, signing.unsigned_count - signing.badsig_count
        else:
            signed, bad, unsigned = s["signed"], 0, s["unsigned"]
        observation = Observation(
            autopilot=self.autopilot, vehicle_type=self.vehicle_type,
            params={name: value for name, value in self.params.values()}, mavlink2=bool(s["mavlink2"]),
            asked_hz=dict(self.streams_hz), rates_hz={k: n / window_s for k, n in self.counts.items()},
            signed_frames=signed, unsigned_frames=unsigned, badly_signed_frames=bad,
            gps_fix_type=s.get("gps_fix_type"), origin_known=s.get("origin_known", False),
            home_known=s.get("home_known", False), sensors_present=s.get("sensors_present"),
            sensors_health=s.get("sensors_health"), texts=tuple(s["texts"]),
            distance_sensors=dict(s["distance_sensors"]), obstacle_distance=s.get("obstacle_distance", False),
            fence_items=s.get("fence_items"), position=s.get("position"))
        return Probe(observation, self.target[0], len(self.params), self.param_count or 0,
                     firmware_text(self.version), time.monotonic() - self.start_s, self._missing())


def firmware_text(flight_sw_version: int | None) -> str | None:
    """AUTOPILOT_VERSION's flight_sw_version as major.minor.patch (both autopilots pack it the same way)."""
    if not flight_sw_version:
        return None
    major, minor, patch = flight_sw_version >> 24 & 0xFF, flight_sw_version >> 16 & 0xFF, flight_sw_version >> 8 & 0xFF
    return f"{major}.{minor}.{patch}"
