"""`chaos-patrol run` as a user starts it: a process of its own, its log in a file, stopped by SIGTERM."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from companion.runtime.run_dirs import runs


class DaemonProcess:
    def __init__(self, mission: Path, url: str, autopilot: str, log_dir: Path, *args: str):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.stderr_path = self.log_dir / "daemon.stderr"
        self.started_s = time.monotonic()
        with open(self.stderr_path, "wb") as err:
            self.proc = subprocess.Popen([sys.executable, "-m", "companion.cli", "run", str(mission), "--connect", url,
                                          "--autopilot", autopilot, *args],
                                         stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err,
                                         start_new_session=True, env={**os.environ, "PYTHONUNBUFFERED": "1"})

    def log(self) -> str:
        return self.stderr_path.read_text(errors="replace")

    def running(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout_s: float = 20.0) -> int:
        """SIGTERM, as systemd or an operator stops it; its exit code (SIGKILL and AssertionError past timeout)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            self.kill()
            raise AssertionError(f"the daemon did not exit within {timeout_s:.0f} s of SIGTERM:\n{self.log()[-2000:]}")

    def kill(self) -> None:
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.proc.wait(5.0)

    def run_dir(self, root: Path | None = None) -> Path:
        """The run directory the daemon wrote (the only one under `root`, by default its log_dir)."""
        dirs = runs(root or self.log_dir)
        assert len(dirs) == 1, f"expected one run directory, found {dirs}"
        return dirs[0]

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.proc.poll() is None:
            self.kill()
