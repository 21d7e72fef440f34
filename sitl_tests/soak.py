"""A long lockstep patrol measured hour by hour: memory, log size, daemon time and the plan clock.

Shared by the soak tests and bench/bench_robustness.py. Each "hour" (any length) reports the interpreter's
live memory blocks (sys.getallocatedblocks: free to read, unlike tracing), the bytes of track log on disk,
the process time the daemon and the mock took, and how far the plan clock moved against simulated time.
tracemalloc, which slows Python several times over, traces only `trace_s` more after the last hour: what was
allocated then and is still alive at the end is what a leak would leave behind.
"""

from __future__ import annotations

import sys
import time
import tracemalloc
from dataclasses import dataclass
from pathlib import Path

from companion.tracklog import TrackLog
from sitl_tests.daemon_harness import LockstepRun

FIG10_OBSTACLES = "config/fig10-obstacles.toml"


@dataclass(frozen=True)
class Hour:
    blocks: int
    log_bytes: int
    cpu_s: float
    plan_rate: float  # plan seconds per simulated second
    contacts: int


@dataclass(frozen=True)
class Soak:
    hours: list[Hour]
    retained_bytes: int  # allocated during the traced window and still alive at its end
    trace_s: float


def soak(out: Path, hours: int, hour_s: float, log_max_bytes: int, trace_s: float,
         mission: str = FIG10_OBSTACLES) -> Soak:
    run = LockstepRun(mission, out)
    # Long runs drop the spy (it keeps every message) and rotate the log at a small size to show the bound.
    run.lockstep.port = run.port.port
    run.log.close()
    run.log = TrackLog(out, run.mission, contacts=lambda: run.rover.truth.contacts, max_bytes=log_max_bytes, keep=2)
    run.daemon.log = run.log
    run.log.reports["input_dropped"] = run.codec.input_report
    run.run_until_state("patrolling", 60.0)
    hours_out = []
    for _ in range(hours):
        plan_0, sim_0, cpu_0 = run.daemon.patrol.plan_t_s, run.rover.now_s, time.process_time()
        run.run(hour_s)
        cpu_s = time.process_time() - cpu_0
        run.log.flush()
        log_bytes = sum(p.stat().st_size for p in [run.log.path, *run.log.rotated_paths()])
        hours_out.append(Hour(sys.getallocatedblocks(), log_bytes, cpu_s,
                              (run.daemon.patrol.plan_t_s - plan_0) / (run.rover.now_s - sim_0),
                              run.rover.truth.contacts))
    tracemalloc.start()
    try:
        run.run(trace_s)
        retained = tracemalloc.get_traced_memory()[0]
    finally:
        tracemalloc.stop()
    run.finish()
    return Soak(hours_out, retained, trace_s)
