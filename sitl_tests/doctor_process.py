"""`chaos-patrol doctor` as a user runs it: a process of its own, its exit code, its lines and its wall time."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BAD_INPUT_LIMIT_S = 10.0  # the bound: a link with nothing to doctor is one line and exit 2 within this


@dataclass
class DoctorRun:
    code: int
    out: str
    err: str
    wall_s: float

    def lines_about(self, subject: str) -> list[str]:
        return [line for line in self.out.splitlines() if line.split(maxsplit=1)[1:2]
                and line.split(maxsplit=1)[1].startswith(subject)]

    def blocking(self) -> list[str]:
        return [line for line in self.out.splitlines() if line.startswith("BLOCKS")]


def doctor(mission: Path, *args: str, timeout_s: float = 60.0) -> DoctorRun:
    start = time.monotonic()
    done = subprocess.run([sys.executable, "-m", "companion.cli", "doctor", str(mission), *args], capture_output=True,
                          text=True, timeout=timeout_s, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    return DoctorRun(done.returncode, done.stdout, done.stderr, time.monotonic() - start)


def assert_one_line_exit_2(run: DoctorRun, *words: str) -> None:
    assert run.code == 2, (run.code, run.out, run.err)
    assert run.err.count("\n") == 1 and run.err.startswith("chaos-patrol: "), run.err
    assert "Traceback" not in run.err and run.out == "", (run.out, run.err)
    assert run.wall_s < BAD_INPUT_LIMIT_S, f"{run.wall_s:.1f} s: {run.err}"
    for word in words:
        assert word in run.err, run.err
