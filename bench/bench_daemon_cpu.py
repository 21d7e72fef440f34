"""Daemon CPU use per second of patrol.

Two figures:
1. lockstep (Figure 12 mission, obstacles, avoidance): CPU time spent inside the daemon - decoding, the
   patrol, the planner, encoding, the track log - per simulated second, the mock rover's own time excluded;
2. real time over UDP: `chaos-patrol run` as its own process against the mock rover's server for
   REAL_SECONDS, its user+system CPU seconds per wall second (asyncio, sockets and all).

    python bench/bench_daemon_cpu.py [SIM_SECONDS] [REAL_SECONDS]
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from companion.config import as_simulated, load_mission
from sitl_tests.daemon_harness import LockstepRun
from sitl_tests.mock_rover import MockRoverServer, rover_for

MISSION = "config/fig12-obstacles.toml"


def lockstep_cpu(sim_s: float) -> tuple[float, float]:
    with tempfile.TemporaryDirectory() as tmp:
        run = LockstepRun(MISSION, Path(tmp))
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


def process_cpu(real_s: float) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        text = Path(MISSION).read_text().replace('log_dir = "logs"', f'log_dir = "{tmp}/logs"')
        mission_file = Path(tmp) / "mission.toml"
        mission_file.write_text(text)
        mission = as_simulated(load_mission(MISSION), "ardupilot", Path(tmp))
        rover = rover_for(mission, "ardupilot")
        with MockRoverServer(rover, urls=["udpin:127.0.0.1:0"]) as server:
            port = server.addresses["udpin:127.0.0.1:0"][1]
            proc = subprocess.Popen([sys.executable, "-m", "companion.cli", "run", str(mission_file), "--connect",
                                     f"udpout:127.0.0.1:{port}"], stderr=subprocess.DEVNULL)
            time.sleep(8.0)  # boot, fix, engage
            ticks = os.sysconf("SC_CLK_TCK")

            def cpu_s() -> float:
                fields = Path(f"/proc/{proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
                return (int(fields[11]) + int(fields[12])) / ticks

            c0, w0 = cpu_s(), time.monotonic()
            time.sleep(real_s)
            c1, w1 = cpu_s(), time.monotonic()
            proc.terminate()
            proc.wait(timeout=20)
        return (c1 - c0) / (w1 - w0)


def main() -> None:
    sim_s = float(sys.argv[1]) if len(sys.argv) > 1 else 600.0
    real_s = float(sys.argv[2]) if len(sys.argv) > 2 else 20.0
    per_s, avoidances = lockstep_cpu(sim_s)
    print(f"lockstep, {sim_s:g} s of Figure 12 patrol ({avoidances} avoidances): daemon CPU "
          f"{per_s * 1000:.2f} ms per simulated second ({per_s * 100:.2f} % of one core at real time)")
    share = process_cpu(real_s)
    print(f"real time over UDP, {real_s:g} s: `chaos-patrol run` process CPU {share * 1000:.1f} ms per second "
          f"({share * 100:.1f} % of one core)")


if __name__ == "__main__":
    main()
