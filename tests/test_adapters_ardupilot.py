import math

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion.adapters import LinkNote
from companion.adapters.ardupilot import (AVOIDANCE_PARAMS, FAILSAFE_PARAMS, GUIDED, HOLD, MASK_POSITION_ONLY, MASK_SPEED_TURN_RATE,
                                          MASK_TURN_RATE_ONLY, MASK_VELOCITY_ONLY, SERVO_FUNCTION_PARAMS,
                                          STEERING_SETTLE_S, STREAMS_US, ArduPilotCodec)
from companion.avoidance import Drive, Heading, StatusText, TurnOnSpot
from companion.patrol import (Arm, DistanceSensor, Heartbeat, NavStatus, Position, PositionTarget, Rebooted,
                              RequestControl, RequestHold, SpeedLimit, SteeringReport)
from geo.enu import GeoPoint, LocalFrame

ORIGIN = GeoPoint(44.4268, 26.1025, 80.0)
FRAME = LocalFrame(ORIGIN)


class Autopilot:
    """The autopilot's side of the wire: packs what ArduPilot would send, parses what the codec sends."""

    def __init__(self, sysid=1):
        self.mav = mavlink2.MAVLink(file=None, srcSystem=sysid, srcComponent=1)
        self.rx = mavlink2.MAVLink(file=None, srcSystem=250, srcComponent=1)

    def heartbeat(self, custom_mode=0, armed=False, autopilot=mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA,
                  mav_type=mavlink2.MAV_TYPE_GROUND_ROVER):
        base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        return self.mav.heartbeat_encode(mav_type, autopilot, base, custom_mode, 4).pack(self.mav)

    def pack(self, msg):
        return msg.pack(self.mav)

    def parse(self, data):
        return self.rx.parse_buffer(data) or []


def found():
    codec, ap = ArduPilotCodec(FRAME), Autopilot()
    codec.receive(ap.heartbeat(), 0.0)
    codec.take_output()
    return codec, ap


def test_first_autopilot_heartbeat_targets_it_and_requests_streams():
    codec, ap = ArduPilotCodec(FRAME), Autopilot(sysid=7)
    events = codec.receive(ap.heartbeat(custom_mode=GUIDED, armed=True), 1.0)
    assert events == [Heartbeat(1.0, True, "GUIDED", True)]
    sent = ap.parse(codec.take_output())
    commands = [m for m in sent if m.get_type() == "COMMAND_LONG"]
    intervals = {int(m.param1): m.param2 for m in commands if m.command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL}
    assert intervals == {k: v for k, v in STREAMS_US.items()}
    # The failsafe parameters are read at start, to log what the rover does if the daemon dies; the servo
    # functions, to tell a skid-steer rover from a car.
    read = [m.param_id for m in sent if m.get_type() == "PARAM_REQUEST_READ"]
    startup = set(FAILSAFE_PARAMS) | set(AVOIDANCE_PARAMS)
    assert startup <= set(read) and set(read) - startup <= set(SERVO_FUNCTION_PARAMS)
    assert all(m.target_system == 7 and m.target_component == 1 for m in sent)
    assert all(m.get_srcComponent() == 191 and m.get_srcSystem() == 7 for m in sent)


def test_ground_stations_and_other_companions_are_not_the_autopilot():
    codec, ap = ArduPilotCodec(FRAME), Autopilot(sysid=255)
    assert codec.receive(ap.heartbeat(mav_type=mavlink2.MAV_TYPE_GCS, autopilot=mavlink2.MAV_AUTOPILOT_INVALID), 0) == []
    assert codec.target_system is None


def test_own_heartbeat_is_an_onboard_controller_on_component_191():
    codec, ap = found()
    codec.take_output()
    codec.heartbeat()
    (hb,) = ap.parse(codec.take_output())
    assert (hb.type, hb.autopilot, hb.get_srcComponent()) == (
        mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, mavlink2.MAV_AUTOPILOT_INVALID, 191)


