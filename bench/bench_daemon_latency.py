"""Latency from a DISTANCE_SENSOR arriving to the avoidance setpoint leaving the daemon. Target: < 20 ms median.

`chaos-patrol run` runs as its own process on UDP against a scripted ArduPilot (this process): heartbeat in
GUIDED and armed, a fix, the EKF origin, position and attitude at 10 Hz and a clear forward rangefinder at
10 Hz. Once the daemon streams patrol targets, one DISTANCE_SENSOR at 1.5 m is sent and the clock runs until
the first SET_POSITION_TARGET_GLOBAL_INT with the stop/turn type_mask comes back. The scripted pilot then
selects MANUAL and GUIDED again, which resumes the patrol for the next sample.

    python bench/bench_daemon_latency.py [SAMPLES]
"""

from __future__ import annotations

import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as M

from companion.adapters.ardupilot import GUIDED, MASK_POSITION_ONLY, MASK_TURN_RATE_ONLY
from companion.config import load_mission

MISSION = "config/fig12-obstacles.toml"
MANUAL = 0


class ScriptedArduPilot:
    def __init__(self):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.port = self.sock.getsockname()[1]
        self.mav = M.MAVLink(file=None, srcSystem=1, srcComponent=1)
        self.rx = M.MAVLink(file=None)
        self.rx.robust_parsing = True
        self.peer = None
        self.mode = GUIDED
        self.range_cm = 1000
        self.lock = threading.Lock()
        self.patrol_target_seen = threading.Event()
        self.stop_target_at: float | None = None
        self.stop_seen = threading.Event()
        mission = load_mission(MISSION)
        lat, lon, _ = mission.frame.to_geodetic(-3.0, 1.0)
        self.lat_e7, self.lon_e7 = round(lat * 1e7), round(lon * 1e7)
        self.boot = time.monotonic()
        self.running = True

    def ms(self) -> int:
        return int((time.monotonic() - self.boot) * 1000)

    def send(self, msg) -> None:
        if self.peer is not None:
            with self.lock:
                data = msg.pack(self.mav)
            self.sock.sendto(data, self.peer)

    def heartbeat(self) -> None:
        self.send(M.MAVLink_heartbeat_message(M.MAV_TYPE_GROUND_ROVER, M.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                              M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | M.MAV_MODE_FLAG_SAFETY_ARMED,
                                              self.mode, M.MAV_STATE_ACTIVE, 3))

    def range_message(self, cm: int):
        return M.MAVLink_distance_sensor_message(self.ms(), 20, 1200, cm, 0, 0, 0, 0, 0.17, 0.17, [0, 0, 0, 0], 0)

    def streams(self) -> None:
        last_hb = 0.0
        while self.running:
            now = time.monotonic()
            if now - last_hb >= 1.0:
                self.heartbeat()
                self.send(M.MAVLink_gps_raw_int_message(0, 3, self.lat_e7, self.lon_e7, 0, 100, 100, 0, 0, 12))
                self.send(M.MAVLink_gps_global_origin_message(self.lat_e7, self.lon_e7, 80000))
                last_hb = now
            self.send(M.MAVLink_attitude_message(self.ms(), 0, 0, 0.0, 0, 0, 0))
            self.send(M.MAVLink_global_position_int_message(self.ms(), self.lat_e7, self.lon_e7, 80000, 0, 0, 0, 0, 0))
            self.send(self.range_message(self.range_cm))
            time.sleep(0.1)

    def listen(self) -> None:
        self.sock.settimeout(0.2)
        while self.running:
            try:
                data, addr = self.sock.recvfrom(65535)
            except socket.timeout:
                continue
            arrived = time.perf_counter()
            self.peer = addr
            for msg in self.rx.parse_buffer(data) or ():
                if msg.get_type() != "SET_POSITION_TARGET_GLOBAL_INT":
                    continue
                if msg.type_mask == MASK_POSITION_ONLY:
                    self.patrol_target_seen.set()
                elif msg.type_mask == MASK_TURN_RATE_ONLY and not self.stop_seen.is_set():
                    self.stop_target_at = arrived
                    self.stop_seen.set()


def main() -> None:
    samples = int(sys.argv[1]) if len(sys.argv) > 1 else 30
    ap = ScriptedArduPilot()
    threads = [threading.Thread(target=f, daemon=True) for f in (ap.streams, ap.listen)]
    for t in threads:
        t.start()
    latencies_ms = []
    with tempfile.TemporaryDirectory() as tmp:
        text = Path(MISSION).read_text().replace('log_dir = "logs"', f'log_dir = "{tmp}/logs"')
        mission_file = Path(tmp) / "mission.toml"
        mission_file.write_text(text)
        proc = subprocess.Popen([sys.executable, "-m", "companion.cli", "run", str(mission_file), "--connect",
                                 f"udpout:127.0.0.1:{ap.port}"], stderr=subprocess.DEVNULL)
        try:
            for _ in range(samples):
                ap.range_cm = 1000
                ap.patrol_target_seen.clear()
                if not ap.patrol_target_seen.wait(20.0):
                    raise SystemExit("the daemon never streamed patrol targets")
                time.sleep(0.3)
                ap.stop_seen.clear()
                t0 = time.perf_counter()
                ap.send(ap.range_message(150))
                ap.range_cm = 150  # only after the timed message, so that the clock starts at the first return
                if not ap.stop_seen.wait(2.0):
                    raise SystemExit("no avoidance setpoint within 2 s")
                latencies_ms.append((ap.stop_target_at - t0) * 1000)
                ap.range_cm = 1000
                ap.mode = MANUAL  # the pilot takes over and gives GUIDED back: the patrol resumes
                ap.heartbeat()
                time.sleep(0.3)
                ap.mode = GUIDED
                ap.heartbeat()
        finally:
            proc.terminate()
            proc.wait(timeout=20)
            ap.running = False
    latencies_ms.sort()
    print(f"DISTANCE_SENSOR in -> avoidance setpoint out, {len(latencies_ms)} samples over UDP: median "
          f"{statistics.median(latencies_ms):.2f} ms, p90 {latencies_ms[int(0.9 * (len(latencies_ms) - 1))]:.2f} ms, "
          f"max {latencies_ms[-1]:.2f} ms (target: median < 20 ms)")


if __name__ == "__main__":
    main()
