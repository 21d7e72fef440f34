"""The periodic status line: once a minute while driving, however often the patrol swaps states."""

import logging

from companion.patrol import State, Status
from companion.runtime.status import StatusLine


def summary():
    return {"pois": {"A": {"visits": 1}, "B": {"visits": 0}}, "distance_m": 42.0, "avoidance_events": 3}


def test_avoidances_every_few_seconds_do_not_silence_the_status(caplog):
    caplog.set_level(logging.INFO, logger="chaos_patrol")
    line = StatusLine()
    for tenth in range(0, 3000):  # 300 s, an avoidance starting every 10 s and lasting 4 s
        t = tenth / 10
        line.maybe_log(t, Status(State.AVOIDING if t % 10 < 4 else State.PATROLLING), summary)
    said = [r.getMessage() for r in caplog.records if r.getMessage().startswith("status:")]
    assert len(said) == 4  # at 60, 120, 180 and 240 s
    assert "1 of 2 POIs visited, 42 m driven, 3 avoidance(s)" in said[0]
