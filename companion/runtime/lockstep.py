"""Lockstep driving: the daemon and an in-process vehicle advance together on the vehicle's simulated clock.

No sockets and no wall clock, so an hour of patrol runs in as long as the arithmetic takes and every run is
repeatable. `port` is any transport-free MAVLink channel with send(bytes)/receive() -> bytes (the mock
rover's memory port); `step(dt_s)` advances the vehicle and `now_s()` reads its clock.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable

from companion.adapters.ardupilot import ArduPilotCodec
from companion.adapters.px4_codec import Px4Codec
from companion.runtime.daemon import Daemon

if TYPE_CHECKING:
    import numpy as np

    from companion.config import Mission
    from companion.tracklog import TrackLog

HEARTBEAT_PERIOD_S = 1.0


class Lockstep:
    def __init__(self, daemon: Daemon, port, step: Callable[[float], None], now_s: Callable[[], float],
                 physics_dt_s: float = 0.02, keep_streaming: Callable[[float], None] | None = None):
        self.daemon = daemon
        self.port = port
        self._step = step
        self._now_s = now_s
        self.dt_s = physics_dt_s
        self.tick_period_s = 1.0 / daemon.mission.vehicle.setpoint_rate_hz
        self._next_tick_s = now_s()
        self._next_heartbeat_s = now_s()
        self.connected = True  # False: the daemon hears nothing and its bytes go nowhere
        self._keep_streaming = keep_streaming  # PX4: what mavsdk repeats on its own timer

    def run_for(self, duration_s: float, until: Callable[[], bool] | None = None) -> None:
        """Advance duration_s of simulated time (or until `until()` or the daemon exits)."""
        end = self._now_s() + duration_s
        while self._now_s() < end - 1e-9 and self.daemon.exit_code is None:
            self.advance()
            if until is not None and until():
                return

    def advance(self) -> None:
        self._step(self.dt_s)
        self.exchange()

    def exchange(self) -> None:
        """The daemon's turn at the vehicle's time: what arrived, its heartbeat and tick, what it sends."""
        t = self._now_s()
        d, codec = self.daemon, self.daemon.adapter
        data = self.port.receive()
        if data and self.connected:
            d.on_events(codec.receive(data, t), t)
        if t >= self._next_heartbeat_s:
            self._next_heartbeat_s += HEARTBEAT_PERIOD_S
            codec.heartbeat()
        if t >= self._next_tick_s - 1e-9:
            self._next_tick_s += self.tick_period_s
            d.on_tick(t)
        if self._keep_streaming is not None:
            self._keep_streaming(t)
        self._send(codec.take_output())

    def shutdown(self) -> None:
        self.daemon.shutdown(self._now_s())
        self._send(self.daemon.adapter.take_output())

    def _send(self, data: bytes) -> None:
        if data and self.connected:
            self.port.send(data)


def lockstep_daemon(mission: Mission, rover, log: TrackLog, rng: np.random.Generator, port=None,
                    latch_store=None, signing=None, learned_store=None) -> Lockstep:
    """The daemon for the mission's autopilot and an in-process rover (the mock's interface: open_memory_port,
    step, now_s) on one simulated clock, through a memory port (or the given one); signing: a SigningSetup
    for a signed ArduPilot link; learned_store: a LearnedStore keeping the learned yard across runs. PX4 goes
    through Px4Codec, the bytes mavsdk would send."""
    port = rover.open_memory_port("companion") if port is None else port
    if mission.vehicle.autopilot == "px4":
        codec = Px4Codec(mission.frame)
        daemon = Daemon(mission, codec, log, rng, prestream=True, latch_store=latch_store,
                        learned_store=learned_store)
        return Lockstep(daemon, port, rover.step, lambda: rover.now_s, keep_streaming=codec.advance)
    codec = ArduPilotCodec.for_mission(mission, signing=signing)
    daemon = Daemon(mission, codec, log, rng, prestream=False, latch_store=latch_store,
                    learned_store=learned_store)
    return Lockstep(daemon, port, rover.step, lambda: rover.now_s)
