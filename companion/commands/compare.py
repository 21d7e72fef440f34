"""`chaos-patrol compare MISSION --duration S --seeds K --out DIR`: every strategy and schedule on one
mission, K seeds each, in parallel processes: DIR/compare.json (`<strategy>.<metric>.{mean,min,max}`),
DIR/compare.md and DIR/compare.png (worst idleness against the 30 s forecast error, a point per strategy).

With `--dial 0,0.5,1` the variants are instead the maxent schedule at those settings of its watchfulness
dial (companion.watchfulness), `maxent + visits` and the straight-line baselines, and compare.png draws the
trade-off: worst and mean idleness against visit entropy and the 30 s forecast error, the dial's points
joined into a curve, the others as points on the same axes.

With `--rovers 1,2,3` the schedules whose draw reads the fleet (maxent) are also planned as fleets of 2 and
3 rovers (companion.fleet_plan) and measured together (report.evaluate_fleet): rows `<strategy>, K rovers`,
with each fleet's idleness over one rover's of the same seed, and a line per strategy across fleet sizes.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from typing import TYPE_CHECKING

from companion.commands.plan import make_planner
from companion.commands.report import Path2D, evaluate, evaluate_fleet
from companion.errors import MissionError
from companion.extras import require

if TYPE_CHECKING:
    from companion.config import Mission

SAMPLE_RATE_HZ = 10.0
MAX_ROVERS = 16
CHUNK_S = 60.0
# (strategy, schedule changes): the method under every schedule and cell end, then the straight-line baselines.
VARIANTS = {
    **{f"chaotic {kind}{' + visits' if end == 'visits' else ''}": ("chaotic", {"kind": kind, "cell_end": end,
                                                                               "watchfulness": None})
       for kind in ("chain", "ring", "random", "maxent") for end in ("time", "visits")},
    "tour": ("tour", {}),
    "random walk": ("random", {}),
    "maxent walk": ("maxent-walk", {}),
}
DIAL_REFERENCES = ("chaotic maxent + visits", "tour", "random walk", "maxent walk")
DIAL_VARIANT = "maxent, watchfulness "  # and the setting: a variant that --dial adds
METRICS = ("worst_idle_s", "mean_idle_s", "entropy_rate_bits", "forecast_5", "forecast_10", "forecast_30",
           "forecast_60", "coverage", "path_m", "farthest_from_poi_m", "lyapunov_per_s", "all_visited",
           "fleet_entropy_rate_bits")


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("compare", help="run every strategy and schedule on a mission over several seeds")
    p.add_argument("mission", help="mission file (TOML)")
    p.add_argument("--duration", type=float, required=True, metavar="S", help="seconds of patrol per run")
    p.add_argument("--seeds", type=int, default=10, metavar="K", help="seeds 1..K for every strategy (default 10)")
    p.add_argument("--workers", type=int, default=2, metavar="N", help="parallel processes (default 2)")
    p.add_argument("--out", required=True, metavar="DIR", help="output directory")
    p.add_argument("--dial", type=dial_levels, metavar="W,W,...",
                   help="instead of every schedule: maxent at these watchfulness settings (0 to 1), against "
                        "maxent + visits and the baselines, and the trade-off curve in compare.png")
    p.add_argument("--rovers", type=fleet_sizes, default=(1,), metavar="K,K,...",
                   help="fleet sizes: the maxent schedules are also planned as fleets of these many rovers "
                        "(default 1: one rover; docs/fleet.md)")
    return p


def dial_levels(text: str) -> tuple[float, ...]:
    """--dial: comma-separated watchfulness settings, each from 0 to 1, at least one."""
    levels = []
    for item in text.split(","):
        try:
            level = float(item)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be numbers 0 to 1 separated by commas, got {item!r}") from None
        if not 0.0 <= level <= 1.0:
            raise argparse.ArgumentTypeError(f"a watchfulness is from 0 to 1, got {item!r}")
        levels.append(float(f"{level:g}"))  # the setting its variant's name gives back
    return tuple(sorted(set(levels)))


def dial_variant(level: float) -> str:
    return f"{DIAL_VARIANT}{level:g}"


def variants_of(dial: tuple[float, ...] | None) -> list[str]:
    """The variants compare runs: every schedule and baseline, or the dial's settings and the references."""
    return list(VARIANTS) if dial is None else [dial_variant(w) for w in dial] + list(DIAL_REFERENCES)


def variant_spec(variant: str) -> tuple[str, dict]:
    """(strategy, schedule changes) of a variant of VARIANTS or of the dial, by its name (worker processes
    are handed names)."""
    if variant in VARIANTS:
        return VARIANTS[variant]
    from companion.watchfulness import Watchfulness

    level = float(variant.removeprefix(DIAL_VARIANT))
    return "chaotic", {"kind": "maxent", "cell_end": "time", "watchfulness": Watchfulness(level)}


