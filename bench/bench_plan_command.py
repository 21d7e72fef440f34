"""`chaos-patrol plan` against scipy's DOP853 on the same model time, side by side in one process.

    python bench/bench_plan_command.py [--hours 24] [--mission config/fig10-five-pois.toml]

Three timings, repeated (--repeat) side by side so that a busy machine slows all three alike:
  1. the whole `plan` command: the imports it makes, timed once cold before anything else is imported, plus
     planning and writing trajectory.csv, trajectory.geojson and plan.png,
  2. the planner alone (Planner.sample over the same duration, nothing written),
  3. scipy's DOP853 (rtol 1e-6, atol 1e-9) integrating the standard Lorenz system over the model time
     (tau) the plan covered.
CPU time is the figure compared (on a shared machine the wall clock mostly measures the neighbours); the
ratios are printed for each repeat, and their best and median.
Targets: plan <= 2.5 x DOP853, planner <= 1 x DOP853.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))  # the checkout this file is in, not whichever one is installed
DOP853_RTOL = 1e-6
DOP853_ATOL = 1e-9
PLAN_TARGET = 2.5
PLANNER_TARGET = 1.0


def timed(fn):
    cpu0, wall0 = time.process_time(), time.perf_counter()
    result = fn()
    return result, time.process_time() - cpu0, time.perf_counter() - wall0


def import_plan_modules() -> None:
    """What `chaos-patrol plan` imports, cold."""
    import companion.cli  # noqa: F401
    import companion.commands.plan  # noqa: F401
    import companion.config  # noqa: F401
    import companion.console  # noqa: F401
    import companion.metrics  # noqa: F401
    import companion.planner  # noqa: F401
    import companion.plot  # noqa: F401
    import companion.trajectory_files  # noqa: F401


def plan_command(mission: str, duration_s: float, seed: int, out: Path) -> float:
    """Runs the command as `chaos-patrol plan` does and returns the model time the plan covered."""
    from companion.cli import main

    with contextlib.redirect_stdout(io.StringIO()):
        code = main(["plan", mission, "--duration", f"{duration_s:g}", "--seed", str(seed), "--out", str(out)])
    if code != 0:
        raise SystemExit(f"plan failed with exit code {code}")
    with open(out / "trajectory.csv", "rb") as fh:
        fh.seek(-4096, 2)
        last = fh.read().decode().splitlines()[-1].split(",")
    return float(last[9])  # tau


def planner_alone(mission_path: str, duration_s: float, seed: int) -> None:
    import numpy as np

    from companion.config import load_mission
    from companion.planner import Planner

    planner = Planner(load_mission(mission_path), np.random.default_rng(seed))
    for t0 in np.arange(0.0, duration_s, 60.0):
        times = t0 + np.arange(0.0, 60.0, 0.1)
        planner.sample(times)
        planner.drain_events()
        planner.forget_before(float(times[-1]))


def dop853(model_time: float) -> int:
    from scipy.integrate import solve_ivp

    def lorenz(_t, s, sigma=10.0, r=28.0, b=8.0 / 3.0):
        x, y, z = s
        return [sigma * (y - x), x * (r - z) - y, x * y - b * z]

    sol = solve_ivp(lorenz, (0.0, model_time), [1.0, 1.0, 20.0], method="DOP853", rtol=DOP853_RTOL,
                    atol=DOP853_ATOL)
    return sol.t.size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=24.0)
    parser.add_argument("--mission", default=str(ROOT / "config" / "fig10-five-pois.toml"))
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    duration_s = args.hours * 3600.0
    _, import_cpu, _ = timed(import_plan_modules)
    plan_ratios, planner_ratios = [], []
    for i in range(args.repeat):
        with tempfile.TemporaryDirectory() as tmp:
            tau, plan_cpu, plan_wall = timed(lambda: plan_command(args.mission, duration_s, args.seed, Path(tmp)))
        _, planner_cpu, _ = timed(lambda: planner_alone(args.mission, duration_s, args.seed))
        steps, ref_cpu, ref_wall = timed(lambda: dop853(tau))
        if i == 0:
            print(f"{args.hours:g} h of {Path(args.mission).name}: {tau:.0f} units of model time; DOP853 "
                  f"(rtol {DOP853_RTOL:g}, atol {DOP853_ATOL:g}) takes {steps} steps; plan's imports "
                  f"{import_cpu:.2f} s cpu")
        plan_ratios.append((import_cpu + plan_cpu) / ref_cpu)
        planner_ratios.append(planner_cpu / ref_cpu)
        print(f"repeat {i + 1}: cpu DOP853 {ref_cpu:.2f} s, plan {import_cpu + plan_cpu:.2f} s "
              f"({plan_ratios[-1]:.2f} x), planner {planner_cpu:.2f} s ({planner_ratios[-1]:.2f} x); "
              f"wall DOP853 {ref_wall:.2f} s, plan {plan_wall:.2f} s")
    for name, ratios, target in (("plan command", plan_ratios, PLAN_TARGET),
                                 ("planner alone", planner_ratios, PLANNER_TARGET)):
        best, median = min(ratios), statistics.median(ratios)
        print(f"{name:<14} {best:.2f} x DOP853 at best, {median:.2f} x median (cpu); target <= {target:g} x "
              f"-> {'met' if median <= target else 'MISSED'}")


if __name__ == "__main__":
    main()
