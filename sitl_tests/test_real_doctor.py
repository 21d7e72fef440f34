"""`chaos-patrol doctor` against real ArduPilot Rover SITL and PX4 SITL: their defaults give the findings the
checklist (docs/autopilot-checklist.md) names, and once the named parameters are set none blocks."""

from __future__ import annotations

import struct

import pytest

from sitl_tests import courses, real_sitl
from sitl_tests.doctor_process import doctor

pytestmark = pytest.mark.real_sitl

M = real_sitl.M
PREARM_CHECK = M.MAV_SYS_STATUS_PREARM_CHECK
AP_FIXES = {**real_sitl.FORWARD_RANGEFINDER, "FENCE_ENABLE": 1, "FENCE_ACTION": 2, "WP_SPEED": 1.25}


def subjects(lines: list[str]) -> set[str]:
    """The parameter (or what was observed) each finding line names."""
    return {line.split(maxsplit=1)[1].split(" = ")[0].split(":")[0] for line in lines}


def advice(out: str) -> list[str]:
    return [line for line in out.splitlines() if line.startswith("advice")]


def set_px4_int(sitl, name: str, value: int) -> None:
    """PX4 takes an integer parameter as its bytes in the float field (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE)."""
    wire = struct.unpack("<f", struct.pack("<i", value))[0]
    sitl.send(sitl.link.mav.param_set_send, sitl.system_id, 1, name.encode(), wire, M.MAV_PARAM_TYPE_INT32)


def test_ardupilot_defaults_then_the_checklist(start_sitl, tmp_path):
    sitl = start_sitl(real_sitl.start_ardupilot)
    mission = courses.course_mission(tmp_path / "posts.toml", "posts")  # [obstacles], a car, 1 m/s

    first = doctor(mission, "--connect", sitl.daemon_url)
    assert first.code == 1, first.out + first.err
    assert subjects(first.blocking()) == {"RNGFND1_TYPE"}, first.out
    assert {"WP_SPEED", "FENCE_ENABLE", "FENCE_ACTION"} <= subjects(advice(first.out)), first.out

    for name, value in AP_FIXES.items():
        sitl.set_param(name, value)
    # Set but not rebooted: Rover starts rangefinder drivers at boot, so the sensor is configured and silent,
    # and its own pre-arm check says so.
    unbooted = doctor(mission, "--connect", sitl.daemon_url)
    assert subjects(unbooted.blocking()) == {"DISTANCE_SENSOR", "prearm"}, unbooted.out
    silent, = unbooted.lines_about("DISTANCE_SENSOR")
    assert "RNGFND1_TYPE = 100" in silent and "reboot" in silent
    assert "Rangefinder 1: Not Detected" in unbooted.lines_about("prearm")[0]

    sitl.reboot()
    ready = doctor(mission, "--connect", sitl.daemon_url)
    assert ready.code == 0, ready.out + ready.err
    assert ready.blocking() == [] and advice(ready.out) == [], ready.out
    assert "nothing blocks a patrol" in ready.out
    print(ready.out)


def test_px4_defaults_then_the_checklist(start_sitl, tmp_path):
    sitl = start_sitl(real_sitl.start_px4)
    mission = courses.course_mission(tmp_path / "open.toml", "open", autopilot="px4")
    # PX4's EKF settles seconds after its first position ("heading estimate not stable" until then).
    sitl.wait(lambda: sitl.watch.health & PREARM_CHECK, 30.0, "PX4's pre-arm checks passing")

    first = doctor(mission, "--connect", sitl.daemon_url)
    assert first.code == 1, first.out + first.err
    assert subjects(first.blocking()) == {"COM_OBL_RC_ACT"}, first.out
    assert "NAV_RCL_ACT 2: Return" in first.blocking()[0]

    set_px4_int(sitl, "COM_OBL_RC_ACT", 5)
    ready = doctor(mission, "--connect", sitl.daemon_url)
    assert ready.code == 0, ready.out + ready.err
    assert ready.blocking() == [], ready.out
    assert subjects(advice(ready.out)) == {"geofence"}, ready.out  # no fence uploaded in SITL
    print(ready.out)