def fleet_sizes(text: str) -> tuple[int, ...]:
    """A comma-separated list of fleet sizes, each a whole number from 1 to MAX_ROVERS."""
    try:
        sizes = sorted({int(part) for part in text.split(",")})
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be fleet sizes separated by commas, got {text!r}") from None
    if not sizes or sizes[0] < 1 or sizes[-1] > MAX_ROVERS:
        raise argparse.ArgumentTypeError(f"each fleet size must be 1 to {MAX_ROVERS}, got {text!r}")
    return tuple(sizes)


def fleet_variants(variants: list[str]) -> list[str]:
    """The variants whose draw reads the fleet: the maxent schedules of the method."""
    return [v for v in variants if variant_spec(v)[0] == "chaotic" and variant_spec(v)[1].get("kind") == "maxent"]


def row_name(variant: str, rovers: int) -> str:
    return variant if rovers == 1 else f"{variant}, {rovers} rovers"


def sample_path(planner, duration_s: float) -> Path2D:
    """The planned path at SAMPLE_RATE_HZ, asked for a minute at a time as `plan` does."""
    import numpy as np

    times = np.arange(0.0, duration_s + 1e-9, 1.0 / SAMPLE_RATE_HZ)
    east, north = [], []
    for start in np.arange(0.0, duration_s + 1e-9, CHUNK_S):
        chunk = times[(times >= start) & (times < start + CHUNK_S)]
        if chunk.size:
            rows = planner.sample(chunk)
            east.append(rows["east_m"])
            north.append(rows["north_m"])
            planner.forget_before(float(chunk[-1]))
    return Path2D(times, np.concatenate(east), np.concatenate(north))


def variant_mission(mission: Mission, variant: str) -> Mission:
    from companion.config import with_schedule

    changes = variant_spec(variant)[1]
    return with_schedule(mission, **changes) if changes else mission


def run_one(mission_path: str, variant: str, seed: int, duration_s: float) -> dict:
    import numpy as np

    from companion.config import load_mission

    mission = variant_mission(load_mission(mission_path), variant)
    planner = make_planner(mission, variant_spec(variant)[0], np.random.default_rng(seed))
    return evaluate(mission, sample_path(planner, duration_s))


def run_fleet(mission_path: str, variant: str, seed: int, duration_s: float, rovers: int) -> dict:
    """One fleet of `rovers` planned together; rover i draws from seed (seed, i), the first from seed
    itself."""
    import numpy as np

    from companion.config import load_mission
    from companion.fleet_plan import plan_fleet
    from companion.planner import Planner

    mission = variant_mission(load_mission(mission_path), variant)

    def make(i, picture, east_m, north_m):
        rng = np.random.default_rng(seed if i == 0 else (seed, i))
        return Planner(mission, rng, east_m, north_m, fleet=picture)

    paths = plan_fleet(mission, rovers, make, duration_s, SAMPLE_RATE_HZ)
    return evaluate_fleet(mission, [Path2D(p.t_s, p.east_m, p.north_m) for p in paths])


def flat(result: dict) -> dict[str, float]:
    out = {k: result[k] for k in METRICS if k in result}
    out["all_visited"] = float(result["all_visited"])
    for h, v in result["forecast_error_ratio"].items():
        out[f"forecast_{h}"] = v
    return out


def summarise(runs: list[dict]) -> dict[str, dict[str, float]]:
    import numpy as np

    rows = [flat(r) for r in runs]
    out = {}
    for key in METRICS:
        values = np.array([r[key] for r in rows if r.get(key) is not None], dtype=float)
        if values.size:
            out[key] = {"mean": round(float(values.mean()), 3), "min": round(float(values.min()), 3),
                        "max": round(float(values.max()), 3)}
    return out


