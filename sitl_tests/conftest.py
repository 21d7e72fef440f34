import os

import pytest

os.environ.setdefault("MAVLINK20", "1")  # before any pymavlink.mavutil import: MAVLink 2 for ids > 255

from sitl_tests import real_sitl  # noqa: E402
from sitl_tests.contract import RealVehicle, mock_vehicle  # noqa: E402

# The real autopilots the contract suite meets: (personality, how to start it).
REAL_VEHICLES = {
    "real-ardupilot": ("ardupilot", lambda work: real_sitl.start_ardupilot(work, model="rover")),
    "real-ardupilot-skid": ("ardupilot", lambda work: real_sitl.start_ardupilot(work, model="rover-skid")),
    "real-px4": ("px4", lambda work: real_sitl.start_px4(work)),
}


def _or_skip(fn, *args, **kwargs):
    """fn(...), or a skip with SitlUnavailable's one line. Every real-SITL test skips from this line, and
    while it runs (a skip in a fixture's setup is reported at the test), so that without the bundles
    `pytest -m real_sitl -rs` reports one line for them all."""
    try:
        return fn(*args, **kwargs)
    except real_sitl.SitlUnavailable as exc:
        pytest.skip(str(exc))


def _require_bundles() -> None:
    for name in ("ardupilot-rover", "px4-rover"):
        _or_skip(real_sitl.bundle, name)


@pytest.fixture
def bundles():
    """Call it first thing in a test: both SITL bundles usable, or the test skips."""
    return _require_bundles


@pytest.fixture
def start_sitl(tmp_path):
    """start_sitl(real_sitl.start_ardupilot, **kwargs) -> a started Sitl, stopped at the test's end (and checked
    to leave nothing listening). A missing or broken bundle skips the test with SitlUnavailable's one line; a
    SITL that dies or falls silent mid-test fails it (SitlDied, with its log's tail) wherever the test waits."""
    started: list[real_sitl.Sitl] = []

    def start(fn, **kwargs):
        sitl = _or_skip(fn, tmp_path, **kwargs)
        started.append(sitl)
        sitl.fail_fast()
        return sitl

    yield start
    for sitl in started:
        try:
            sitl.stop()
        except BaseException:
            sitl.stop()  # interrupted (a late SitlDied, a ^C): stop it all the same
            raise
    for sitl in started:
        assert not sitl.alive(), f"{sitl.personality} SITL (instance {sitl.instance}) still runs after stop()"
        assert real_sitl.listening(sitl.ports) == [], f"{sitl.personality} SITL's ports still bound after stop()"


@pytest.fixture(params=["ardupilot", "px4",
                        *(pytest.param(name, marks=pytest.mark.real_sitl) for name in REAL_VEHICLES)])
def vehicle(request, tmp_path):
    """The contract suite's vehicle: the mock in each personality, or a real SITL of its own (started when the
    test first asks for its address)."""
    if request.param in REAL_VEHICLES:
        personality, fn = REAL_VEHICLES[request.param]
        start = request.getfixturevalue("start_sitl")
        yield RealVehicle(personality, lambda: start(lambda work, **_: fn(work)), available=_require_bundles)
        return
    v = mock_vehicle(request.param)
    try:
        yield v
    finally:
        v.server.stop()
        assert v.server.error is None, f"mock server thread failed: {v.server.error!r}"
