"""The real-SITL harness itself: a broken bundle skips in one line, a SITL that dies fails its test fast with
its log, busy ports move a SITL to another instance, and nothing is left running or listening."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import threading
import time
from pathlib import Path

import pytest

from sitl_tests import real_sitl
from sitl_tests.real_sitl import SitlDied

pytestmark = pytest.mark.real_sitl

STARTS = {"ardupilot": real_sitl.start_ardupilot, "px4": real_sitl.start_px4}
BUNDLES = {"ardupilot": ("ardupilot-rover", "bin/ardurover"), "px4": ("px4-rover", "bin/px4")}
DEATH_NOTICE_S = 30.0  # what the tier promises; the guard polls every 0.5 s


def copy_bundle(src: Path, dst: Path) -> None:
    """A writable copy of a bundle (the shared one is read-only)."""
    shutil.copytree(src, dst, symlinks=True)
    for path in [dst, *dst.rglob("*")]:
        if not path.is_symlink():
            path.chmod(path.stat().st_mode | 0o200)


def broken(kind: str, how: str, tmp_path: Path) -> Path:
    """A SITL folder whose `kind` bundle is broken in the way `how` says."""
    folder, binary = BUNDLES[kind]
    root = tmp_path / "sitl"
    if how == "no folder":
        return tmp_path / "nothing-here"
    copy_bundle(real_sitl.sitl_dir() / folder, root / folder)
    target = root / folder / binary
    if how == "no bundle":
        shutil.rmtree(root / folder)
    elif how == "truncated binary":
        data = target.read_bytes()
        target.write_bytes(data[: len(data) // 2])
    elif how == "binary not executable":
        target.chmod(0o644)
    elif how == "truncated start script":  # cut short before it starts the binary
        text = (root / folder / "start").read_text()
        (root / folder / "start").write_text(text[: len(text) // 2])
    return root


@pytest.mark.parametrize("how", ["no folder", "no bundle", "truncated binary", "binary not executable",
                                 "truncated start script"])
@pytest.mark.parametrize("kind", list(STARTS))
def test_a_missing_or_broken_bundle_skips_in_one_line_at_once(start_sitl, bundles, tmp_path, monkeypatch,
                                                               kind, how):
    bundles()  # copies of the real ones are broken here
    monkeypatch.setenv(real_sitl.SITL_DIR_ENV, str(broken(kind, how, tmp_path)))
    t0 = time.monotonic()
    with pytest.raises(pytest.skip.Exception) as skipped:
        start_sitl(STARTS[kind])
    assert time.monotonic() - t0 < 5.0
    reason = str(skipped.value)
    assert reason and "\n" not in reason, reason
    expected = {"no folder": ["no SITL bundles at"], "no bundle": ["no "], "truncated binary": ["is truncated"],
                "binary not executable": ["is not executable"],
                # a cut that leaves bash a syntax error, or a script that ends before it starts anything
                "truncated start script": ["is not a complete shell script", "without starting"]}[how]
    assert any(e in reason for e in expected), reason


def _bind(kind: int, port: int) -> socket.socket:
    s = socket.socket(socket.AF_INET, kind)
    if kind == socket.SOCK_STREAM:  # past a TIME_WAIT of the last SITL there; a listener still blocks others
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.bind(("0.0.0.0", port))
    if kind == socket.SOCK_STREAM:
        s.listen(1)
    return s


@pytest.mark.parametrize("kind", list(STARTS))
def test_ports_taken_by_something_else_move_the_sitl_to_another_instance(start_sitl, tmp_path, kind):
    """The first instance the harness would take now (1 on an idle machine) has its ports bound by a
    stranger: the SITL starts on another one, and the stranger's sockets are untouched."""
    ports_of = {"ardupilot": real_sitl._ardupilot_ports, "px4": real_sitl._px4_ports}[kind]
    lock = real_sitl._InstanceLock(f"{kind}", ports_of, busy_extra=real_sitl._px4_lock_held
                                   if kind == "px4" else lambda n: False)
    taken = lock.number
    held = [_bind(k, p) for k, p in ports_of(taken)]
    lock.release()  # the stranger holds the ports, not our lock
    try:
        sitl = start_sitl(STARTS[kind])
        assert sitl.instance != taken
        assert sitl.watch.last_heartbeat_s and sitl.watch.track
        assert real_sitl.listening(ports_of(taken)) == [p for _, p in ports_of(taken)]
    finally:
        for s in held:
            s.close()


@pytest.mark.parametrize("kind", list(STARTS))
def test_a_sitl_killed_mid_test_fails_the_test_within_30_s_with_its_log(start_sitl, kind):
    """The group is killed while the test blocks on something else entirely: the guard interrupts it."""
    sitl = start_sitl(STARTS[kind])
    killer = threading.Timer(1.0, os.killpg, (sitl.pgid, signal.SIGKILL))
    t0 = time.monotonic()
    killer.start()
    try:
        with pytest.raises(SitlDied) as died:
            time.sleep(120.0)  # a socket read, a wait for a message, an event loop ...
    finally:
        killer.cancel()
    assert time.monotonic() - t0 < DEATH_NOTICE_S
    message = str(died.value)
    assert "exited" in message and "its log:" in message
    last_line = sitl.log_tail(1).strip()
    assert last_line and last_line in message


def test_a_sitl_that_stops_answering_fails_the_test_with_its_log(start_sitl):
    """Frozen (SIGSTOP), it still runs but says nothing: silence past SILENCE_LIMIT_S is a death too, and a
    harness wait notices it."""
    sitl = start_sitl(real_sitl.start_px4)
    os.killpg(sitl.pgid, signal.SIGSTOP)
    t0 = time.monotonic()
    try:
        with pytest.raises(SitlDied) as died:
            sitl.wait(lambda: False, 120.0, "something that never happens")
    finally:
        os.killpg(sitl.pgid, signal.SIGCONT)
    assert time.monotonic() - t0 < real_sitl.SILENCE_LIMIT_S + 5.0
    assert "silent for" in str(died.value) and "its log:" in str(died.value)
