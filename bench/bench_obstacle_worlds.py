"""Every obstacle world, both frames, many seeds: contacts, POI visits and time avoiding, as the table in docs/benchmarks.md.

Each run is the daemon against the mock rover (sitl_tests/obstacle_worlds.py) for DURATION simulated
seconds, in lockstep (PX4 through companion.adapters.px4_codec, the bytes mavsdk would send); with
--speedup K over loopback UDP at K times the wall clock instead, PX4 through mavsdk itself (which paces its
setpoint stream on the wall clock, so a run takes DURATION / K wall seconds whatever the CPU; at x10 a
loaded machine's gaps stopped the rover for a stale position several times a run). The seeds cycle through the personality's four sensor layouts (seed i
carries layout i mod 4), so every layout is in every world and frame. Runs go to a pool of JOBS processes.

    python bench/bench_obstacle_worlds.py [--personality ardupilot|px4|both] [--frames skid,ackermann]
                                          [--seeds 20] [--first-seed 1] [--duration 1800] [--jobs 2]
                                          [--worlds post,box,...] [--speedup K] [--turn-radius M]
                                          [--results runs.jsonl] [--keep DIR]

With --results, every run is appended to the file as a JSON line as soon as it ends, and runs already in it
are not run again: an interrupted benchmark resumes where it stopped, and the table covers them all. With
--keep, each run's directory (mission.toml, track.csv, summary.json) is kept under DIR, a run with a
contact also gets its track.png.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import shutil
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from sitl_tests.obstacle_worlds import (FRAMES, LAYOUTS, PERSONALITIES, PX4_SPEEDUP, STALL_LIMIT_S, WORLDS, WorldResult,
                                        layout_for, run_world)

Job = tuple[str, str, str, int, float]  # personality, world, frame, seed, duration_s


def run_dir(keep: str, job: Job) -> Path:
    personality, world, frame, seed, duration_s = job
    return Path(keep) / f"{personality}-{world}-{frame}-{seed}-{duration_s:g}s"


def _one(args: tuple[Job, float, str | None, float | None]) -> WorldResult:
    job, speedup, keep, turn_radius_m = args
    personality, world, frame, seed, duration_s = job
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        r = run_world(world, frame, layout_for(personality, seed), seed, duration_s, out, personality=personality,
                      speedup=speedup, turn_radius_m=turn_radius_m)
        if keep:
            if r.contacts:
                _plot(out)
            dest = run_dir(keep, job)
            shutil.rmtree(dest, ignore_errors=True)
            shutil.copytree(out, dest)
        return r


def _plot(out: Path) -> None:
    from companion.config import load_mission
    from companion.plot import plot_track

    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    plot_track(out / "track.png", load_mission(out / "mission.toml"), out / "track.csv", summary)


def table(results: list[WorldResult], seeds: int, duration_s: float) -> str:
    lines = [f"| world | personality | frame | contacts (sum over {seeds} seeds) | runs with contact | POI visits, min "
             f"over seeds (A / B) | time avoiding, mean (min-max) | longest stall > {STALL_LIMIT_S:.0f} s | "
             f"boxed in -> resumed | longest within 1 m, holds counted (max) |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for world in WORLDS:
        for personality in PERSONALITIES:
            for frame in FRAMES:
                rs = [r for r in results if r.world == world and r.personality == personality and r.frame == frame]
                if not rs:
                    continue
                shares = [100 * r.share_avoiding for r in rs]
                visits = " / ".join(str(min(r.visits[p] for r in rs)) for p in ("A", "B"))
                stalls = sum(1 for r in rs if r.longest_stall_s > STALL_LIMIT_S)
                boxed = f"{sum(r.boxed_in for r in rs)} -> {sum(r.resumed for r in rs)}"
                lines.append(f"| {world} | {personality} | {frame} | {sum(r.contacts for r in rs)} | "
                             f"{sum(1 for r in rs if r.contacts)} | {visits} | {sum(shares) / len(shares):.0f} % "
                             f"({min(shares):.0f}-{max(shares):.0f}) | {stalls} | {boxed} | "
                             f"{max(r.longest_still_s for r in rs):.0f} s |")
    return "\n".join(lines)


def contact_lines(results: list[WorldResult]) -> list[str]:
    """One line per contact: the run, when, where the rover stood and which obstacle it touched."""
    out = []
    for r in results:
        for c in r.contacts_at:
            at = "after the last row" if c["t_s"] is None else f"t = {c['t_s']:.1f} s"
            out.append(f"# contact: {r.personality} {r.world} {r.frame} {r.sensors} seed {r.seed}, {at}, obstacle "
                       f"{c['obstacle']} ({c['kind']}) at ({c['east_m']:.2f}, {c['north_m']:.2f})")
    return out


def _load(path: str, duration_s: float) -> dict[Job, WorldResult]:
    """The runs of this duration already in the results file, by job."""
    try:
        lines = open(path, encoding="utf-8").read().splitlines()
    except FileNotFoundError:
        return {}
    runs = [WorldResult(**json.loads(line)) for line in lines if line.strip()]
    return {(r.personality, r.world, r.frame, r.seed, r.duration_s): r for r in runs if r.duration_s == duration_s}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--personality", choices=PERSONALITIES + ("both",), default="ardupilot",
                   help="the autopilot the mock plays (default ardupilot)")
    p.add_argument("--frames", default=",".join(FRAMES), help="comma-separated: skid, ackermann (default both)")
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--first-seed", type=int, default=1)
    p.add_argument("--duration", type=float, default=1800.0)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--worlds", default=",".join(WORLDS))
    p.add_argument("--speedup", type=float, metavar="K",
                   help=f"over loopback UDP at K times the wall clock instead of lockstep, PX4 through mavsdk "
                        f"(x{PX4_SPEEDUP:g} is what a loaded machine keeps up with)")
    p.add_argument("--turn-radius", type=float, metavar="M",
                   help="[vehicle] turn_radius_m of the missions (default: the mission format's)")
    p.add_argument("--results", help="JSON-lines file of runs: appended to, and runs already in it are kept")
    p.add_argument("--keep", metavar="DIR", help="keep each run's directory under DIR (track.png for a contact)")
    args = p.parse_args()
    worlds = args.worlds.split(",")
    frames = args.frames.split(",")
    personalities = PERSONALITIES if args.personality == "both" else (args.personality,)
    for name, given, known in (("--worlds", worlds, WORLDS), ("--frames", frames, FRAMES)):
        if not set(given) <= set(known):
            p.error(f"{name}: one of {', '.join(known)}, got {', '.join(sorted(set(given) - set(known)))}")
    # Seed-major, so that an interrupted run still covers every world and frame.
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    jobs = [(pers, w, f, s, args.duration) for s in seeds for pers in personalities for w in worlds for f in frames]
    done = _load(args.results, args.duration) if args.results else {}
    results = [done[job] for job in jobs if job in done]
    with ProcessPoolExecutor(args.jobs) as pool:
        for r in pool.map(_one, [(job, args.speedup, args.keep, args.turn_radius) for job in jobs if job not in done]):
            results.append(r)
            if args.results:
                with open(args.results, "a", encoding="utf-8") as f:
                    f.write(json.dumps(dataclasses.asdict(r)) + "\n")
            lost = f", {r.out_of_control_s:.0f} s paused or without a link" if r.out_of_control_s >= 0.5 else ""
            lost += f", {r.stale_positions} stop(s) for a stale position" if r.stale_positions else ""
            print(f"# {r.personality} {r.world} {r.frame} {r.sensors} seed {r.seed}: {r.contacts} contact(s), visits "
                  f"{r.visits}, {100 * r.share_avoiding:.0f} % avoiding, longest stall {r.longest_stall_s:.0f} s, "
                  f"{r.boxed_in} hold(s), longest within 1 m {r.longest_still_s:.0f} s{lost}", flush=True)
    for pers in personalities:
        layouts = LAYOUTS[pers]
        cycle = ", ".join(f"{layouts[s % len(layouts)]} on seed {s}" for s in list(seeds)[:len(layouts)])
        print(f"\n{pers}: {args.duration / 60:.0f} simulated minutes per run, seeds {seeds[0]}-{seeds[-1]}, layouts "
              f"cycling ({cycle}, ...)" + (f"; over loopback UDP at x{args.speedup:g}" if args.speedup
                                          else "; in lockstep"))
    print()
    print(table(results, args.seeds, args.duration))
    stale = [r for r in results if r.stale_positions]
    if stale:
        print(f"\n{len(stale)} run(s) stopped {sum(r.stale_positions for r in stale)} time(s) for a position stream "
              f"gone stale (a gap in the wall clock over sockets, not the avoidance): a lower --speedup avoids them")
    lines = contact_lines(results)
    if lines:
        print()
        print("\n".join(lines))


if __name__ == "__main__":
    main()