def test_position_attitude_fix_origin_and_range_decode():
    codec, ap = found()
    lat, lon, _ = FRAME.to_geodetic(3.0, -4.0)
    codec.receive(ap.pack(mavlink2.MAVLink_attitude_message(1000, 0, 0, math.radians(30), 0, 0, 0.5)), 1.0)
    (pos,) = codec.receive(ap.pack(mavlink2.MAVLink_global_position_int_message(
        1100, round(lat * 1e7), round(lon * 1e7), 80000, 0, 100, 0, 0, 3000)), 1.1)
    assert isinstance(pos, Position)
    assert (pos.east_m, pos.north_m) == (pytest.approx(3.0, abs=0.02), pytest.approx(-4.0, abs=0.02))
    assert pos.yaw_rad == pytest.approx(math.radians(60))  # 30 deg east of north = 60 deg from east
    assert pos.speed_m_s == pytest.approx(1.0)
    assert codec.receive(ap.pack(mavlink2.MAVLink_gps_raw_int_message(0, 3, 0, 0, 0, 0, 0, 0, 0, 10)), 1.2) == [
        NavStatus(1.2, True, False)]
    assert codec.receive(ap.pack(mavlink2.MAVLink_gps_global_origin_message(0, 0, 0)), 1.3) == [
        NavStatus(1.3, True, True)]
    (ds,) = codec.receive(ap.pack(mavlink2.MAVLink_distance_sensor_message(
        1200, 20, 1000, 150, 0, 11, 1, 0, 0, 0, [0, 0, 0, 0], 0)), 1.4)
    # Measured from where the rover was at the range's stamp: the position carried 0.1 s north at 1 m/s, the
    # yaw 0.2 s at 0.5 rad/s clockwise.
    at = ds.measured_from
    assert ds == DistanceSensor(1.4, 11, 1, 150, 20, 1000, 0.0, at)
    assert (at.east_m, at.north_m) == (pytest.approx(3.0, abs=0.02), pytest.approx(-3.9, abs=0.02))
    assert at.yaw_rad == pytest.approx(math.radians(60) - 0.1)


def test_no_position_until_the_ekf_has_one():
    codec, ap = found()
    assert codec.receive(ap.pack(mavlink2.MAVLink_global_position_int_message(0, 0, 0, 0, 0, 0, 0, 0, 0)), 0) == []


def test_messages_from_other_systems_are_ignored():
    codec, _ = found()
    other = Autopilot(sysid=9)
    assert codec.receive(other.pack(mavlink2.MAVLink_gps_raw_int_message(0, 3, 0, 0, 0, 0, 0, 0, 0, 10)), 0) == []


def test_reboot_is_seen_from_time_boot_ms_and_streams_are_asked_again():
    codec, ap = found()
    codec.receive(ap.pack(mavlink2.MAVLink_attitude_message(600_000, 0, 0, 0, 0, 0, 0)), 1.0)
    codec.take_output()
    # Both streams come back on a new boot and stay there for a second: that is a reboot.
    events = []
    for k in range(12):
        t_s, boot_ms = 4.0 + 0.1 * k, 1_500 + 100 * k
        events += codec.receive(ap.pack(mavlink2.MAVLink_attitude_message(boot_ms, 0, 0, 0, 0, 0, 0)), t_s)
        events += codec.receive(ap.pack(mavlink2.MAVLink_global_position_int_message(
            boot_ms, 0, 0, 0, 0, 0, 0, 0, 65535)), t_s)
    assert [e for e in events if isinstance(e, Rebooted)] == [Rebooted(5.0)]
    assert any(isinstance(e, LinkNote) and e.kind == "reboot" for e in events)
    assert sum(m.command == mavlink2.MAV_CMD_SET_MESSAGE_INTERVAL for m in ap.parse(codec.take_output())) == len(STREAMS_US)


def test_streams_are_asked_again_when_position_stops_but_heartbeats_go_on():
    codec, ap = found()
    codec.receive(ap.heartbeat(), 1.0)
    assert codec.take_output() == b""
    codec.receive(ap.heartbeat(), 4.0)
    assert len(ap.parse(codec.take_output())) == len(STREAMS_US)


def target(codec, ap, intent):
    codec.execute(intent, 1234)
    (msg,) = ap.parse(codec.take_output())
    return msg


def test_position_target_is_position_only_with_every_acceleration_bit_ignored():
    codec, ap = found()
    msg = target(codec, ap, PositionTarget(3.0, -4.0, 1.0, 0.5, 0.2))
    assert msg.get_type() == "SET_POSITION_TARGET_GLOBAL_INT"
    assert msg.type_mask == MASK_POSITION_ONLY == 0x0DFC
    assert msg.type_mask & 0x1C0 == 0x1C0
    assert msg.coordinate_frame == mavlink2.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    e, n, _ = FRAME.to_enu(msg.lat_int * 1e-7, msg.lon_int * 1e-7)
    assert (e, n) == (pytest.approx(3.0, abs=0.02), pytest.approx(-4.0, abs=0.02))
    assert (msg.vx, msg.vy) == (pytest.approx(0.5), pytest.approx(1.0))  # NED: north, east
    assert msg.time_boot_ms == 1234


