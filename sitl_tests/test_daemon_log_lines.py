"""What `chaos-patrol run` tells the operator: the daemon's events and a periodic status through logging, in
the form journald and a terminal read."""

import logging

import pytest

from companion.console import LOGGER_NAME, configure_logging
from sitl_tests.daemon_harness import LockstepRun

FIG12 = "config/fig12-obstacles.toml"


def listen(caplog, monkeypatch) -> None:
    caplog.set_level(logging.INFO, logger=LOGGER_NAME)
    monkeypatch.setattr(logging.getLogger(LOGGER_NAME), "propagate", True)  # caplog listens at the root


def test_the_patrol_is_told_from_connecting_to_avoiding(tmp_path, caplog, monkeypatch):
    listen(caplog, monkeypatch)
    run = LockstepRun(FIG12, tmp_path)
    run.run(240.0)
    run.finish()
    text = "\n".join(f"{r.levelname} {r.getMessage()}" for r in caplog.records)
    for expected in ("INFO state: connecting -> waiting_fix: autopilot found",
                     "INFO state: waiting_fix -> engaging: position fix and EKF origin",
                     "state: engaging -> patrolling", "INFO avoid_start: ", "INFO autopilot: ",
                     "INFO status: patrolling", "POIs visited", "m driven"):
        assert expected in text, expected
    assert not [r for r in caplog.records if r.getMessage().startswith("ack:")]  # acks only at debug


def test_waiting_for_the_autopilot_is_said_again_and_again(tmp_path, caplog, monkeypatch):
    listen(caplog, monkeypatch)
    run = LockstepRun(FIG12, tmp_path)
    run.lockstep.connected = False  # no vehicle answers
    run.run(16.0)
    waiting = [r for r in caplog.records if "waiting for a HEARTBEAT" in r.getMessage()]
    assert len(waiting) >= 3


@pytest.mark.parametrize("journal, stamped", [("8:1234", False), ("", True)])
def test_log_lines_carry_a_timestamp_only_outside_systemd(monkeypatch, capsys, journal, stamped):
    monkeypatch.setenv("JOURNAL_STREAM", journal)
    logger = logging.getLogger(LOGGER_NAME)
    saved = logger.handlers[:], logger.level, logger.propagate
    configure_logging("info")
    try:
        logger.warning("state: patrolling -> link_lost: no heartbeat")
        logger.debug("ack: hidden at info")
    finally:
        logger.handlers[:], logger.level, logger.propagate = saved
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("WARNING state:") != stamped
