import os

import pytest

from sitl_tests.contract import mock_vehicle, real_vehicle

os.environ.setdefault("MAVLINK20", "1")  # before any pymavlink.mavutil import: MAVLink 2 for ids > 255


@pytest.fixture(params=["ardupilot", "px4", pytest.param("real", marks=pytest.mark.real_sitl)])
def vehicle(request):
    """The contract suite's vehicle: the mock in each personality, or a real SITL when asked for."""
    if request.param == "real":
        v = real_vehicle()
        if v is None:
            pytest.skip("set CHAOS_PATROL_SITL_URL (and CHAOS_PATROL_SITL_PERSONALITY) to run against a SITL")
        yield v
        return
    v = mock_vehicle(request.param)
    try:
        yield v
    finally:
        v.server.stop()
        assert v.server.error is None, f"mock server thread failed: {v.server.error!r}"
