"""mock-rover's options as a user types them: negative coordinates, defaults, the banner, and the health a
ground station reads on connecting."""

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from sitl_tests.lockstep import booted
from sitl_tests.mock_rover.cli import build_parser, describe, parse_args


@pytest.mark.parametrize("home, expected", [
    ("-35.363262,149.165237,584,90", (-35.363262, 149.165237, 584.0, 90.0)),  # south of the equator
    ("40.4168,-3.7038", (40.4168, -3.7038, 0.0, 0.0)),                         # west of Greenwich
    ("-.5,-70.25", (-0.5, -70.25, 0.0, 0.0)),
])
def test_home_takes_negative_coordinates_as_a_separate_argument(home, expected):
    args = parse_args(["--home", home, "--out", "udpout:127.0.0.1:14550"])
    point, heading = args.home
    assert (point.lat_deg, point.lon_deg, point.alt_m, heading) == expected


def test_an_option_after_home_is_still_an_option():
    with pytest.raises(SystemExit):
        parse_args(["--home", "--out", "udpout:127.0.0.1:14550"])


def test_defaults_are_in_the_help():
    text = build_parser().format_help().split("options:", 1)[1]
    for option, default in (("--personality", "ardupilot"), ("--frame", "the world file's sim.frame, else ackermann"),
                            ("--seed", "1"),
                            ("--sysid", "1"), ("--speedup", "1")):
        block = text.split(option, 1)[1].split("\n  --", 1)[0]
        assert f"(default: {default})" in " ".join(block.split()), option


@pytest.mark.parametrize("bad", [["--seed", "-1"], ["--sysid", "0"], ["--sysid", "256"], ["--speedup", "inf"]])
def test_bad_values_are_refused(bad):
    with pytest.raises(SystemExit):
        parse_args(bad + ["--out", "udpout:127.0.0.1:14550"])


def test_banner_names_where_a_sender_sends_and_where_a_listener_listens():
    assert describe("udpout:10.0.0.2:14550", ("0.0.0.0", 53211)) == "udpout:10.0.0.2:14550 (sending)"
    assert describe("udpin:127.0.0.1:0", ("127.0.0.1", 40001)) == "udpin:127.0.0.1:0 -> 127.0.0.1:40001 (listening)"


def test_ardupilot_reports_a_healthy_geofence_when_none_has_failed():
    _, client = booted("ardupilot")
    status = client.last("SYS_STATUS")
    assert status.onboard_control_sensors_health & M.MAV_SYS_STATUS_GEOFENCE
    assert not status.onboard_control_sensors_present & M.MAV_SYS_STATUS_GEOFENCE  # no fence is loaded


@pytest.mark.parametrize("answers", [True, False])
def test_parameter_reads_go_unanswered_when_told(answers):
    rover, client = booted(answers_params=answers)
    client.send(client.mav.param_request_list_encode(1, 1))
    client.send(client.mav.param_request_read_encode(1, 1, b"WP_SPEED", -1))
    client.run(1.0)
    names = {m.param_id for m in client.received.get("PARAM_VALUE", [])}
    assert (names == {p.name for p in rover.personality.params}) if answers else names == set()


def test_no_param_answers_option():
    assert parse_args(["--no-param-answers", "--out", "udpout:127.0.0.1:14550"]).no_param_answers
    assert not parse_args(["--out", "udpout:127.0.0.1:14550"]).no_param_answers
