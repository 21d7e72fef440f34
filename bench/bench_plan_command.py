"""`chaos-patrol plan` against scipy's DOP853 on the same model time, side by side in one process.

    python bench/bench_plan_command.py [--hours 24] [--mission config/fig10-five-pois.toml]

Three timings, in this order so the first pays for its own imports as a user's run does:
  1. the whole `plan` command (imports, planning, trajectory.csv, trajectory.geojson, plan.png),
  2. the planner alone (Planner.sample over the same duration, nothing written),
  3. scipy's DOP853 (rtol 1e-6, atol 1e-9) integrating the standard Lorenz system over the model time
     (tau) the plan covered.
CPU time is the figure to compare on a shared machine; wall time is printed beside it.
Targets: plan <= 2.5 x DOP853, planner <= 1 x DOP853.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOP853_RTOL = 1e-6
DOP853_ATOL = 1e-9
PLAN_TARGET = 2.5
PLANNER_TARGET = 1.0


def timed(fn):
    cpu0, wall0 = time.process_time(), time.perf_counter()
    result = fn()
    return result, time.process_time() - cpu0, time.perf_counter() - wall0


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
    args = parser.parse_args()
    duration_s = args.hours * 3600.0
    with tempfile.TemporaryDirectory() as tmp:
        tau, plan_cpu, plan_wall = timed(lambda: plan_command(args.mission, duration_s, args.seed, Path(tmp)))
    _, planner_cpu, planner_wall = timed(lambda: planner_alone(args.mission, duration_s, args.seed))
    steps, ref_cpu, ref_wall = timed(lambda: dop853(tau))
    print(f"{args.hours:g} h of {Path(args.mission).name}: {tau:.0f} units of model time")
    print(f"DOP853 (rtol {DOP853_RTOL:g}, atol {DOP853_ATOL:g}, {steps} steps): cpu {ref_cpu:.2f} s, "
          f"wall {ref_wall:.2f} s")
    for name, cpu, wall, target in (("plan command", plan_cpu, plan_wall, PLAN_TARGET),
                                    ("planner alone", planner_cpu, planner_wall, PLANNER_TARGET)):
        ratio = cpu / ref_cpu
        print(f"{name:<14} cpu {cpu:6.2f} s, wall {wall:6.2f} s: {ratio:.2f} x DOP853 (cpu), "
              f"{wall / ref_wall:.2f} x (wall); target <= {target:g} x -> {'met' if ratio <= target else 'MISSED'}")


if __name__ == "__main__":
    main()