def test_turn_left_on_the_spot_is_a_negative_ned_yaw_rate_with_position_and_velocity_ignored():
    codec, ap = found()
    msg = target(codec, ap, TurnOnSpot(0.5))
    assert msg.type_mask == MASK_TURN_RATE_ONLY
    assert msg.type_mask & 0x7 and msg.type_mask & 0x38 == 0x38 and msg.type_mask & 0x1C0 == 0x1C0
    assert not msg.type_mask & 0x800
    assert msg.yaw_rate == pytest.approx(-0.5)


def test_heading_target_is_a_velocity_with_position_yaw_and_yaw_rate_ignored():
    codec, ap = found()
    msg = target(codec, ap, Heading(math.pi / 2, 1.0))  # ENU north
    assert msg.type_mask == MASK_VELOCITY_ONLY
    assert not msg.type_mask & 0x18 and msg.type_mask & 0x1C0 == 0x1C0
    assert (msg.vx, msg.vy) == (pytest.approx(1.0), pytest.approx(0.0, abs=1e-6))


@pytest.mark.parametrize("intent, command, param2", [
    (RequestControl(), mavlink2.MAV_CMD_DO_SET_MODE, GUIDED),
    (RequestHold(), mavlink2.MAV_CMD_DO_SET_MODE, HOLD),
    (Arm(), mavlink2.MAV_CMD_COMPONENT_ARM_DISARM, 0),
])
def test_commands(intent, command, param2):
    codec, ap = found()
    msg = target(codec, ap, intent)
    assert msg.command == command
    if command == mavlink2.MAV_CMD_DO_SET_MODE:
        assert msg.param1 == mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED and msg.param2 == param2
    else:
        assert msg.param1 == 1


def test_a_speed_limit_is_do_change_speed_of_ground_speed_leaving_the_throttle():
    codec, ap = found()
    msg = target(codec, ap, SpeedLimit(1.25))
    assert msg.command == mavlink2.MAV_CMD_DO_CHANGE_SPEED
    assert (msg.param1, msg.param2, msg.param3) == (1, 1.25, -1)


def test_nothing_is_sent_before_an_autopilot_is_known():
    codec = ArduPilotCodec(FRAME)
    codec.execute(PositionTarget(0, 0, 0, 0, 0))
    assert codec.take_output() == b""


def _servo(ap, name, value, index=0):
    return ap.pack(mavlink2.MAVLink_param_value_message(name.encode(), value, mavlink2.MAV_PARAM_TYPE_INT16, 100, index))


def _failsafe_notes(events):
    return [e.detail for e in events if isinstance(e, LinkNote) and e.kind == "failsafe"]


def test_failsafe_line_says_what_rover_does_once_its_failsafe_parameters_are_read():
    """Rover SITL (2025-07) has FS_GCS_ENABLE 0, FS_GCS_TIMEOUT 5, FS_ACTION 2 (Hold), FS_TIMEOUT 1.5 and no
    GUID_TIMEOUT: the line comes once all four are heard, and only once."""
    codec, ap = found()
    values = {"FS_GCS_ENABLE": 0, "FS_GCS_TIMEOUT": 5.0, "FS_ACTION": 2, "FS_TIMEOUT": 1.5}
    events = []
    for i, (name, value) in enumerate(values.items()):
        assert _failsafe_notes(events) == []
        events += codec.receive(_servo(ap, name, value, i), 0.5 + i * 0.1)
    (note,) = _failsafe_notes(events)
    assert "stop after 3 s" in note and "FS_GCS_ENABLE = 0 (off" in note and "FS_ACTION = 2 (Hold)" in note
    assert "FS_TIMEOUT = 1.5 s" in note and "GUID_TIMEOUT" not in note
    assert _failsafe_notes(codec.receive(_servo(ap, "FS_ACTION", 1), 1.0)) == []


def test_failsafe_line_names_what_the_firmware_did_not_report():
    codec, ap = found()
    events = codec.receive(_servo(ap, "FS_ACTION", 1), 0.5)
    for k in range(1, 5):  # the others never answer: asked again, then the line says what was heard
        events += codec.receive(ap.heartbeat(), 0.5 + k * STEERING_SETTLE_S / 4)
    (note,) = _failsafe_notes(events)
    assert "FS_ACTION = 1 (RTL)" in note and "not reported: FS_GCS_ENABLE, FS_GCS_TIMEOUT, FS_TIMEOUT" in note


