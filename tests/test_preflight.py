"""companion.preflight rule by rule: a ready autopilot gives no blocking finding, and each way of breaking one
rule gives that rule's finding, naming the parameter and the value to set."""

import dataclasses

import pytest

from companion import preflight
from companion.preflight import Finding, Observation, findings
from tests.helpers import two_poi_mission

OBSTACLES = {"obstacles": {"trigger_distance_m": 2.0}}
AP_READY = {
    "SERIAL0_PROTOCOL": 2, "SERIAL1_PROTOCOL": 2, "MAV1_POSITION": 1, "CRUISE_SPEED": 2.0, "CRUISE_THROTTLE": 50,
    "SPEED_MAX": 0, "WP_SPEED": 1.25, "FENCE_ENABLE": 1, "FENCE_ACTION": 2, "FENCE_TYPE": 6, "RNGFND1_TYPE": 20,
    "RNGFND1_ORIENT": 0, "PRX1_TYPE": 0, "SERVO1_FUNCTION": 26, "SERVO3_FUNCTION": 70, "SERVO2_FUNCTION": 0,
    "FRAME_TYPE": 0, "ARMING_CHECK": 1, "AVOID_ENABLE": 3,
}
PX4_READY = {"COM_OF_LOSS_T": 1.0, "COM_OBL_RC_ACT": 5, "NAV_RCL_ACT": 2, "GF_ACTION": 2, "GF_MAX_HOR_DIST": 0,
             "CA_AIRFRAME": 5, "MAV_PROTO_VER": 2}
ASKED = {"GLOBAL_POSITION_INT": 10.0, "ATTITUDE": 10.0, "GPS_RAW_INT": 2.0, "DISTANCE_SENSOR": 10.0}


def observation(autopilot="ardupilot", params=None, **changes) -> Observation:
    base = Observation(
        autopilot=autopilot, vehicle_type=10, params=dict(AP_READY if autopilot == "ardupilot" else PX4_READY),
        mavlink2=True, asked_hz=ASKED, rates_hz={"GLOBAL_POSITION_INT": 10.0, "ATTITUDE": 10.0, "GPS_RAW_INT": 2.0},
        unsigned_frames=100, gps_fix_type=3, origin_known=True, home_known=True,
        sensors_present=preflight.PREARM_CHECK, sensors_health=preflight.PREARM_CHECK,
        distance_sensors={0: 0}, fence_items=5, position=(44.0, 26.0))
    if params:
        base = dataclasses.replace(base, params={**base.params, **params})
    return dataclasses.replace(base, **changes)


def mission(autopilot="ardupilot", **sections):
    return two_poi_mission(vehicle={"autopilot": autopilot} | sections.pop("vehicle", {}), **OBSTACLES, **sections)


def about(found: list[Finding], subject: str) -> list[Finding]:
    return [f for f in found if f.subject == subject]


def only(found: list[Finding], subject: str) -> Finding:
    matching = about(found, subject)
    assert len(matching) == 1, [f.line() for f in found]
    return matching[0]


@pytest.mark.parametrize("autopilot", ["ardupilot", "px4"])
def test_a_ready_autopilot_gives_nothing(autopilot):
    o = observation(autopilot, distance_sensors={0: 0})
    assert findings(o, mission(autopilot)) == []


def test_blocking_findings_come_first_and_a_line_names_parameter_value_and_now():
    found = findings(observation(params={"FENCE_ENABLE": 0}, gps_fix_type=1), mission())
    assert [f.blocking for f in found] == [True, False]
    assert found[1].line().startswith("advice  FENCE_ENABLE = 1 (now 0): ")
    assert found[0].line().startswith("BLOCKS  GPS: fix type 1")


def test_wrong_autopilot_family():
    f = only(findings(observation("px4"), mission("ardupilot")), "[vehicle] autopilot")
    assert f.blocking and f.value == '"px4"'


@pytest.mark.parametrize("changes, subject", [
    ({"gps_fix_type": None}, "GPS"), ({"gps_fix_type": 2}, "GPS"), ({"origin_known": False}, "EKF origin")])
