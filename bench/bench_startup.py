"""Start-up cost of the quick commands: `chaos-patrol --help` and `chaos-patrol check`, as a user runs them.

    python bench/bench_startup.py [--repeat 7]

Each runs as its own process; the figure is the best CPU time (user + system) of the repeats, printed beside
a bare `python -c pass` for scale. Target: under 0.3 s each.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET_S = 0.3


def best_of(argv: list[str], repeat: int) -> tuple[float, float]:
    """Best CPU seconds and best wall seconds of `repeat` runs."""
    cpu_s, wall_s = float("inf"), float("inf")
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        subprocess.run(argv, stdout=subprocess.DEVNULL, check=True, cwd=ROOT)
        wall_s = min(wall_s, time.perf_counter() - start)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu_s = min(cpu_s, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
    return cpu_s, wall_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=7)
    args = parser.parse_args()
    cli = [sys.executable, "-m", "companion.cli"]
    bare_cpu, bare_wall = best_of([sys.executable, "-c", "pass"], args.repeat)
    print(f"python -c pass: cpu {bare_cpu:.3f} s, wall {bare_wall:.3f} s")
    for name, argv in (("--help", cli + ["--help"]), ("check", cli + ["check", "config/fig10-five-pois.toml"])):
        cpu_s, wall_s = best_of(argv, args.repeat)
        print(f"chaos-patrol {name:<7} cpu {cpu_s:.3f} s, wall {wall_s:.3f} s; target < {TARGET_S:g} s -> "
              f"{'met' if cpu_s < TARGET_S else 'MISSED'}")


if __name__ == "__main__":
    main()
