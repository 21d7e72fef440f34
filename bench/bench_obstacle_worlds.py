"""Every obstacle world, both frames, many seeds: contacts, POI visits and time avoiding, as a README table.

Each run is the daemon against the mock ArduPilot rover in lockstep (sitl_tests/obstacle_worlds.py) for
DURATION simulated seconds; the seeds cycle through the four sensor layouts (seed i carries layout i mod 4),
so every layout is in every world and frame. Runs go to a pool of JOBS processes.

    python bench/bench_obstacle_worlds.py [--seeds 20] [--first-seed 1] [--duration 1800] [--jobs 2]
                                          [--worlds post,box,...] [--results runs.jsonl]

With --results, every run is appended to the file as a JSON line as soon as it ends, and runs already in it
are not run again: an interrupted benchmark resumes where it stopped, and the table covers them all.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from sitl_tests.obstacle_worlds import FRAMES, SENSORS, STALL_LIMIT_S, WORLDS, WorldResult, run_world


def _one(args: tuple[str, str, int, float]) -> WorldResult:
    world, frame, seed, duration_s = args
    with tempfile.TemporaryDirectory() as tmp:
        return run_world(world, frame, SENSORS[seed % len(SENSORS)], seed, duration_s, Path(tmp))


def table(results: list[WorldResult], seeds: int, duration_s: float) -> str:
    lines = [f"| world | frame | contacts (sum over {seeds} seeds) | runs with contact | POI visits, min over seeds "
             f"(A / B) | time avoiding, mean (min-max) | longest stall > {STALL_LIMIT_S:.0f} s | boxed in -> resumed |",
             "|---|---|---|---|---|---|---|---|"]
    for world in WORLDS:
        for frame in FRAMES:
            rs = [r for r in results if r.world == world and r.frame == frame]
            if not rs:
                continue
            shares = [100 * r.share_avoiding for r in rs]
            visits = " / ".join(str(min(r.visits[p] for r in rs)) for p in ("A", "B"))
            stalls = sum(1 for r in rs if r.longest_stall_s > STALL_LIMIT_S)
            boxed = f"{sum(r.boxed_in for r in rs)} -> {sum(r.resumed for r in rs)}" if world == "boxed_in" else "-"
            lines.append(f"| {world} | {frame} | {sum(r.contacts for r in rs)} | "
                         f"{sum(1 for r in rs if r.contacts)} | {visits} | {sum(shares) / len(shares):.0f} % "
                         f"({min(shares):.0f}-{max(shares):.0f}) | {stalls} | {boxed} |")
    return "\n".join(lines)


def _load(path: str, duration_s: float) -> dict[tuple[str, str, int, float], WorldResult]:
    """The runs of this duration already in the results file, by job."""
    try:
        lines = open(path, encoding="utf-8").read().splitlines()
    except FileNotFoundError:
        return {}
    runs = [WorldResult(**json.loads(line)) for line in lines if line.strip()]
    return {(r.world, r.frame, r.seed, r.duration_s): r for r in runs if r.duration_s == duration_s}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--first-seed", type=int, default=1)
    p.add_argument("--duration", type=float, default=1800.0)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--worlds", default=",".join(WORLDS))
    p.add_argument("--results", help="JSON-lines file of runs: appended to, and runs already in it are kept")
    args = p.parse_args()
    worlds = args.worlds.split(",")
    # Seed-major, so that an interrupted run still covers every world and frame.
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    jobs = [(w, f, s, args.duration) for s in seeds for w in worlds for f in FRAMES]
    done = _load(args.results, args.duration) if args.results else {}
    results = [done[job] for job in jobs if job in done]
    with ProcessPoolExecutor(args.jobs) as pool:
        for r in pool.map(_one, [job for job in jobs if job not in done]):
            results.append(r)
            if args.results:
                with open(args.results, "a", encoding="utf-8") as f:
                    f.write(json.dumps(dataclasses.asdict(r)) + "\n")
            print(f"# {r.world} {r.frame} {r.sensors} seed {r.seed}: {r.contacts} contact(s), visits {r.visits}, "
                  f"{100 * r.share_avoiding:.0f} % avoiding, longest stall {r.longest_stall_s:.0f} s", flush=True)
    print(f"\n{args.duration / 60:.0f} simulated minutes per run, seeds {seeds[0]}-{seeds[-1]}, layouts cycling "
          f"{', '.join(SENSORS)}:\n")
    print(table(results, args.seeds, args.duration))


if __name__ == "__main__":
    main()
