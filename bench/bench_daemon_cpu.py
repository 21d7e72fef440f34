"""The daemon's budget on a small computer: CPU and resident memory of `chaos-patrol run` at real time.

Two figures:
1. real time over UDP: `chaos-patrol run` as its own process against the mock rover's server (in this
   process) for --duration wall seconds once it patrols, its user+system CPU seconds per wall second and its
   resident memory (largest sample, and the kernel's high-water mark), beside an idle `python -c` started
   with it and sampled the same way: the interpreter's own footprint, and the floor of the measurement.
   Targets: at most 1 % of one core and 80 MB resident.
2. lockstep (--lockstep-duration > 0): CPU time spent inside the daemon - decoding, the patrol, the planner,
   encoding, the track log - per simulated second, the mock rover's own time excluded.

    python bench/bench_daemon_cpu.py [--mission FILE] [--duration 600] [--lockstep-duration 0]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from companion.config import as_simulated, load_mission
from sitl_tests.daemon_harness import LockstepRun
from sitl_tests.mock_rover import MockRoverServer, rover_for

ROOT = Path(__file__).resolve().parent.parent
MISSION = "config/open-six-pois.toml"
CPU_TARGET = 0.01  # of one core
RSS_TARGET_MB = 80.0
ENGAGE_TIMEOUT_S = 60.0
SAMPLE_S = 1.0
TICKS_PER_S = os.sysconf("SC_CLK_TCK")


class Sampled:
    """CPU seconds and resident memory of a running process, read from /proc."""

    def __init__(self, pid: int):
        self.pid = pid
        self.rss_max_mb = 0.0

    def cpu_s(self) -> float:
        fields = Path(f"/proc/{self.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / TICKS_PER_S

    def _status_mb(self, key: str) -> float:
        for line in Path(f"/proc/{self.pid}/status").read_text().splitlines():
            if line.startswith(key + ":"):
                return int(line.split()[1]) / 1024
        raise KeyError(key)

    def sample(self) -> None:
        self.rss_max_mb = max(self.rss_max_mb, self._status_mb("VmRSS"))

    def peak_mb(self) -> float:
        """The kernel's high-water mark of the resident set since the process started."""
        return self._status_mb("VmHWM")


def patrolling(run_dir: Path) -> bool:
    """The daemon's track log shows it patrolling (it writes each row as it goes)."""
    return any("patrolling" in p.read_text() for p in run_dir.glob("run-*/track.csv"))


def realtime_budget(mission_path: str, duration_s: float) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        logs = Path(tmp) / "logs"
        text = Path(mission_path).read_text().replace('log_dir = "logs"', f'log_dir = "{logs}"')
        mission_file = Path(tmp) / "mission.toml"
        mission_file.write_text(text)
        mission = as_simulated(load_mission(mission_path), "ardupilot", Path(tmp))
        rover = rover_for(mission, "ardupilot")
        with MockRoverServer(rover, urls=["udpin:127.0.0.1:0"]) as server:
            port = server.addresses["udpin:127.0.0.1:0"][1]
            daemon = subprocess.Popen([sys.executable, "-m", "companion.cli", "run", str(mission_file), "--connect",
                                       f"udpout:127.0.0.1:{port}", "--quiet"], stderr=subprocess.DEVNULL, cwd=ROOT)
            idle = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(1e9)"])
            try:
                deadline = time.monotonic() + ENGAGE_TIMEOUT_S
                while not patrolling(logs):  # boot, fix, engage
                    if time.monotonic() > deadline or daemon.poll() is not None:
                        raise SystemExit(f"the daemon did not start patrolling within {ENGAGE_TIMEOUT_S:g} s")
                    time.sleep(0.5)
                procs = {"daemon": Sampled(daemon.pid), "idle": Sampled(idle.pid)}
                c0 = {k: p.cpu_s() for k, p in procs.items()}
                w0 = time.monotonic()
                while time.monotonic() - w0 < duration_s:
                    time.sleep(min(SAMPLE_S, duration_s - (time.monotonic() - w0)))
                    for p in procs.values():
                        p.sample()
                wall = time.monotonic() - w0
                result = {k: {"cpu": (p.cpu_s() - c0[k]) / wall, "rss_mb": p.rss_max_mb, "peak_mb": p.peak_mb()}
                          for k, p in procs.items()}
            finally:
                idle.kill()
                daemon.terminate()
                daemon.wait(timeout=20)
                idle.wait()
        with server.lock:
            result["sim_s"] = rover.now_s
        result["wall_s"] = wall
        return result


def lockstep_cpu(mission_path: str, sim_s: float) -> tuple[float, int]:
    with tempfile.TemporaryDirectory() as tmp:
        run = LockstepRun(mission_path, Path(tmp))
        run.run_until_state("patrolling", 30.0)
        d, codec, port, rover = run.daemon, run.codec, run.port, run.rover
        spent = 0.0
        tick_period = 1.0 / run.mission.vehicle.setpoint_rate_hz
        next_tick = rover.now_s
        end = rover.now_s + sim_s
        while rover.now_s < end:
            rover.step(0.02)
            t = rover.now_s
            data = port.receive()
            c0 = time.process_time()
            if data:
                d.on_events(codec.receive(data, t), t)
            if t >= next_tick:
                next_tick += tick_period
                d.on_tick(t)
            out = codec.take_output()
            spent += time.process_time() - c0
            if out:
                port.send(out)
        return spent / sim_s, run.log.summary()["avoidance_events"]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--mission", default=MISSION)
    p.add_argument("--duration", type=float, default=600.0, help="wall seconds measured once the daemon patrols")
    p.add_argument("--lockstep-duration", type=float, default=0.0,
                   help="simulated seconds of the lockstep figure (0: skip it)")
    args = p.parse_args()
    r = realtime_budget(args.mission, args.duration)
    d, idle = r["daemon"], r["idle"]
    print(f"{args.mission}, {r['wall_s']:.0f} s at real time over UDP ({r['sim_s']:.0f} s on the mock's clock):")
    print(f"  chaos-patrol run: CPU {d['cpu'] * 100:.2f} % of one core, resident {d['rss_mb']:.1f} MB "
          f"(peak {d['peak_mb']:.1f} MB)")
    print(f"  idle python -c:   CPU {idle['cpu'] * 100:.2f} % of one core, resident {idle['rss_mb']:.1f} MB")
    print(f"  ratio to the idle interpreter: resident x{d['rss_mb'] / idle['rss_mb']:.1f}; CPU "
          f"{d['cpu'] * 100 - idle['cpu'] * 100:+.2f} points above it")
    cpu_ok, rss_ok = d["cpu"] <= CPU_TARGET, d["peak_mb"] <= RSS_TARGET_MB
    print(f"  targets: CPU <= {CPU_TARGET * 100:g} % {'met' if cpu_ok else 'MISSED'}, resident <= "
          f"{RSS_TARGET_MB:g} MB {'met' if rss_ok else 'MISSED'}")
    if args.lockstep_duration > 0:
        per_s, avoidances = lockstep_cpu(args.mission, args.lockstep_duration)
        print(f"lockstep, {args.lockstep_duration:g} s of {args.mission} ({avoidances} avoidances): daemon CPU "
              f"{per_s * 1000:.2f} ms per simulated second ({per_s * 100:.2f} % of one core at real time)")


if __name__ == "__main__":
    main()