def test_gps_fix_and_ekf_origin(changes, subject):
    assert only(findings(observation(**changes), mission()), subject).blocking


def test_px4_origin_from_home_position():
    assert findings(observation("px4", origin_known=False, home_known=True), mission("px4")) == []
    assert only(findings(observation("px4", origin_known=False, home_known=False), mission("px4")), "EKF origin")


def test_ardupilot_slow_stream_names_its_group_by_the_firmwares_prefix():
    o = observation(rates_hz={"GLOBAL_POSITION_INT": 1.0, "ATTITUDE": 10.0, "GPS_RAW_INT": 2.0})
    f = only(findings(o, mission()), "MAVn_POSITION")
    assert f.blocking and f.value == "10" and "1.0 Hz" in f.why
    older = dataclasses.replace(o, params={k: v for k, v in o.params.items() if k != "MAV1_POSITION"} | {"SR0_POSITION": 1})
    assert only(findings(older, mission()), "SRn_POSITION").blocking
    attitude = observation(rates_hz={"GLOBAL_POSITION_INT": 10.0, "ATTITUDE": 2.0, "GPS_RAW_INT": 2.0})
    assert only(findings(attitude, mission()), "MAVn_EXTRA1").blocking


def test_px4_slow_stream_asks_for_onboard_mode():
    o = observation("px4", rates_hz={"GLOBAL_POSITION_INT": 10.0, "ATTITUDE": 10.0, "GPS_RAW_INT": 0.5})
    assert only(findings(o, mission("px4")), "MAV_n_MODE").value == "2 (Onboard)"


def test_prearm_from_statustext_or_sys_status():
    f = only(findings(observation(texts=("PreArm: Hardware safety switch",)), mission()), "prearm")
    assert f.blocking and "Hardware safety switch" in f.why
    assert only(findings(observation(sensors_health=0), mission()), "prearm").blocking
    assert findings(observation(texts=("ArduRover V4.7.0-dev",)), mission()) == []


def test_signing_with_a_key():
    keyed = two_poi_mission(**OBSTACLES)
    keyed = dataclasses.replace(keyed, vehicle=dataclasses.replace(keyed.vehicle, signing_key=bytes(32)))
    assert only(findings(observation(), keyed), "signing").blocking  # the autopilot does not sign
    assert findings(observation(signed_frames=50, unsigned_frames=0), keyed) == []
    wrong = observation(signed_frames=0, unsigned_frames=0, badly_signed_frames=50)
    assert only(findings(wrong, keyed), "[vehicle] signing_key_file").blocking


def test_an_autopilot_that_signs_needs_the_key_in_the_mission():
    f = only(findings(observation(signed_frames=50, unsigned_frames=0), mission()), "[vehicle] signing_key_file")
    assert f.blocking


def test_far_from_the_pois_is_advice():
    f = only(findings(observation(position=(44.1, 26.0)), mission()), "rover position")
    assert not f.blocking and "11.1 km" in f.why


def test_ardupilot_not_a_ground_rover():
    f = only(findings(observation(vehicle_type=11, params={"FRAME_CLASS": 2}), mission()), "FRAME_CLASS")
    assert f.blocking and f.value == "1 (Rover)" and f.now == "2"


def test_mavlink1_link_names_the_serial_ports_on_mavlink1():
    o = observation(mavlink2=False, params={"SERIAL2_PROTOCOL": 1})
    f = only(findings(o, mission()), "SERIAL2_PROTOCOL")
    assert f.blocking and f.value == "2 (MAVLink 2)"
    assert only(findings(observation("px4", mavlink2=False), mission("px4")), "MAV_PROTO_VER").blocking


def test_speed_beyond_the_cruise_calibration_blocks():
    # Mode::calc_speed_max: 2 m/s at 50 % throttle reaches 4 m/s at full throttle.
    fast = two_poi_mission(mission={"speed_m_s": 4.5}, **OBSTACLES)
    f = only(findings(observation(params={"WP_SPEED": 5.0}), fast), "[mission] speed_m_s")
    assert f.blocking and f.value == "at most 4"
    assert findings(observation(params={"SPEED_MAX": 6.0, "WP_SPEED": 5.0}), fast) == []


