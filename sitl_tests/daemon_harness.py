"""The daemon against an in-process mock rover: lockstep (memory port, simulated clock) or real sockets.

Shared by the daemon integration tests and the daemon benchmarks.
"""

from __future__ import annotations

import asyncio
import csv
import dataclasses
import math
import socket
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion.adapters.mavlink_signing import SigningSetup
from companion.runtime import serve
from companion.runtime.clock import ScaledClock
from companion.runtime.lockstep import lockstep_daemon
from companion.config import as_simulated, load_mission
from companion.runtime.latch_store import LatchStore
from companion.runtime.learned_store import LearnedStore
from companion.signing import wall_timestamp
from companion.tracklog import TrackLog
from sitl_tests.contract import SOCKET_OFFBOARD_LOSS_S
from sitl_tests.mock_rover import MockRover, MockRoverServer, rover_for

SETPOINT_MESSAGES = ("SET_POSITION_TARGET_GLOBAL_INT", "SET_POSITION_TARGET_LOCAL_NED", "SET_ATTITUDE_TARGET")


@dataclass
class Sent:
    t_s: float
    rover_mode: str
    type: str
    msg: object = field(repr=False)


class SpyPort:
    """A memory port that also decodes what the daemon sends, stamped with the rover's time and mode."""

    def __init__(self, rover, port):
        self.rover = rover
        self.port = port
        self.parser = mavlink2.MAVLink(file=None)
        self.parser.robust_parsing = True
        self.sent: list[Sent] = []

    def send(self, data: bytes) -> None:
        for msg in self.parser.parse_buffer(data) or ():
            self.sent.append(Sent(self.rover.now_s, self.rover.truth.mode, msg.get_type(), msg))
        self.port.send(data)

    def receive(self) -> bytes:
        return self.port.receive()

    def setpoints(self, start_s: float = 0.0, end_s: float = float("inf")) -> list[Sent]:
        return [s for s in self.sent if s.type in SETPOINT_MESSAGES and start_s <= s.t_s < end_s]


class LockstepRun:
    """An ArduPilot mock rover and the daemon, advanced together on simulated time."""

    def __init__(self, mission_path: str | Path, out: Path, personality: str = "ardupilot",
                 signing_key: bytes | None = None, frame: str | None = None):
        mission = load_mission(mission_path)
        self.mission = as_simulated(mission, personality, out)
        self.rover = rover_for(self.mission, personality, frame=frame)
        if signing_key is not None:  # both ends sign, the daemon requires it
            self.rover = MockRover(dataclasses.replace(self.rover.config, signing_key=signing_key), self.rover.world)
        self.port = SpyPort(self.rover, self.rover.open_memory_port("companion"))
        self.out = out
        self.latch_store = LatchStore(out)
        self.learned_store = LearnedStore(out, self.mission.name)
        self._signing_key = signing_key
        self.codec = None  # the last daemon's codec, whose signing timestamps a restart carries on
        self._start_daemon("track.csv")

    def _start_daemon(self, log_name: str) -> None:
        self.log = TrackLog(self.out, self.mission, contacts=lambda: self.rover.truth.contacts, name=log_name,
                            contacts_at=lambda: self.rover.contact_log)
        signing = None
        if self._signing_key is not None:  # a restart signs on from where the last daemon stopped
            own = self.codec.mav.timestamps()[0] + 1 if self.codec is not None else 0
            signing = SigningSetup(self._signing_key, True, max(wall_timestamp(), own))
        self.lockstep = lockstep_daemon(self.mission, self.rover, self.log, np.random.default_rng(self.mission.seed),
                                        self.port, latch_store=self.latch_store, signing=signing,
                                        learned_store=self.learned_store)
        self.daemon = self.lockstep.daemon
        self.codec = self.daemon.adapter

    def restart_daemon(self) -> None:
        """The daemon process dies and systemd starts a new one (its log in track-restarted.csv)."""
        self.log.close()
        self._start_daemon("track-restarted.csv")

    @property
    def state(self) -> str:
        return self.daemon.patrol.state.value

    def run(self, seconds: float, until=None) -> None:
        self.lockstep.run_for(seconds, until)

    def run_until_state(self, state: str, timeout_s: float) -> None:
        self.run(timeout_s, until=lambda: self.state == state)
        assert self.state == state, f"still {self.state} after {timeout_s} s"

    def finish(self) -> dict:
        self.lockstep.shutdown()
        self.run(10.0)
        return self.log.close()

    def drive(self, script) -> object:
        """Run a script: a generator that yields (seconds, until) to wait that long (or until until()),
        acting on the rover between its waits; returns what it returns."""
        try:
            wait = next(script)
            while True:
                self.run(*wait)
                wait = script.send(None)
        except StopIteration as stop:
            return stop.value


