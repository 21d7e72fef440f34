"""Obstacles declared as keep-outs against open ground: time avoiding, contacts, POI visits, visit entropy
and the 30 s forecast-error ratio (`report`'s measures), per world and frame, over seeds; and obstacles not
declared, which the rover learns (companion.learned_yard).

Each run is the daemon against the lockstep ArduPilot mock in an obstacle world (sitl_tests/obstacle_worlds.py)
for DURATION simulated seconds, the world's obstacles also declared as [[keep_out]] zones of the same shape
("declared"); the open ground is the same mission with neither obstacles nor keep-outs. boxed_in has no
obstacle to declare (its walls close round the rover wherever it is) and is left out. "learned" is the
world as it stands (no keep-outs), run twice into one log directory: the second run starts with the yard the
first learned. Its table gives the time avoiding in each half of the first run, and in the second run.

    python bench/bench_keep_outs.py [--frames skid,ackermann] [--seeds 5] [--first-seed 1] [--duration 1800]
                                    [--jobs 2] [--worlds post,box,...] [--margin M] [--grounds declared,learned]
                                    [--results runs.jsonl]

With --results, every run is appended as a JSON line when it ends and runs already there are not run again.
The table ends with each target's verdict: time avoiding <= 5 %, no contact, every POI's visits >= open
ground's minus 20 %, visit entropy and 30 s forecast ratio within 10 % of open ground's (means over seeds);
learned: the second half's time avoiding at most half the first half's, and the second run's below the
first's (both over the seeds' sums).
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from companion.commands.report import evaluate, read_path
from companion.config import load_mission
from sitl_tests.daemon_harness import read_track
from sitl_tests.obstacle_worlds import FRAMES, WORLDS, layout_for, run_world

DECLARABLE = tuple(w for w in WORLDS if WORLDS[w])
Job = tuple[str, str, str, int, float, float | None]  # world, ground, frame, seed, duration_s, margin_m


def _one(job: Job) -> dict:
    world, ground, frame, seed, duration_s, margin_m = job
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        if ground == "learned":
            return {"job": list(job), "runs": [_learning_run(world, frame, seed, duration_s, out) for _ in range(2)]}
        r = run_world(world, frame, layout_for("ardupilot", seed), seed, duration_s, out, ground=ground,
                      keep_out_margin_m=margin_m)
        report = evaluate(load_mission(out / "mission.toml"), read_path(str(out / "track.csv")))
    return {"job": list(job), "contacts": r.contacts, "avoiding": r.share_avoiding, "visits": r.visits,
            "entropy": report["entropy_rate_bits"], "forecast30": report["forecast_error_ratio"]["30"]}


def _learning_run(world: str, frame: str, seed: int, duration_s: float, out: Path) -> dict:
    """One run in the world as it stands, learning into out (where an earlier run's yard is read from)."""
    r = run_world(world, frame, layout_for("ardupilot", seed), seed, duration_s, out, ground="undeclared")
    halves = avoiding_by_half_s(read_track(out / "track.csv"), duration_s)
    return {"contacts": r.contacts, "avoiding": r.share_avoiding, "visits": r.visits, "halves_s": halves}


def avoiding_by_half_s(rows: list[dict], duration_s: float) -> list[float]:
    """Seconds spent avoiding in the first and the second half of a run, from its track rows."""
    halves = [0.0, 0.0]
    timed = [(float(r["t_s"]), r["state"]) for r in rows]
    for (t, state), (t_next, _) in zip(timed, timed[1:]):
        if state == "avoiding":
            halves[t >= duration_s / 2] += t_next - t
    return halves


def learned_table(runs: dict[tuple, dict], worlds, frames, seeds, duration_s: float) -> str:
    lines = ["| world | frame | contacts (1st run / 2nd) | 1st run: time avoiding %, first half / second half | "
             "2nd run: time avoiding % | targets |", "|---|---|---|---|---|---|"]
    half_s = duration_s / 2
    for frame in frames:
        for world in worlds:
            rs = [runs[k]["runs"] for k in runs if k[0] == world and k[1] == "learned" and k[2] == frame
                  and k[3] in seeds]
            if not rs:
                continue
            first, second = sum(r[0]["halves_s"][0] for r in rs), sum(r[0]["halves_s"][1] for r in rs)
            run1, run2 = sum(r[0]["avoiding"] for r in rs), sum(r[1]["avoiding"] for r in rs)
            fails = []
            if second > 0.5 * first:
                fails.append("second half")
            if run2 >= run1 and run1 > 0:
                fails.append("second run")
            per_seed = " ".join(f"{100 * r[0]['halves_s'][0] / half_s:.1f}/{100 * r[0]['halves_s'][1] / half_s:.1f}"
                                for r in rs)
            lines.append(f"| {world} | {frame} | {sum(r[0]['contacts'] for r in rs)} / "
                         f"{sum(r[1]['contacts'] for r in rs)} | "
                         f"{100 * first / (half_s * len(rs)):.1f} / {100 * second / (half_s * len(rs)):.1f} "
                         f"(seeds: {per_seed}) | {100 * run2 / len(rs):.1f} "
                         f"(seeds: {' '.join(format(100 * r[1]['avoiding'], '.1f') for r in rs)}) | "
                         f"{'all met' if not fails else 'missed: ' + ', '.join(fails)} |")
    return "\n".join(lines)


def _spread(values: list[float], fmt: str) -> str:
    return f"{format(statistics.mean(values), fmt)} ({format(min(values), fmt)}-{format(max(values), fmt)})"


def table(runs: dict[tuple, dict], worlds, frames, seeds) -> str:
    lines = ["| world | frame | contacts | time avoiding %, mean (min-max) | visits A / B, min (open ground's min) | "
             "visit entropy bits (open) | 30 s forecast ratio (open) | targets |", "|---|---|---|---|---|---|---|---|"]
    for frame in frames:
        open_runs = [runs[k] for k in runs if k[1] == "open" and k[2] == frame and k[3] in seeds]
        for world in worlds:
            rs = [runs[k] for k in runs if k[0] == world and k[1] == "declared" and k[2] == frame and k[3] in seeds]
            if not rs or not open_runs:
                continue
            contacts = sum(r["contacts"] for r in rs)
            avoiding = [100 * r["avoiding"] for r in rs]
            visits = {p: min(r["visits"][p] for r in rs) for p in ("A", "B")}
            open_visits = {p: min(r["visits"][p] for r in open_runs) for p in ("A", "B")}
            entropy, open_entropy = ([r["entropy"] for r in x] for x in (rs, open_runs))
            forecast, open_forecast = ([r["forecast30"] for r in x] for x in (rs, open_runs))
            fails = []
            if max(avoiding) > 5:
                fails.append("avoiding")
            if contacts:
                fails.append("contact")
            if any(visits[p] < 0.8 * open_visits[p] for p in visits):
                fails.append("visits")
            if abs(statistics.mean(entropy) / statistics.mean(open_entropy) - 1) > 0.1:
                fails.append("entropy")
            if abs(statistics.mean(forecast) / statistics.mean(open_forecast) - 1) > 0.1:
                fails.append("forecast")
            lines.append(f"| {world} | {frame} | {contacts} | {_spread(avoiding, '.1f')} | "
                         f"{visits['A']} / {visits['B']} ({open_visits['A']} / {open_visits['B']}) | "
                         f"{_spread(entropy, '.2f')} ({statistics.mean(open_entropy):.2f}) | "
                         f"{_spread(forecast, '.2f')} ({statistics.mean(open_forecast):.2f}) | "
                         f"{'all met' if not fails else 'missed: ' + ', '.join(fails)} |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--frames", default=",".join(FRAMES))
    p.add_argument("--seeds", type=int, default=5)
    p.add_argument("--first-seed", type=int, default=1)
    p.add_argument("--duration", type=float, default=1800.0)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--worlds", default=",".join(DECLARABLE))
    p.add_argument("--margin", type=float, default=None, metavar="M",
                   help="the keep-outs' margin_m (default: the fence's, 2 m in these worlds)")
    p.add_argument("--grounds", default="declared", help="declared and/or learned (open ground is run for "
                   "declared)")
    p.add_argument("--results", help="JSON-lines file of runs: appended to, and runs already in it are kept")
    args = p.parse_args()
    frames, worlds, grounds = args.frames.split(","), args.worlds.split(","), args.grounds.split(",")
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    runs: dict[tuple, dict] = {}
    if args.results and Path(args.results).exists():
        for line in Path(args.results).read_text(encoding="utf-8").splitlines():
            r = json.loads(line)
            runs[tuple(r["job"])] = r
    # Open ground first, then seed by seed: a benchmark cut short still covers every world and frame.
    jobs = [("post", "open", f, s, args.duration, None) for s in seeds for f in frames] if "declared" in grounds else []
    jobs += [(w, g, f, s, args.duration, args.margin if g == "declared" else None)
             for s in seeds for w in worlds for f in frames for g in grounds]
    todo = [j for j in jobs if j not in runs]
    with ProcessPoolExecutor(args.jobs) as pool:
        for r in pool.map(_one, todo):
            runs[tuple(r["job"])] = r
            print(json.dumps(r), flush=True)
            if args.results:
                with open(args.results, "a", encoding="utf-8") as fh:
                    fh.write(json.dumps(r) + "\n")
    wanted = {(w, g, f, s, args.duration, m) for w, g, f, s, _, m in jobs}
    kept = {k: v for k, v in runs.items() if k in wanted}
    if "declared" in grounds:
        print(table(kept, worlds, frames, seeds))
    if "learned" in grounds:
        print(learned_table(kept, worlds, frames, seeds, args.duration))


if __name__ == "__main__":
    main()
