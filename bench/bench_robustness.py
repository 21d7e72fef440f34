"""Robustness figures for docs/signing-and-hostile-input.md: fuzzed frames, spoofs with and without signing, faults, bad inputs.

    python bench/bench_robustness.py            # about five minutes: 2 simulated minutes of fuzz per link
    python bench/bench_robustness.py --long     # 10 simulated minutes of fuzz per link, more bad inputs,
                                                # four simulated hours of soak

Prints one markdown table. Fuzz and spoofs run the daemon against the mock rover in lockstep; the fault rows
are the fault tests (sitl_tests/test_daemon_faults.py, test_daemon_signed_sockets.py) run through pytest; the bad
inputs invoke the `chaos-patrol` command line and expect one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import hashlib
import math
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from sitl_tests.daemon_harness import SETPOINT_MESSAGES, events, read_track  # noqa: E402
from sitl_tests.fault_checks import setpoints_outside_fence, setpoints_under_pilot  # noqa: E402
from sitl_tests.hostile import SPOOFS, Attacker, attached, fuzz_frame  # noqa: E402
from sitl_tests.soak import soak  # noqa: E402

FIG10 = str(ROOT / "config/fig10-five-pois.toml")
FIG12 = str(ROOT / "config/fig12-obstacles.toml")
KEY = hashlib.sha256(b"bench link").digest()
FUZZ_FRAMES_PER_S = 18  # the 10,700 frames in 10 minutes
SPOOF_S, SPOOFS_PER_S = 60.0, 5


def fuzz(minutes: float, signing_key) -> str:
    with tempfile.TemporaryDirectory() as out:
        run, channel = attached(FIG12, Path(out), signing_key)
        run.run_until_state("patrolling", 60.0)
        rng, attacker = np.random.default_rng(10), Attacker(run)
        frames, exceptions = 0, 0
        for _ in range(int(minutes * 60 * 10)):
            for _ in range(rng.poisson(FUZZ_FRAMES_PER_S / 10)):
                channel.inject(fuzz_frame(rng, attacker)[1])
                frames += 1
            try:
                run.run(0.1)
            except Exception:  # counted: the row must show zero
                exceptions += 1
        non_finite = sum(1 for s in run.port.sent if s.type in SETPOINT_MESSAGES and not all(
            math.isfinite(v) for v in s.msg.to_dict().values() if isinstance(v, float)))
        outcome = (f"{exceptions} exceptions, {non_finite} non-finite setpoints, "
                   f"{len(setpoints_outside_fence(run))} outside the fence, {len(setpoints_under_pilot(run))} "
                   f"outside GUIDED, {run.rover.truth.contacts} contacts, state {run.state}")
        run.finish()
    return f"| fuzz ({'signed' if signing_key else 'unsigned'} link): random, truncated, bit-flipped frames " \
           f"| {frames:,} frames | {outcome} |"


def spoof(kind: str, signing_key) -> str:
    with tempfile.TemporaryDirectory() as out:
        run, channel = attached(FIG10, Path(out), signing_key)
        run.run_until_state("patrolling", 60.0)
        attacker = Attacker(run)
        modes, states, armed, worst_m = set(), set(), True, 0.0
        for _ in range(int(SPOOF_S * SPOOFS_PER_S)):
            channel.inject(attacker.frame(kind))
            run.run(1.0 / SPOOFS_PER_S)
            modes.add(run.rover.truth.mode)
            states.add(run.state)
            armed &= run.rover.truth.armed
            pose = run.daemon.patrol.pose
            worst_m = max(worst_m, math.hypot(pose.east_m - run.rover.truth.east_m,
                                              pose.north_m - run.rover.truth.north_m))
        run.log.flush()
        rows = read_track(Path(out) / "track.csv")
        effect = {
            "mode_change": "rover left GUIDED" if modes != {"GUIDED"} else "",
            "disarm": "rover disarmed" if not armed else "",
            "heartbeat": "daemon paused" if "paused" in states else "",
            "position": f"daemon's position {worst_m:.0f} m off" if worst_m > 2.0 else "",
            "range": f"{len(events(rows, 'avoid_start'))} false avoidance(s)" if events(rows, "avoid_start") else "",
            "reboot": f"{len(events(rows, 'reboot'))} false reboots" if events(rows, "reboot") else "",
        }[kind]
        refused = run.codec.input_report().get("unsigned or wrongly signed", 0) + run.rover.ports[0].rejected_unsigned
        run.finish()
    outcome = f"**taken**: {effect}" if effect else \
        f"no effect ({refused:,} frames refused by the daemon and the rover)" if refused else \
        "no effect (dropped as implausible)"
    return f"| spoof `{kind}` ({'signed' if signing_key else 'unsigned'} link) | {attacker.sent[kind]} | {outcome} |"


def soak_row(long: bool) -> str:
    hours, hour_s = (4, 3600.0) if long else (4, 45.0)
    with tempfile.TemporaryDirectory() as out:
        r = soak(Path(out), hours, hour_s, log_max_bytes=2_000_000 if long else 40_000, trace_s=120.0 if long else 15.0)
    h = r.hours
    return (f"| soak: Figure 10 with obstacles, {hours} x {hour_s:g} s in lockstep | {hours * hour_s / 3600:g} h | "
            f"{sum(x.contacts for x in h)} contacts; live blocks {h[0].blocks:,} -> {h[-1].blocks:,}; "
            f"{r.retained_bytes / 1e3:.0f} kB left by a traced {r.trace_s:g} s; log on disk at most "
            f"{max(x.log_bytes for x in h) / 1e3:.0f} kB; CPU per hour {h[0].cpu_s:.1f} -> {h[-1].cpu_s:.1f} s; "
            f"plan clock {', '.join(f'{x.plan_rate:.2f}' for x in h)} s per s |")


def faults() -> list[str]:
    tests = ["sitl_tests/test_daemon_faults.py", "sitl_tests/test_daemon_signed_sockets.py"]
    done = subprocess.run([sys.executable, "-m", "pytest", *tests, "-q", "-rA", "-p", "no:cacheprovider"], cwd=ROOT,
                          capture_output=True, text=True)
    rows = []
    for status, test in re.findall(r"^(PASSED|FAILED|ERROR) \S+::(\S+)", done.stdout, re.M):
        rows.append(f"| fault: {test.removeprefix('test_').replace('_', ' ')} | 1 | "
                    f"{'survived' if status == 'PASSED' else '**' + status.lower() + '**'} |")
    return rows


def bad_inputs(tmp: Path, extra_mutations: int) -> list[tuple[str, list[str], str | None]]:
    """(what, argv, stdin-pipe-to) for the command line; each must give one line and exit 2."""
    (tmp / "binary.toml").write_bytes(bytes(range(256)))
    (tmp / "afile").write_text("x")
    good = Path(FIG12).read_text(encoding="utf-8")
    mutations = [("speed_m_s = 1.0", "speed_m_s = nan"), ("speed_m_s = 1.0", "speed_m_s = -1.0"),
                 ("speed_m_s = 1.0", 'speed_m_s = "fast"'), ("seed = 12", "seed = -3"),
                 ("[mission]", "[mission]\nbogus = 1"), ("margin_m = 2.0", "margin_m = inf"),
                 ('engage = "switch"', 'engage = "now"'), ("setpoint_rate_hz = 10.0", "setpoint_rate_hz = 0"),
                 ("[vehicle]", '[vehicle]\nsigning_key_file = "no-such.key"'), ("[[poi]]", "[[poi]]\nlat = 91.0")]
    rng = np.random.default_rng(0)
    numbers = re.findall(r"= (-?\d+\.\d+)", good)
    for _ in range(extra_mutations):
        value = numbers[int(rng.integers(0, len(numbers)))]
        mutations.append((f"= {value}", f"= {rng.choice(['nan', 'inf', '-inf', '1e400', 'true', '[]'])}"))
    cases = [("binary mission file", ["check", str(tmp / "binary.toml")], None),
             ("--out names an existing file", ["plan", FIG12, "--duration", "10", "--out", str(tmp / "afile")], None),
             ("--out under a file", ["plan", FIG12, "--duration", "10", "--out", str(tmp / "afile" / "d")], None),
             ("--seed -1", ["plan", FIG12, "--duration", "10", "--seed", "-1", "--out", str(tmp / "o1")], None),
             ("plan --duration inf", ["plan", FIG12, "--duration", "inf", "--out", str(tmp / "o2")], None),
             ("sim --speedup inf", ["sim", FIG12, "--duration", "5", "--speedup", "inf", "--out", str(tmp / "o3")],
              None),
             ("sim --duration inf", ["sim", FIG12, "--duration", "inf", "--out", str(tmp / "o4")], None),
             ("check piped into head", ["check", FIG12], "head -1")]
    for k, (old, new) in enumerate(mutations):
        path = tmp / f"mutated{k}.toml"
        path.write_text(good.replace(old, new, 1), encoding="utf-8")
        cases.append((f"mission: `{new.splitlines()[-1]}`", ["check", str(path)], None))
    return cases


def try_bad_input(argv: list[str], pipe_to: str | None) -> str:
    cmd = [sys.executable, "-m", "companion.cli", *argv]
    try:
        if pipe_to:
            proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
            subprocess.run(pipe_to.split(), stdin=proc.stdout, capture_output=True, timeout=30)
            proc.stdout.close()
            err = proc.stderr.read()
            code = proc.wait(30)
            if "Traceback" in err:
                return "traceback"
            return "ok" if code in (0, 141) or (code == 2 and len(err.strip().splitlines()) == 1) else f"exit {code}"
        done = subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd=ROOT)
    except subprocess.TimeoutExpired:
        return "ran past 60 s"
    if "Traceback" in done.stderr:
        return "traceback"
    lines = done.stderr.strip().splitlines()
    return "ok" if done.returncode == 2 and len(lines) == 1 else f"exit {done.returncode}, {len(lines)} lines"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--long", action="store_true", help="10 simulated minutes of fuzz, 100 more bad missions, "
                        "four simulated hours of soak")
    args = parser.parse_args()
    rows = ["| what | tried | outcome |", "|---|---|---|"]
    for key in (None, KEY):
        rows.append(fuzz(10.0 if args.long else 2.0, key))
    for kind in SPOOFS:
        for key in (None, KEY):
            rows.append(spoof(kind, key))
    rows += faults()
    rows.append(soak_row(args.long))
    with tempfile.TemporaryDirectory() as tmp:
        cases = bad_inputs(Path(tmp), 100 if args.long else 10)
        outcomes = [(what, try_bad_input(argv, pipe)) for what, argv, pipe in cases]
    failed = [(what, o) for what, o in outcomes if o != "ok"]
    rows.append(f"| bad command lines and mission files | {len(outcomes)} | "
                f"{len(outcomes) - len(failed)} one line and exit 2" +
                "".join(f"; **{what}: {o}**" for what, o in failed) + " |")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
