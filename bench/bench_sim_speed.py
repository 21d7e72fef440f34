"""How much faster than real time `chaos-patrol sim` runs: simulated seconds per CPU second (user + system)
of the whole command, startup and plot included, over several seeds. The target is 100x on one core for
open ground (the default mission, six POIs and no obstacle: docs/budget.md), 50x among obstacles
(--mission config/fig12-obstacles.toml --target 50).

Each run is its own process, timed by its rusage, so the figure is the CPU a user's `sim` costs; CPU time,
not wall time, so other work on the machine changes it less (it still grows when both cores are busy).

    python bench/bench_sim_speed.py [--mission FILE] [--seeds 1,2,3] [--duration 600] [--target 100]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile

TARGET_X = 100.0


def sim_cpu_s(mission: str, seed: int, duration_s: float) -> float:
    """User + system CPU seconds of one `chaos-patrol sim` run."""
    with tempfile.TemporaryDirectory() as out:
        proc = subprocess.Popen([sys.executable, "-m", "companion.cli", "sim", mission, "--duration", f"{duration_s:g}",
                                 "--seed", str(seed), "--out", out], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
        if proc.returncode != 0:
            raise SystemExit(f"sim {mission} seed {seed} exited {proc.returncode}")
        return usage.ru_utime + usage.ru_stime


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--mission", default="config/open-six-pois.toml")
    p.add_argument("--seeds", default="1,2,3")
    p.add_argument("--duration", type=float, default=600.0)
    p.add_argument("--target", type=float, default=TARGET_X, help="simulated seconds per CPU second to meet")
    args = p.parse_args()
    ratios = []
    for seed in (int(s) for s in args.seeds.split(",")):
        cpu = sim_cpu_s(args.mission, seed, args.duration)
        ratios.append(args.duration / cpu)
        print(f"seed {seed}: {args.duration:g} simulated s in {cpu:5.1f} CPU s = {ratios[-1]:5.1f}x real time",
              flush=True)
    verdict = "met" if min(ratios) >= args.target else "not met"
    print(f"{args.mission}: {min(ratios):.1f}x / {statistics.median(ratios):.1f}x / {max(ratios):.1f}x "
          f"(min / median / max over {len(ratios)} seeds); target {args.target:g}x {verdict}")


if __name__ == "__main__":
    main()