def run(args: argparse.Namespace) -> int:
    require("report", "compare")
    for name, value, low in (("--duration", args.duration, 0), ("--seeds", args.seeds, 0),
                             ("--workers", args.workers, 0)):
        if not value > low:
            print(f"chaos-patrol: compare: {name}: must be > 0, got {value:g}", file=sys.stderr)
            return 2
    from companion.config import load_mission

    mission = load_mission(args.mission)
    variants = []
    for variant in variants_of(args.dial):
        try:
            variant_mission(mission, variant)
            variants.append(variant)
        except MissionError as exc:
            print(f"skipping {variant}: {exc.rule}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = {row_name(v, k): (v, k) for k in args.rovers for v in (variants if k == 1 else fleet_variants(variants))}
    results: dict[str, dict[int, dict]] = {row: {} for row in rows}
    jobs = [(row, seed) for row in rows for seed in range(1, args.seeds + 1)]
    from concurrent.futures import ProcessPoolExecutor, as_completed

    from tqdm import tqdm  # only when it runs, so that `chaos-patrol --help` stays quick

    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = {}
        for row, seed in jobs:
            variant, rovers = rows[row]
            future = (pool.submit(run_one, args.mission, variant, seed, args.duration) if rovers == 1 else
                      pool.submit(run_fleet, args.mission, variant, seed, args.duration, rovers))
            futures[future] = (row, seed)
        for future in tqdm(as_completed(futures), total=len(futures), desc="compare", unit="run",
                           disable=not sys.stderr.isatty()):
            row, seed = futures[future]
            results[row][seed] = future.result()
    summary = {row: summarise([runs[seed] for seed in sorted(runs)]) for row, runs in results.items()}
    add_fleet_ratios(summary, results, rows)
    (out / "compare.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    table = markdown_table(summary)
    fleets = [row for row, (_, k) in rows.items() if k > 1]
    if fleets:
        table += "\n" + fleet_table(summary, rows)
    (out / "compare.md").write_text(f"{mission.name}: {args.seeds} seeds of {args.duration:g} s at "
                                    f"{mission.speed_m_s:g} m/s, mean (min-max)\n\n{table}", encoding="utf-8")
    title = f"{mission.name}: {args.seeds} seeds of {args.duration:g} s"
    if args.dial is None:
        plot_compare(out / "compare.png", summary, title, rows)
    else:
        plot_trade_off(out / "compare.png", summary, args.dial, title)
    print(table)
    print(f"wrote {out / 'compare.json'}, {out / 'compare.md'}, {out / 'compare.png'}")
    return 0


def add_fleet_ratios(summary: dict, results: dict[str, dict[int, dict]], rows: dict[str, tuple[str, int]]) -> None:
    """Each fleet's worst and mean idleness over one rover's with the same seed (when one rover ran too)."""
    import numpy as np

    for row, (variant, rovers) in rows.items():
        alone = results.get(variant)
        if rovers == 1 or not alone:
            continue
        for key in ("worst_idle_s", "mean_idle_s"):
            ratios = np.array([results[row][seed][key] / alone[seed][key] for seed in results[row]
                               if seed in alone and alone[seed][key] > 0])
            if ratios.size:
                summary[row][key.replace("_s", "_ratio")] = {
                    "mean": round(float(ratios.mean()), 3), "min": round(float(ratios.min()), 3),
                    "max": round(float(ratios.max()), 3)}


def fleet_table(summary: dict, rows: dict[str, tuple[str, int]]) -> str:
    """The fleets against one rover: idleness from every rover's visits, and the least unpredictable rover."""
    lines = ["| strategy | rovers | worst idleness (s) | x one rover | mean idleness (s) | x one rover "
             "| least rover's visit entropy (bits) | fleet's visit entropy (bits) "
             "| least rover's 30 s forecast error / no skill |", "|---|---|---|---|---|---|---|---|---|"]
    for row, (variant, rovers) in sorted(rows.items(), key=lambda item: (item[1][0], item[1][1])):
        if variant not in {v for v, k in rows.values() if k > 1}:
            continue
        s = summary[row]
        lines.append(f"| {variant} | {rovers} | {_cell(s, 'worst_idle_s', '.0f')} | {_cell(s, 'worst_idle_ratio', '.2f')} "
                     f"| {_cell(s, 'mean_idle_s', '.0f')} | {_cell(s, 'mean_idle_ratio', '.2f')} "
                     f"| {_cell(s, 'entropy_rate_bits', '.2f')} | {_cell(s, 'fleet_entropy_rate_bits', '.2f')} "
                     f"| {_cell(s, 'forecast_30', '.2f')} |")
    return "\n".join(lines) + "\n"


def _cell(stats: dict, key: str, fmt: str) -> str:
    s = stats.get(key)
    if s is None:
        return "-"
    return f"{s['mean']:{fmt}} ({s['min']:{fmt}}-{s['max']:{fmt}})"


def markdown_table(summary: dict) -> str:
    lines = ["| strategy | every POI visited | worst idleness (s) | mean idleness (s) | visit entropy (bits) "
             "| 30 s forecast error / no skill | coverage | farthest from a POI (m) |",
             "|---|---|---|---|---|---|---|---|"]
    for v, s in summary.items():
        visited = f"{100 * s['all_visited']['mean']:.0f} % of runs"
        lines.append(f"| {v} | {visited} | {_cell(s, 'worst_idle_s', '.0f')} | {_cell(s, 'mean_idle_s', '.0f')} | "
                     f"{_cell(s, 'entropy_rate_bits', '.2f')} | {_cell(s, 'forecast_30', '.2f')} | "
                     f"{_cell(s, 'coverage', '.2f')} | {_cell(s, 'farthest_from_poi_m', '.0f')} |")
    return "\n".join(lines) + "\n"


def plot_compare(png: Path, summary: dict, title: str, rows: dict[str, tuple[str, int]] | None = None) -> None:
    """A point per row; a fleet's rows (`rows`: row -> (strategy, rovers)) joined by a line from one rover
    to the largest fleet, each point marked with its number of rovers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = rows or {v: (v, 1) for v in summary}
    fig, ax = plt.subplots(figsize=(9, 6))
    for row, s in summary.items():
        variant, rovers = rows[row]
        if rovers > 1:
            continue
        x, y = s["forecast_30"], s["worst_idle_s"]
        chaotic = variant_spec(variant)[0] == "chaotic"
        ax.errorbar(x["mean"], y["mean"], xerr=[[x["mean"] - x["min"]], [x["max"] - x["mean"]]],
                    yerr=[[y["mean"] - y["min"]], [y["max"] - y["mean"]]], capsize=3, label=row,
                    fmt="o" if chaotic else "s", mfc=None if chaotic else "none")
    for variant in sorted({v for v, k in rows.values() if k > 1}):
        sizes = sorted((k, row) for row, (v, k) in rows.items() if v == variant and "forecast_30" in summary[row])
        xs = [summary[row]["forecast_30"]["mean"] for _, row in sizes]
        ys = [summary[row]["worst_idle_s"]["mean"] for _, row in sizes]
        ax.plot(xs, ys, "--", lw=1, marker="D", label=f"{variant}: fleets of {', '.join(str(k) for k, _ in sizes)}")
        for (k, _), x, y in zip(sizes, xs, ys):
            ax.annotate(f"{k}", (x, y), textcoords="offset points", xytext=(5, 5), fontsize=8)
    ax.set_xlabel("30 s forecast error / no skill (higher: harder to predict)")
    ax.set_ylabel("worst idleness (s; lower: every POI watched more often)")
    ax.set_title(f"{title} (bars: min-max over seeds)", fontsize=10)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)


def plot_trade_off(png: Path, summary: dict, dial: tuple[float, ...], title: str) -> None:
    """Worst and mean idleness (rows) against visit entropy and the 30 s forecast error (columns): the dial's
    settings as a curve labelled with their watchfulness, the other variants as points."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import LogLocator, NullFormatter, ScalarFormatter

    fig, axes = plt.subplots(2, 2, figsize=(13, 9), sharex="col", sharey="row")
    curve = {dial_variant(w): w for w in dial if dial_variant(w) in summary}
    axis_labels = {"entropy_rate_bits": "visit entropy (bits; higher: next POI harder to guess)",
                   "forecast_30": "30 s forecast error / no skill (higher: harder to predict)",
                   "worst_idle_s": "worst idleness (s; lower: watched more often)",
                   "mean_idle_s": "mean idleness (s)"}
    for row, y_key in enumerate(("worst_idle_s", "mean_idle_s")):
        for col, x_key in enumerate(("entropy_rate_bits", "forecast_30")):
            ax = axes[row][col]
            # A run too short for a measure (the 30 s forecast needs minutes of past) leaves its point out.
            drawn = [v for v in summary if x_key in summary[v] and y_key in summary[v]]
            points = [(w, summary[v][x_key]["mean"], summary[v][y_key]["mean"]) for v, w in curve.items()
                      if v in drawn]
            ax.plot([x for _, x, _ in points], [y for _, _, y in points], "-", color="black", lw=1.2, zorder=1)
            for v in drawn:
                x, y = summary[v][x_key], summary[v][y_key]
                on_curve = v in curve
                ax.errorbar(x["mean"], y["mean"], xerr=[[x["mean"] - x["min"]], [x["max"] - x["mean"]]],
                            yerr=[[y["mean"] - y["min"]], [y["max"] - y["mean"]]], capsize=2, lw=0.6,
                            fmt="o" if on_curve else "s", color="black" if on_curve else None,
                            mfc=None if on_curve else "none", label=None if on_curve else v, zorder=2)
            for w, x, y in points:
                ax.annotate(f"{w:g}", (x, y), textcoords="offset points", xytext=(5, 4), fontsize=8)
            ax.set_yscale("log")  # from the tour's minute to the paper's half hour
            ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            ax.yaxis.set_major_formatter(ScalarFormatter())
            ax.yaxis.set_minor_formatter(NullFormatter())
            ax.grid(True, which="both", lw=0.3)
            if row == 1:
                ax.set_xlabel(axis_labels[x_key])
            if col == 0:
                ax.set_ylabel(axis_labels[y_key])
    axes[0][0].plot([], [], "o-", color="black", label="maxent at the watchfulness marked")
    axes[0][0].legend(fontsize=8, loc="best")
    fig.suptitle(f"{title}: watched more often (down) against harder to predict (right); bars: min-max over "
                 f"seeds", fontsize=10)
    fig.tight_layout()
    fig.savefig(png, dpi=100)
    plt.close(fig)
