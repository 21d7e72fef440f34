"""The progress bars the long commands show: on a terminal only, moved to absolute positions."""

import io
import time

from companion.console import Progress, polled_progress


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_bar_is_drawn_on_a_terminal_and_reaches_the_end(monkeypatch):
    err = Terminal()
    monkeypatch.setattr("sys.stderr", err)
    with Progress(120.0, "planning") as bar:
        bar.advance_to(30.0)
        time.sleep(0.15)  # the bar redraws at most ten times a second
        bar.advance_to(60.0)
        bar.advance_to(60.0)
        bar.advance_to(500.0)  # an overshoot stops at the end
        assert bar.position == 120.0
    assert "planning:  50%" in err.getvalue() and "60/120 s" in err.getvalue()


def test_no_bar_when_stderr_is_not_a_terminal(monkeypatch):
    err = io.StringIO()
    monkeypatch.setattr("sys.stderr", err)
    with Progress(10.0, "planning") as bar:
        bar.advance_to(10.0)
    assert err.getvalue() == ""


def test_a_polled_bar_follows_a_clock(monkeypatch):
    err = Terminal()
    monkeypatch.setattr("sys.stderr", err)
    start = time.monotonic()
    with polled_progress(1.0, "simulating", lambda: time.monotonic() - start):
        time.sleep(1.2)
    assert "simulating" in err.getvalue() and "1/1 s" in err.getvalue()