@pytest.mark.parametrize("enable, sensor, warned", [(3, 5, True), (1, 5, False), (3, 0, False), (0, 10, False)])
def test_the_autopilots_own_proximity_avoidance_is_warned_of(enable, sensor, warned):
    """Rover's AC_Avoid with a proximity sensor (AVOID_ENABLE's bit 2, the firmware default 3) backs the rover
    away within AVOID_MARGIN and overrides the daemon's turns: one warning naming the value to set."""
    codec, ap = found()
    events = codec.receive(_servo(ap, "AVOID_ENABLE", enable), 0.5) + codec.receive(_servo(ap, "PRX1_TYPE", sensor), 0.6)
    events += codec.receive(_servo(ap, "PRX1_TYPE", sensor), 0.7)  # a repeated answer says nothing more
    notes = [e.detail for e in events if isinstance(e, LinkNote) and e.kind == "autopilot_avoidance"]
    assert len(notes) == (1 if warned else 0)
    if warned:
        assert f"set AVOID_ENABLE = {enable & ~2}" in notes[0] and "AVOID_MARGIN" in notes[0]


def test_steering_is_read_from_the_servo_functions_skid_when_throttle_left_or_right_is_assigned():
    codec, ap = ArduPilotCodec(FRAME), Autopilot()
    codec.receive(ap.heartbeat(), 0.0)
    asked = [m.param_id for m in ap.parse(codec.take_output()) if m.get_type() == "PARAM_REQUEST_READ"]
    assert [p for p in asked if p not in FAILSAFE_PARAMS + AVOIDANCE_PARAMS] == list(SERVO_FUNCTION_PARAMS)
    assert codec.receive(_servo(ap, "SERVO1_FUNCTION", 26), 0.5) == []  # steering servo: not decided yet
    events = codec.receive(_servo(ap, "SERVO3_FUNCTION", 74), 0.6)
    assert events == [SteeringReport(0.6, "skid", "SERVO3_FUNCTION=74")]


def test_steering_is_ackermann_once_the_outputs_heard_have_no_throttle_left_or_right():
    codec, ap = ArduPilotCodec(FRAME), Autopilot()
    codec.receive(ap.heartbeat(), 0.0)
    codec.receive(_servo(ap, "SERVO1_FUNCTION", 26) + _servo(ap, "SERVO3_FUNCTION", 70), 0.5)
    codec.take_output()
    # Unanswered outputs (a board with fewer) are asked again; after the settle time the answers decide.
    events = codec.receive(ap.heartbeat(), 0.5 + STEERING_SETTLE_S)
    assert [e for e in events if isinstance(e, SteeringReport)][0].steering == "ackermann"


def test_drive_is_speed_and_turn_rate_reversing_by_the_sign_of_vx():
    codec, ap = found()
    codec.receive(_servo(ap, "SERVO1_FUNCTION", 73), 0.5)  # skid: the turn rate goes as asked
    codec.execute(Drive(-0.3, 0.2))
    (msg,) = ap.parse(codec.take_output())
    assert msg.type_mask == MASK_SPEED_TURN_RATE
    assert msg.vx == pytest.approx(-0.3) and msg.vy == 0.0
    assert msg.yaw_rate == pytest.approx(-0.2)  # NED: a left (ENU positive) turn is negative


@pytest.mark.parametrize("speed, rate, sent", [(0.4, 0.4 / 1.5, 1.0 / 1.5), (-0.2, 0.2 / 1.5, 1.0 / 1.5),
                                               (1.0, 1.0 / 1.5, 1.0 / 1.5), (2.0, 2.0 / 1.5, 2.0 / 1.5)])
def test_a_cars_slow_turn_is_asked_as_the_same_circle_at_cruise(speed, rate, sent):
    """Rover's turn-rate feed-forward gives the lock a rate needs at about 1 m/s; slower, the same circle is
    asked as the rate it has at 1 m/s, so that the wheels turn as far as the circle needs."""
    codec, ap = found()
    codec.execute(Drive(speed, rate))
    (msg,) = ap.parse(codec.take_output())
    assert msg.yaw_rate == pytest.approx(-sent)


def test_status_text_goes_to_the_ground_station():
    codec, ap = found()
    codec.execute(StatusText(4, "chaos-patrol: boxed in"))
    (msg,) = ap.parse(codec.take_output())
    assert msg.get_type() == "STATUSTEXT" and msg.severity == 4 and msg.text == "chaos-patrol: boxed in"
