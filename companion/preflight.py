"""What the autopilot still needs before a patrol: its parameters, state and streams in, findings out.

Sans-IO: `chaos-patrol doctor` (companion.runtime.autopilot_probe) reads an `Observation` off the link and
`findings(observation, mission)` judges it, one rule per concern. A finding names what to set, the value and
why; it blocks when the patrol cannot run as the mission says (the daemon would wait for ever, drive blind,
or be unable to steer or stop), and is advice when the patrol runs but a safer setting exists.

Parameter names, values and meanings are ArduPilot Rover's (4.7: Rover/Parameters.cpp, AP_MotorsUGV,
AC_Fence, AP_RangeFinder_Params, AP_Proximity, GCS_MAVLink_Parameters.cpp) and PX4's (commander, navigator
geofence_params.yaml, mavlink module.yaml, control_allocator CA_AIRFRAME).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from companion.config import Mission
from companion.patrol import SPEED_LIMIT_FACTOR

ARDUPILOT, PX4 = "ardupilot", "px4"
MAV_TYPE_GROUND_ROVER = 10
FIX_3D = 3  # GPS_FIX_TYPE_3D_FIX: the daemon waits for at least this
PREARM_CHECK = 0x10000000  # MAV_SYS_STATUS_PREARM_CHECK
SENSOR_PROXIMITY = 0x4000000  # MAV_SYS_STATUS_SENSOR_PROXIMITY
RATE_SHORTFALL = 0.7  # a stream below this share of the rate asked for is not being kept up
FAR_FROM_POIS_M = 1000.0
PREARM_TEXTS = ("PreArm:", "Arm:", "Preflight Fail")  # ArduPilot's and PX4's prearm STATUSTEXT prefixes
FORWARD_ORIENTATIONS = range(0, 8)  # MAV_SENSOR_ROTATION_NONE .. YAW_315: pointing along the ground
PROXIMITY_IDS = range(10, 18)  # ArduPilot sends proximity sectors as DISTANCE_SENSOR ids 10-17

# ArduPilot: the stream group (MAVn_<group>, SRn_<group> before 4.7) that carries each message the daemon reads.
AP_STREAM_GROUPS = {"GLOBAL_POSITION_INT": "POSITION", "ATTITUDE": "EXTRA1", "GPS_RAW_INT": "EXT_STAT",
                    "DISTANCE_SENSOR": "EXTRA3"}
AP_RANGEFINDERS = tuple(f"RNGFND{n}" for n in (*range(1, 10), "A"))
AP_PROXIMITY = tuple(f"PRX{n}" for n in range(1, 5))
AP_SERIAL_MAVLINK1, AP_SERIAL_MAVLINK2 = 1, 2
AP_STEERING, AP_THROTTLE, AP_THROTTLE_LEFT, AP_THROTTLE_RIGHT = 26, 70, 73, 74  # SERVOn_FUNCTION
AP_OMNI_FRAME_TYPES = (1, 2, 3, 4)  # FRAME_TYPE Omni3, OmniX, OmniPlus, Omni3Mecanum: they turn on the spot
AP_FENCE_HOLD = 2
AP_FENCE_ACTIONS = {0: "Report Only", 1: "RTL or Hold", 2: "Hold", 3: "SmartRTL or RTL or Hold", 4: "SmartRTL or Hold",
                    5: "Terminate", 6: "Loiter or Hold"}
AP_FENCE_CIRCLE, AP_FENCE_POLYGON = 2, 4  # FENCE_TYPE bits for a rover
AP_CRUISE_THROTTLE_SANE = (5.0, 100.0)  # Mode::calc_speed_max ignores CRUISE_THROTTLE outside this

PX4_ONBOARD_MODE = 2  # MAV_n_MODE Onboard
PX4_TELEM2 = 102  # MAV_n_CONFIG TELEM 2, the port a companion is usually wired to
PX4_OBL_STOPS = {5: "Hold", 7: "Disarm"}  # COM_OBL_RC_ACT values that leave the rover where it is
PX4_OBL_ACTIONS = {0: "Position, or its RC-loss action without RC", 1: "Altitude", 2: "Manual", 3: "Return",
                   4: "Land", 5: "Hold", 6: "Terminate", 7: "Disarm"}
PX4_RC_LOSS_ACTIONS = {0: "none", 1: "Hold", 2: "Return", 3: "Land", 5: "Terminate", 6: "Disarm"}
PX4_GF_HOLD = 2
PX4_GF_ACTIONS = {0: "None", 1: "Warning", 2: "Hold mode", 3: "Return mode", 4: "Terminate", 5: "Land mode"}
PX4_AIRFRAMES = {5: "ackermann", 6: "skid"}  # CA_AIRFRAME Rover (Ackermann), Rover (Differential)
OFFBOARD_LOSS_SETPOINTS = 5  # COM_OF_LOSS_T must cover this many setpoint periods
OFFBOARD_LOSS_LONG_S = 5.0


@dataclass(frozen=True)
class Finding:
    blocking: bool
    subject: str  # the parameter to set, or what was observed ("GPS", "prearm", a mission key)
    value: str | None  # what to set it to; None where the finding is a state to wait for or fix by hand
    why: str
    now: str | None = None  # the value it has

    def line(self) -> str:
        head = f"{'BLOCKS' if self.blocking else 'advice'}  {self.subject}"
        if self.value is not None:
            head += f" = {self.value}"
        if self.now is not None:
            head += f" (now {self.now})"
        return f"{head}: {self.why}"


@dataclass(frozen=True)
class Observation:
    """What the link showed of the autopilot over a few seconds."""

    autopilot: str  # ARDUPILOT or PX4, from its HEARTBEAT
    vehicle_type: int  # HEARTBEAT type (MAV_TYPE)
    params: Mapping[str, float]  # decoded values (PX4's integers unpacked from their bytes)
    mavlink2: bool  # its frames on this link are MAVLink 2
    asked_hz: Mapping[str, float] = field(default_factory=dict)  # rates asked for with SET_MESSAGE_INTERVAL
    rates_hz: Mapping[str, float] = field(default_factory=dict)  # rates seen after asking
    signed_frames: int = 0
    unsigned_frames: int = 0
    badly_signed_frames: int = 0  # signed, but not with the mission's key
    gps_fix_type: int | None = None
    origin_known: bool = False  # GPS_GLOBAL_ORIGIN heard
    home_known: bool = False  # HOME_POSITION heard
    sensors_present: int | None = None  # SYS_STATUS bit fields
    sensors_health: int | None = None
    texts: tuple[str, ...] = ()  # STATUSTEXTs heard
    distance_sensors: Mapping[int, int] = field(default_factory=dict)  # DISTANCE_SENSOR id -> orientation
    obstacle_distance: bool = False  # OBSTACLE_DISTANCE heard
    fence_items: int | None = None  # MISSION_COUNT of the fence, None when not answered
    position: tuple[float, float] | None = None  # (lat_deg, lon_deg) from GLOBAL_POSITION_INT


def _int(params: Mapping[str, float], name: str) -> int | None:
    value = params.get(name)
    return None if value is None or not math.isfinite(value) else int(round(value))


def _healthy(o: Observation, bit: int) -> bool:
    return bool(o.sensors_present is not None and o.sensors_present & bit and (o.sensors_health or 0) & bit)


def _num(value: float) -> str:
    return f"{value:g}"


# -- both autopilots ---------------------------------------------------------------------------------------

def autopilot_matches(o: Observation, m: Mission) -> list[Finding]:
    if o.autopilot != m.vehicle.autopilot:
        return [Finding(True, "[vehicle] autopilot", f'"{o.autopilot}"',
                        f"the link's autopilot is {o.autopilot}; the daemon would speak {m.vehicle.autopilot} to it",
                        now=f'"{m.vehicle.autopilot}"')]
    return []


def gps_and_origin(o: Observation, m: Mission) -> list[Finding]:
    out = []
    if o.gps_fix_type is None:
        out.append(Finding(True, "GPS", None, "no GPS_RAW_INT arrived: the daemon waits for a 3-D fix before it "
                                              "patrols"))
    elif o.gps_fix_type < FIX_3D:
        out.append(Finding(True, "GPS", None, f"fix type {o.gps_fix_type}, the daemon waits for a 3-D fix ({FIX_3D} "
                                              f"or better): give the antenna open sky, or wait"))
    origin = o.origin_known or (o.autopilot == PX4 and o.home_known)
    if not origin:
        what = "GPS_GLOBAL_ORIGIN" if o.autopilot == ARDUPILOT else "HOME_POSITION or GPS_GLOBAL_ORIGIN"
        out.append(Finding(True, "EKF origin", None, f"not set (no {what} arrived): the daemon waits for it, as "
                                                     f"position targets are relative to it; it follows a 3-D fix"))
    return out


def streams(o: Observation, m: Mission) -> list[Finding]:
    """Every stream the daemon asks for must arrive at nearly the rate asked."""
    out = []
    for name, asked in o.asked_hz.items():
        if name == "DISTANCE_SENSOR" or name not in _NEEDED_STREAMS:
            continue  # range data is judged with the range sensors
        seen = o.rates_hz.get(name, 0.0)
        if seen < RATE_SHORTFALL * asked:
            out.append(_slow_stream(o, name, asked, seen))
    return out


_NEEDED_STREAMS = ("GLOBAL_POSITION_INT", "ATTITUDE", "GPS_RAW_INT")


def _slow_stream(o: Observation, name: str, asked: float, seen: float) -> Finding:
    why = (f"{name} arrives at {seen:.1f} Hz though the daemon asks for {asked:g} Hz (SET_MESSAGE_INTERVAL); the "
           f"patrol steers by it")
    if o.autopilot == ARDUPILOT:
        prefix = "MAVn_" if any(k.startswith("MAV1_") for k in o.params) else "SRn_"
        return Finding(True, f"{prefix}{AP_STREAM_GROUPS[name]}", _num(asked),
                       why + ": raise it on this link's port (n its MAVLink channel), and its SERIALn_BAUD if the "
                             "link is a slow radio")
    return Finding(True, "MAV_n_MODE", f"{PX4_ONBOARD_MODE} (Onboard)",
                   why + ": set it on this link's instance, with MAV_n_RATE = 0 (half the port's bandwidth)")


def prearm(o: Observation, m: Mission) -> list[Finding]:
    failing = [t for t in o.texts if t.startswith(PREARM_TEXTS)]
    bit_says_failing = (o.sensors_present is not None and o.sensors_present & PREARM_CHECK
                        and not _healthy(o, PREARM_CHECK))
    if not failing and not bit_says_failing:
        return []
    detail = "; ".join(dict.fromkeys(failing)) or "SYS_STATUS reports its pre-arm checks failing"
    return [Finding(True, "prearm", None, f"the autopilot refuses to arm: {detail}")]


def signing(o: Observation, m: Mission) -> list[Finding]:
    keyed = m.vehicle.signing_key is not None
    if keyed and o.badly_signed_frames and not o.signed_frames:
        return [Finding(True, "[vehicle] signing_key_file", None,
                        "the autopilot signs with another key than the mission's: give both the same key")]
    if keyed and o.unsigned_frames and not o.signed_frames:
        return [Finding(True, "signing", "the mission's key",
                        "the mission has a signing key but the autopilot sends unsigned frames: the daemon drops "
                        "them all; key the autopilot (SETUP_SIGNING, e.g. MAVProxy `signing setup`) while disarmed")]
    if not keyed and o.signed_frames:
        return [Finding(True, "[vehicle] signing_key_file", "the autopilot's key",
                        "the autopilot signs its frames and refuses unsigned commands on every link but SERIAL0: "
                        "the daemon needs its key")]
    return []


def near_pois(o: Observation, m: Mission) -> list[Finding]:
    if o.position is None:
        return []
    east, north, _ = m.frame.to_enu(*o.position)
    nearest_m = min(math.hypot(p.east_m - float(east), p.north_m - float(north)) for p in m.pois)
    if nearest_m <= FAR_FROM_POIS_M:
        return []
    return [Finding(False, "rover position", None,
                    f"{nearest_m / 1000:.1f} km from the nearest POI: is this the mission for this place?")]


# -- ArduPilot Rover ---------------------------------------------------------------------------------------

def ap_frame(o: Observation, m: Mission) -> list[Finding]:
    if o.vehicle_type != MAV_TYPE_GROUND_ROVER:
        return [Finding(True, "FRAME_CLASS", "1 (Rover)",
                        f"the autopilot reports MAV_TYPE {o.vehicle_type}, not a ground rover (10): the daemon "
                        f"listens to ground rovers only", now=_opt(o.params.get("FRAME_CLASS")))]
    return []


def ap_link_protocol(o: Observation, m: Mission) -> list[Finding]:
    if o.mavlink2:
        return []
    ports = [k for k in sorted(o.params) if k.startswith("SERIAL") and k.endswith("_PROTOCOL")
             and _int(o.params, k) == AP_SERIAL_MAVLINK1]
    subject = " or ".join(ports) if ports else "SERIALn_PROTOCOL"
    return [Finding(True, subject, f"{AP_SERIAL_MAVLINK2} (MAVLink 2)",
                    "this link carries MAVLink 1: the daemon and signing need MAVLink 2 on the companion's port")]


def ap_speed(o: Observation, m: Mission) -> list[Finding]:
    p = o.params
    cruise, throttle = p.get("CRUISE_SPEED"), p.get("CRUISE_THROTTLE")
    out = []
    if cruise is not None and throttle is not None:
        # Mode::calc_speed_max: SPEED_MAX if set, else the cruise point projected to full throttle.
        low, high = AP_CRUISE_THROTTLE_SANE
        if not low <= throttle <= high:
            top = cruise
        elif p.get("SPEED_MAX", 0.0) > 0:
            top = p["SPEED_MAX"]
        else:
            top = cruise * 100.0 / throttle
        if top < m.speed_m_s:
            out.append(Finding(True, "[mission] speed_m_s", f"at most {_num(top)}",
                               f"the rover's top speed by its calibration (SPEED_MAX, else CRUISE_SPEED "
                               f"{_num(cruise)} m/s at CRUISE_THROTTLE {_num(throttle)} %) is {top:.2f} m/s: lower "
                               f"the mission's speed or calibrate the cruise point", now=_num(m.speed_m_s)))
    wp = p.get("WP_SPEED")
    default = wp if wp is not None and wp > 0 else cruise
    cap = SPEED_LIMIT_FACTOR * m.speed_m_s
    if default is not None and default > cap:
        name = "WP_SPEED" if wp is not None and wp > 0 else "CRUISE_SPEED"
        out.append(Finding(False, "WP_SPEED", _num(round(cap, 2)),
                           f"GUIDED drives at {name} ({_num(default)} m/s) until the patrol's speed cap "
                           f"(DO_CHANGE_SPEED, {cap:g} m/s) arrives and after every mode change",
                           now=_opt(wp)))
    return out


def ap_fence(o: Observation, m: Mission) -> list[Finding]:
    p = o.params
    enable, action, kinds = _int(p, "FENCE_ENABLE"), _int(p, "FENCE_ACTION"), _int(p, "FENCE_TYPE")
    if enable is None:
        return []
    why_fence = "the autopilot's own fence is the last line of defence should the daemon or its link fail"
    out = []
    if enable == 0:
        out.append(Finding(False, "FENCE_ENABLE", "1", why_fence, now="0"))
    if action is not None and action != AP_FENCE_HOLD:
        out.append(Finding(False, "FENCE_ACTION", f"{AP_FENCE_HOLD} (Hold)",
                           "on a breach the rover should stop where it is, not drive off on its own",
                           now=f"{action} ({AP_FENCE_ACTIONS.get(action, 'unknown')})"))
    if enable and kinds is not None:
        if not kinds & (AP_FENCE_CIRCLE | AP_FENCE_POLYGON):
            out.append(Finding(False, "FENCE_TYPE", "6 (circle and polygon)", "no fence kind a rover uses is on",
                               now=str(kinds)))
        elif kinds & AP_FENCE_POLYGON and not kinds & AP_FENCE_CIRCLE and o.fence_items == 0:
            out.append(Finding(False, "fence polygon", None, "FENCE_TYPE has the polygon on, but no fence points "
                                                            "are uploaded: upload the mission's [fence] with a "
                                                            "ground station"))
    return out


def ap_range_sensors(o: Observation, m: Mission) -> list[Finding]:
    p = o.params
    rangefinders = [r for r in AP_RANGEFINDERS if _int(p, f"{r}_TYPE") not in (None, 0)]
    proximity = [x for x in AP_PROXIMITY if _int(p, f"{x}_TYPE") not in (None, 0)]
    heard_rangefinders = any(i not in PROXIMITY_IDS for i in o.distance_sensors)
    # A sector is sent only once it has seen something (GCS_Common.cpp), so a lidar in open ground is heard by
    # its SYS_STATUS health bit, set while its driver gets data.
    heard_proximity = any(i in PROXIMITY_IDS for i in o.distance_sensors) or _healthy(o, SENSOR_PROXIMITY)
    if not m.obstacles.given:
        if heard_rangefinders or heard_proximity:
            return [Finding(False, "[obstacles]", "a section",
                            "the rover reports range data, but the mission has no [obstacles]: the patrol drives "
                            "blind to it")]
        return []
    if not rangefinders and not proximity:
        return [Finding(True, "RNGFND1_TYPE", "the rangefinder's driver (e.g. 20 Benewake serial, 100 SITL)",
                        "the mission has [obstacles] but no rangefinder (RNGFNDn_TYPE) or proximity sensor "
                        "(PRXn_TYPE, e.g. PRX1_TYPE = 5 for an RPLidar A2) is configured; reboot after setting it",
                        now="0")]
    out = []
    forward = [r for r in rangefinders if _int(p, f"{r}_ORIENT") in FORWARD_ORIENTATIONS]
    if rangefinders and not forward and not proximity:
        first = rangefinders[0]
        out.append(Finding(True, f"{first}_ORIENT", "0 (forward)",
                           "no rangefinder points along the ground (RNGFNDn_ORIENT 0-7): the patrol sees nothing ahead",
                           now=_opt(p.get(f"{first}_ORIENT"))))
    if rangefinders and not heard_rangefinders:
        out.append(Finding(True, "DISTANCE_SENSOR", None,
                           f"{_types(p, rangefinders)} configured, but "
                           f"no rangefinder reading arrived: check its wiring and SERIALn_PROTOCOL (9 Rangefinder), "
                           f"and reboot after setting RNGFNDn_TYPE"))
    if proximity and not heard_proximity:
        out.append(Finding(True, "DISTANCE_SENSOR", None,
                           f"{_types(p, proximity)} configured, but no "
                           f"proximity sector (DISTANCE_SENSOR ids 10-17) arrived: check its wiring and "
                           f"SERIALn_PROTOCOL (11 Lidar360), and reboot after setting PRXn_TYPE"))
    return out


AP_AVOID_USE_PROXIMITY = 2  # AVOID_ENABLE's bit for proximity sensors (AC_Avoid.h); the firmware default is 3


def ap_own_avoidance(o: Observation, m: Mission) -> list[Finding]:
    """Rover's simple avoidance against a proximity sensor changes every GUIDED speed demand: it backs the rover
    away from anything within AVOID_MARGIN and stops it short of what lies ahead (AC_Avoid.cpp), so that the
    daemon's turns never finish (measured on SITL's lidar: 90 s shuttling on one heading, docs/real-autopilots.md)."""
    p = o.params
    enable = _int(p, "AVOID_ENABLE")
    proximity = [x for x in AP_PROXIMITY if _int(p, f"{x}_TYPE") not in (None, 0)]
    if enable is None or not enable & AP_AVOID_USE_PROXIMITY or not proximity:
        return []
    return [Finding(True, "AVOID_ENABLE", f"{enable & ~AP_AVOID_USE_PROXIMITY} (without its proximity bit)",
                    f"with {_types(p, proximity)} Rover's own avoidance backs the rover away from anything within "
                    f"AVOID_MARGIN and stops it short of what lies ahead, overriding the daemon's turns round "
                    f"obstacles", now=str(enable))]


def _types(params: Mapping[str, float], prefixes: list[str]) -> str:
    return ", ".join(f"{x}_TYPE = {_int(params, x + '_TYPE')}" for x in prefixes)


def ap_steering(o: Observation, m: Mission) -> list[Finding]:
    p = o.params
    functions = {k: _int(p, k) for k in p if k.startswith("SERVO") and k.endswith("_FUNCTION")}
    if not functions:
        return []
    assigned = set(functions.values())
    omni = _int(p, "FRAME_TYPE") in AP_OMNI_FRAME_TYPES
    left, right = AP_THROTTLE_LEFT in assigned, AP_THROTTLE_RIGHT in assigned
    skid = (left and right) or omni
    car = not skid and AP_STEERING in assigned and AP_THROTTLE in assigned
    if not skid and not car:
        if left != right:
            missing = AP_THROTTLE_RIGHT if left else AP_THROTTLE_LEFT
            return [Finding(True, "SERVOn_FUNCTION", f"{missing} (Throttle{'Right' if left else 'Left'}) on the "
                                                     f"other track's output",
                            "only one of ThrottleLeft (73) and ThrottleRight (74) is assigned: Rover is skid-steered "
                            "with both only, and no GroundSteering (26) and Throttle (70) make it a car")]
        return [Finding(True, "SERVOn_FUNCTION", "26 (GroundSteering) and 70 (Throttle), or 73 and 74 (skid)",
                        "no output steers the rover")]
    found = "skid" if skid else "ackermann"
    wanted = m.vehicle.steering
    if wanted == "skid" and found == "ackermann":
        return [Finding(True, "[vehicle] steering", '"ackermann" or "auto"',
                        "the autopilot drives a car (SERVOn_FUNCTION 26, no 73/74): it cannot turn on the spot as a "
                        "skid-steer patrol asks", now='"skid"')]
    if wanted == "ackermann" and found == "skid":
        return [Finding(False, "[vehicle] steering", '"auto"',
                        "the autopilot drives skid steering (73 and 74): a car's patrol never turns on the spot",
                        now='"ackermann"')]
    return []


def ap_arming(o: Observation, m: Mission) -> list[Finding]:
    check = _int(o.params, "ARMING_CHECK")
    if check == 0:
        return [Finding(False, "ARMING_CHECK", "1 (all)", "the pre-arm checks are off: a rover without GPS or with "
                                                         "a failed sensor would arm and be driven", now="0")]
    return []


# -- PX4 ---------------------------------------------------------------------------------------------------

def px4_link(o: Observation, m: Mission) -> list[Finding]:
    out = []
    if not o.mavlink2:
        out.append(Finding(True, "MAV_PROTO_VER", "2 (always MAVLink 2)", "this link carries MAVLink 1",
                           now=_opt(o.params.get("MAV_PROTO_VER"))))
    instances = [n for n in range(3) if f"MAV_{n}_CONFIG" in o.params]
    enabled = [n for n in instances if _int(o.params, f"MAV_{n}_CONFIG") != 0]
    if instances and not any(_int(o.params, f"MAV_{n}_MODE") == PX4_ONBOARD_MODE for n in enabled):
        spare = next((n for n in instances if n not in enabled), instances[-1])
        out.append(Finding(False, f"MAV_{spare}_CONFIG", f"{PX4_TELEM2} (TELEM 2) with MAV_{spare}_MODE = "
                                                         f"{PX4_ONBOARD_MODE} (Onboard)",
                           "no MAVLink instance is in Onboard mode, the one that streams at a companion's rates: "
                           "wire the companion to a port of its own (reboot after setting)"))
    return out


def px4_offboard_loss(o: Observation, m: Mission) -> list[Finding]:
    p = o.params
    out = []
    loss_s = p.get("COM_OF_LOSS_T")
    shortest_s = OFFBOARD_LOSS_SETPOINTS / m.vehicle.setpoint_rate_hz
    if loss_s is not None and loss_s < shortest_s:
        out.append(Finding(True, "COM_OF_LOSS_T", "1.0",
                           f"Offboard is left after {_num(loss_s)} s without a setpoint, under "
                           f"{OFFBOARD_LOSS_SETPOINTS} of the daemon's setpoint periods: one late tick ends the patrol",
                           now=_num(loss_s)))
    elif loss_s is not None and loss_s > OFFBOARD_LOSS_LONG_S:
        out.append(Finding(False, "COM_OF_LOSS_T", "1.0",
                           f"should the daemon stop, the rover follows its last setpoint for {_num(loss_s)} s",
                           now=_num(loss_s)))
    action = _int(p, "COM_OBL_RC_ACT")
    if action is not None and action not in PX4_OBL_STOPS:
        what = PX4_OBL_ACTIONS.get(action, "an unknown action")
        rc_loss = _int(p, "NAV_RCL_ACT")
        if action == 0 and rc_loss is not None:
            what += f" (NAV_RCL_ACT {rc_loss}: {PX4_RC_LOSS_ACTIONS.get(rc_loss, 'unknown')})"
        out.append(Finding(True, "COM_OBL_RC_ACT", "5 (Hold)",
                           f"when the daemon's setpoints stop PX4 switches to {what}; only Hold or Disarm leave the "
                           f"rover where it is instead of driving it off on its own", now=str(action)))
    return out


def px4_geofence(o: Observation, m: Mission) -> list[Finding]:
    p = o.params
    action = _int(p, "GF_ACTION")
    out = []
    if action is not None and action != PX4_GF_HOLD:
        out.append(Finding(False, "GF_ACTION", f"{PX4_GF_HOLD} (Hold mode)",
                           "the autopilot's own geofence is the last line of defence: on a breach the rover should "
                           "stop where it is", now=f"{action} ({PX4_GF_ACTIONS.get(action, 'unknown')})"))
    if o.fence_items == 0 and not p.get("GF_MAX_HOR_DIST", 0.0) > 0:
        out.append(Finding(False, "geofence", None,
                           "none is uploaded and GF_MAX_HOR_DIST is 0: upload the mission's [fence] with a ground "
                           "station, or set GF_MAX_HOR_DIST to the patrol area's reach from home"))
    return out


def px4_distance_sensor(o: Observation, m: Mission) -> list[Finding]:
    forward = [i for i, rot in o.distance_sensors.items() if rot in FORWARD_ORIENTATIONS]
    if not m.obstacles.given:
        if forward or o.obstacle_distance:
            return [Finding(False, "[obstacles]", "a section",
                            "the rover reports range data, but the mission has no [obstacles]: the patrol drives "
                            "blind to it")]
        return []
    if forward or o.obstacle_distance:
        return []
    seen = ", ".join(f"id {i} orientation {rot}" for i, rot in sorted(o.distance_sensors.items()))
    return [Finding(True, "distance sensor", "one facing forward (its driver's SENS_EN_* or *_CFG parameter)",
                    "the mission has [obstacles] but no DISTANCE_SENSOR along the ground (orientation 0-7) or "
                    f"OBSTACLE_DISTANCE arrived{f' (only {seen})' if seen else ''}")]


def px4_steering(o: Observation, m: Mission) -> list[Finding]:
    airframe = _int(o.params, "CA_AIRFRAME")
    if airframe is None:
        return []
    found = PX4_AIRFRAMES.get(airframe)
    if found is None:
        return [Finding(True, "CA_AIRFRAME", "5 (Rover Ackermann) or 6 (Rover Differential)",
                        "the control allocation is not a rover's: the daemon drives PX4 rovers only",
                        now=str(airframe))]
    wanted = m.vehicle.steering
    if wanted == "skid" and found == "ackermann":
        return [Finding(True, "[vehicle] steering", '"ackermann" or "auto"',
                        "PX4 drives an Ackermann rover (CA_AIRFRAME 5): it cannot turn on the spot as a skid-steer "
                        "patrol asks", now='"skid"')]
    if wanted == "ackermann" and found == "skid":
        return [Finding(False, "[vehicle] steering", '"auto"',
                        "PX4 drives a differential rover (CA_AIRFRAME 6): a car's patrol never turns on the spot",
                        now='"ackermann"')]
    return []


def _opt(value: float | None) -> str | None:
    return None if value is None else _num(value)


Rule = Callable[[Observation, Mission], list[Finding]]
COMMON_RULES: tuple[Rule, ...] = (autopilot_matches, gps_and_origin, streams, prearm, signing, near_pois)
RULES: dict[str, tuple[Rule, ...]] = {
    ARDUPILOT: (ap_frame, ap_link_protocol, *COMMON_RULES, ap_speed, ap_fence, ap_range_sensors, ap_own_avoidance,
                ap_steering, ap_arming),
    PX4: (px4_link, *COMMON_RULES, px4_offboard_loss, px4_geofence, px4_distance_sensor, px4_steering),
}


def findings(observation: Observation, mission: Mission) -> list[Finding]:
    """Every finding, blocking ones first, each group in the order of the rules."""
    found = [f for rule in RULES[observation.autopilot] for f in rule(observation, mission)]
    return sorted(found, key=lambda f: not f.blocking)