def test_a_wp_speed_above_the_patrols_cap_is_advice():
    f = only(findings(observation(params={"WP_SPEED": 5.0}), mission()), "WP_SPEED")
    assert not f.blocking and f.value == "1.25" and f.now == "5"
    f = only(findings(observation(params={"WP_SPEED": 0, "CRUISE_SPEED": 3.0}), mission()), "WP_SPEED")
    assert "CRUISE_SPEED (3 m/s)" in f.why


def test_ardupilot_fence_is_advice():
    found = findings(observation(params={"FENCE_ENABLE": 0, "FENCE_ACTION": 1}), mission())
    assert only(found, "FENCE_ENABLE").value == "1"
    f = only(found, "FENCE_ACTION")
    assert f.value == "2 (Hold)" and f.now == "1 (RTL or Hold)" and not f.blocking
    polygon_only = observation(params={"FENCE_TYPE": 4}, fence_items=0)
    assert not only(findings(polygon_only, mission()), "fence polygon").blocking


def test_obstacles_need_a_configured_rangefinder_or_proximity_sensor():
    f = only(findings(observation(params={"RNGFND1_TYPE": 0}, distance_sensors={}), mission()), "RNGFND1_TYPE")
    assert f.blocking and "100 SITL" in f.value
    lidar = observation(params={"RNGFND1_TYPE": 0, "PRX1_TYPE": 5, "AVOID_ENABLE": 1}, distance_sensors={10: 0, 11: 1})
    assert findings(lidar, mission()) == []


def test_a_configured_sensor_must_report():
    f = only(findings(observation(distance_sensors={}), mission()), "DISTANCE_SENSOR")
    assert f.blocking and "RNGFND1_TYPE = 20" in f.why and "reboot" in f.why
    silent_lidar = observation(params={"RNGFND1_TYPE": 0, "PRX1_TYPE": 5, "AVOID_ENABLE": 1}, distance_sensors={})
    assert "PRX1_TYPE = 5" in only(findings(silent_lidar, mission()), "DISTANCE_SENSOR").why
    # A lidar in open ground sends no sector yet: its driver's health bit says it reports.
    healthy = dataclasses.replace(silent_lidar, sensors_present=preflight.PREARM_CHECK | preflight.SENSOR_PROXIMITY,
                                  sensors_health=preflight.PREARM_CHECK | preflight.SENSOR_PROXIMITY)
    assert findings(healthy, mission()) == []


def test_rovers_own_proximity_avoidance_blocks_with_a_proximity_sensor():
    lidar = {"RNGFND1_TYPE": 0, "PRX1_TYPE": 5}
    f = only(findings(observation(params=lidar, distance_sensors={10: 0}), mission()), "AVOID_ENABLE")
    assert f.blocking and f.value.startswith("1 ") and f.now == "3" and "AVOID_MARGIN" in f.why
    assert findings(observation(params={**lidar, "AVOID_ENABLE": 1}, distance_sensors={10: 0}), mission()) == []
    assert about(findings(observation(), mission()), "AVOID_ENABLE") == []  # a rangefinder alone: not used


def test_a_rangefinder_pointing_down_blocks():
    o = observation(params={"RNGFND1_ORIENT": 25}, distance_sensors={0: 25})
    f = only(findings(o, mission()), "RNGFND1_ORIENT")
    assert f.blocking and f.value == "0 (forward)"


def test_range_data_without_obstacles_section_is_advice():
    f = only(findings(observation(), two_poi_mission()), "[obstacles]")
    assert not f.blocking


