"""How real ArduPilot SITL's rover and the mock answer the avoidance's commands: speed steps, stops, arcs,
reverses and turns on the spot, side by side.

    python bench/bench_mock_response.py [--models rover,rover-skid]

For each SITL model (rover: Ackermann; rover-skid: skid steer) the same sequence of GUIDED targets goes to a
real SITL (sitl_tests.real_sitl) and to the mock of that frame in lockstep, at 20 Hz; the table gives the
speed 0.3, 0.6, 1 and 2 s into each step and the mean turn rate over it. The mock's ArduPilot personality
(sitl_tests/mock_rover/personality.py, `simulator`) is set from these figures.
"""

from __future__ import annotations

import argparse
import math
import tempfile
import time
from pathlib import Path

from pymavlink.dialects.v20 import ardupilotmega as M

from sitl_tests import real_sitl
from sitl_tests.mock_rover import MockRover, RoverConfig
from sitl_tests.mock_rover.client import LockstepClient

VELOCITY = 0x07 | 0x20 | 0x1C0 | 0x400 | 0x800  # heading and speed from (vx, vy)
DRIVE = 0x07 | 0x20 | 0x1C0 | 0x400  # speed and turn rate, reversing when vx < 0
TURN = 0x05FF  # turn rate alone (0: stop)
GUIDED = 15
DT_S = 0.05
# (start s, what, type_mask, vx, NED yaw rate): drive north, stop, arc left, stop, back up turning, stop, pivot left,
# stop, arc left slowly (the avoidance's arc from standing: 0.4 m/s on a 1.5 m radius), stop.
PLAN = ((0, "1 m/s from standing", VELOCITY, 1.0, 0.0), (5, "stop from 1 m/s", TURN, 0.0, 0.0),
        (8, "left arc at 1 m/s", DRIVE, 1.0, -0.67), (13, "stop from the arc", TURN, 0.0, 0.0),
        (16, "back up at 0.4 m/s", DRIVE, -0.4, 0.27), (20, "stop from backing up", TURN, 0.0, 0.0),
        (23, "turn left on the spot", TURN, 0.0, -0.79), (27, "stop turning", TURN, 0.0, 0.0),
        (30, "left arc at 0.4 m/s", DRIVE, 0.4, -0.27), (36, "stop from the slow arc", TURN, 0.0, 0.0))
END_S = 39.0


def _step_at(t_s: float):
    return [p for p in PLAN if p[0] <= t_s][-1]


def real(model: str, work: Path) -> list[tuple[float, int, float, float]]:
    """(t_s, step start, speed m/s, compass heading deg) at 20 Hz from a real SITL."""
    out = []
    with real_sitl.start_ardupilot(work, model=model) as s:
        s.command(M.MAV_CMD_DO_SET_MODE, 1, GUIDED)
        s.wait(lambda: s.watch.mode == GUIDED, 10.0, "GUIDED")
        s.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        s.wait(lambda: s.watch.armed, 10.0, "armed")
        t0 = time.monotonic()
        while (t := time.monotonic() - t0) < END_S:
            start, _, mask, vx, yaw_rate = _step_at(t)
            s.send(s.link.mav.set_position_target_global_int_send, 0, s.system_id, 1,
                   M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mask, 0, 0, 0, vx, 0, 0, 0, 0, 0, 0, yaw_rate)
            with s.lock:
                g = s.link.messages["GLOBAL_POSITION_INT"]
            out.append((t, start, math.hypot(g.vx, g.vy) / 100.0, g.hdg / 100.0))
            s.check()
            time.sleep(DT_S)
    return out


def mock(frame: str) -> list[tuple[float, int, float, float]]:
    rover = MockRover(RoverConfig(personality="ardupilot", frame=frame))
    client = LockstepClient(rover)
    client.run(8.0)
    client.command(M.MAV_CMD_DO_SET_MODE, 1, GUIDED)
    client.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
    client.run(1.0)
    out, t = [], 0.0
    while t < END_S:
        start, _, mask, vx, yaw_rate = _step_at(t)
        client.send(client.mav.set_position_target_global_int_encode(
            0, 1, 1, M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mask, 0, 0, 0, vx, 0, 0, 0, 0, 0, 0, yaw_rate))
        client.run(DT_S, dt_s=DT_S)
        t += DT_S
        truth = rover.truth
        out.append((t, start, abs(truth.speed_m_s), (90.0 - math.degrees(truth.yaw_rad)) % 360.0))
    return out


def summary(rows) -> dict[int, tuple]:
    """Per step: speed at +0.3, +0.6, +1 and +2 s and the mean turn rate (deg/s, positive = left)."""
    out = {}
    for start, *_ in PLAN:
        seg = [r for r in rows if r[1] == start]
        t0 = seg[0][0]
        speed = [min(seg, key=lambda r, dt=dt: abs(r[0] - t0 - dt))[2] for dt in (0.3, 0.6, 1.0, 2.0)]
        turned = -sum((b[3] - a[3] + 180.0) % 360.0 - 180.0 for a, b in zip(seg, seg[1:]))  # compass: cw
        out[start] = (*speed, turned / (seg[-1][0] - t0))
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--models", default="rover,rover-skid")
    args = p.parse_args()
    print("| model | step | speed +0.3 / +0.6 / +1 / +2 s, real | mock | turn rate (deg/s), real | mock |")
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for model in args.models.split(","):
            r = summary(real(model, Path(tmp)))
            m = summary(mock("ackermann" if model == "rover" else "skid"))
            for start, what, *_ in PLAN:
                fmt = lambda v: " / ".join(f"{x:.2f}" for x in v[:4])  # noqa: E731
                print(f"| {model} | {what} | {fmt(r[start])} | {fmt(m[start])} | {r[start][4]:.0f} | "
                      f"{m[start][4]:.0f} |")


if __name__ == "__main__":
    main()