class SocketRun:
    """A mock rover served on loopback UDP and the daemon through its real link - for PX4, mavsdk, which
    paces its own setpoint stream on the wall clock and so cannot run in lockstep - at `speedup` simulated
    seconds per wall second, for `duration_s` (the daemon stops itself then, as after SIGTERM).

    The same scripts as LockstepRun.drive, which act on the rover under the server's lock. Not repeatable
    as lockstep is: mavsdk's threads and the wall clock decide what arrives when. PX4's Offboard loss
    (COM_OF_LOSS_T) is given SOCKET_OFFBOARD_LOSS_S, as in the socket tests, so that a loaded machine that
    lets a wall-clock gap pass between two setpoints does not end the run in a failsafe."""

    POLL_S = 0.02  # wall seconds between looks at the rover while waiting

    def __init__(self, mission_path: str | Path, out: Path, duration_s: float, personality: str = "px4",
                 frame: str | None = None, speedup: float = 10.0):
        self.mission = as_simulated(load_mission(mission_path), personality, out)
        self.personality = personality
        self.rover = rover_for(self.mission, personality, frame=frame)
        if personality == "px4":
            self.rover.params["COM_OF_LOSS_T"] = SOCKET_OFFBOARD_LOSS_S
        self.out = out
        self.duration_s = duration_s
        self.speedup = speedup
        self.log = TrackLog(out, self.mission, contacts=lambda: self.rover.truth.contacts,
                            contacts_at=lambda: self.rover.contact_log)
        self.exit_code: int | None = None
        self.server: MockRoverServer | None = None
        self._daemon: asyncio.Task | None = None

    def drive(self, script) -> object:
        """Serve the rover, run the daemon for duration_s and the script beside it; returns what the script
        returns. The script's waits count simulated seconds on the rover's clock."""
        return asyncio.run(self._drive(script))

    async def _drive(self, script) -> object:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            port = s.getsockname()[1]
        if self.personality == "px4":
            urls, url = [f"udpout:127.0.0.1:{port}"], f"udpin://127.0.0.1:{port}"
        else:
            urls, url = [f"udpin:127.0.0.1:{port}"], f"udpout:127.0.0.1:{port}"
        result = None
        with MockRoverServer(self.rover, urls=urls, speedup=self.speedup) as self.server:
            self._daemon = asyncio.create_task(serve(
                self.mission, self.personality, url, self.log, np.random.default_rng(self.mission.seed),
                ScaledClock(self.speedup), handle_signals=False, duration_s=self.duration_s))
            try:
                with self.server.lock:
                    wait = next(script)
                while True:
                    await self._wait(*wait)
                    with self.server.lock:
                        wait = script.send(None)
            except StopIteration as stop:
                result = stop.value
            self.exit_code = await self._daemon
        if self.server.error is not None:
            raise self.server.error
        return result

    async def _wait(self, seconds: float, until=None) -> None:
        with self.server.lock:
            end = self.rover.now_s + seconds
        while not self._daemon.done():
            with self.server.lock:
                if self.rover.now_s >= end - 1e-9 or (until is not None and until()):
                    return
            await asyncio.sleep(self.POLL_S)

    @property
    def now_s(self) -> float:
        return self.rover.now_s

    def finish(self) -> dict:
        return self.log.close({"exit_code": self.exit_code, "speedup": self.speedup})


def driven_m(run: LockstepRun, seconds: float) -> float:
    """Path length the rover drives in the next `seconds` (measured each second), whichever way it goes."""
    length, last = 0.0, (run.rover.truth.east_m, run.rover.truth.north_m)
    for _ in range(int(seconds)):
        run.run(1.0)
        here = (run.rover.truth.east_m, run.rover.truth.north_m)
        length += math.dist(here, last)
        last = here
    return length


def read_track(path: Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


def events(rows: list[dict], prefix: str) -> list[dict]:
    return [r for r in rows if r["event"].startswith(prefix)]