@pytest.mark.parametrize("servos, steering, subject, blocking", [
    ({"SERVO1_FUNCTION": 73, "SERVO3_FUNCTION": 70}, "auto", "SERVOn_FUNCTION", True),  # one track only
    ({"SERVO1_FUNCTION": 0, "SERVO3_FUNCTION": 70}, "auto", "SERVOn_FUNCTION", True),  # nothing steers
    ({}, "skid", "[vehicle] steering", True),  # a car driven as skid steer
    ({"SERVO1_FUNCTION": 73, "SERVO3_FUNCTION": 74}, "ackermann", "[vehicle] steering", False),
])
def test_ardupilot_steering(servos, steering, subject, blocking):
    f = only(findings(observation(params=servos), mission(vehicle={"steering": steering})), subject)
    assert f.blocking is blocking


def test_ardupilot_skid_and_omni_frames_match_skid():
    skid = observation(params={"SERVO1_FUNCTION": 73, "SERVO3_FUNCTION": 74})
    assert findings(skid, mission(vehicle={"steering": "skid"})) == []
    omni = observation(params={"FRAME_TYPE": 2, "SERVO1_FUNCTION": 33, "SERVO3_FUNCTION": 34})
    assert findings(omni, mission(vehicle={"steering": "skid"})) == []


def test_arming_checks_off_is_advice():
    f = only(findings(observation(params={"ARMING_CHECK": 0}), mission()), "ARMING_CHECK")
    assert not f.blocking and f.value == "1 (all)"


def test_px4_instances_without_onboard_mode_is_advice():
    o = observation("px4", params={"MAV_0_CONFIG": 101, "MAV_0_MODE": 0, "MAV_1_CONFIG": 0, "MAV_1_MODE": 2})
    f = only(findings(o, mission("px4")), "MAV_1_CONFIG")
    assert not f.blocking and f.value == "102 (TELEM 2) with MAV_1_MODE = 2 (Onboard)"
    onboard = observation("px4", params={"MAV_0_CONFIG": 101, "MAV_0_MODE": 0, "MAV_1_CONFIG": 102, "MAV_1_MODE": 2})
    assert findings(onboard, mission("px4")) == []


def test_px4_offboard_loss_timeout():
    short = only(findings(observation("px4", params={"COM_OF_LOSS_T": 0.2}), mission("px4")), "COM_OF_LOSS_T")
    assert short.blocking and short.value == "1.0"
    long = only(findings(observation("px4", params={"COM_OF_LOSS_T": 20}), mission("px4")), "COM_OF_LOSS_T")
    assert not long.blocking


@pytest.mark.parametrize("action, blocking", [(0, True), (3, True), (5, False), (7, False)])
def test_px4_offboard_loss_action_must_stop_the_rover(action, blocking):
    found = about(findings(observation("px4", params={"COM_OBL_RC_ACT": action}), mission("px4")), "COM_OBL_RC_ACT")
    assert bool(found) is blocking
    if action == 0:
        assert found[0].value == "5 (Hold)" and "NAV_RCL_ACT 2: Return" in found[0].why


def test_px4_geofence():
    f = only(findings(observation("px4", params={"GF_ACTION": 1}), mission("px4")), "GF_ACTION")
    assert not f.blocking and f.value == "2 (Hold mode)"
    assert not only(findings(observation("px4", fence_items=0), mission("px4")), "geofence").blocking
    assert findings(observation("px4", fence_items=0, params={"GF_MAX_HOR_DIST": 50}), mission("px4")) == []


def test_px4_distance_sensor_must_face_along_the_ground():
    down = observation("px4", distance_sensors={0: 25})
    f = only(findings(down, mission("px4")), "distance sensor")
    assert f.blocking and "id 0 orientation 25" in f.why
    assert findings(observation("px4", distance_sensors={}, obstacle_distance=True), mission("px4")) == []
    assert findings(down, two_poi_mission(vehicle={"autopilot": "px4"})) == []


@pytest.mark.parametrize("airframe, steering, subject, blocking", [
    (0, "auto", "CA_AIRFRAME", True), (5, "skid", "[vehicle] steering", True),
    (6, "ackermann", "[vehicle] steering", False)])
def test_px4_airframe_steering(airframe, steering, subject, blocking):
    o = observation("px4", params={"CA_AIRFRAME": airframe})
    assert only(findings(o, mission("px4", vehicle={"steering": steering})), subject).blocking is blocking
