"""The asyncio shell around a Daemon: a reader, a setpoint ticker, a 1 Hz heartbeat, SIGINT/SIGTERM.

It holds no patrol logic: it moves bytes (or mavsdk calls) and time into the Daemon and stops when the
patrol says Exit. `link` is either a MavlinkLink (ArduPilot: the sans-IO codec over a Transport) or the
PX4 adapter's Px4Link; both offer `next_events(now_s)`, `flush()`, `heartbeat()` and `close()`.
"""

from __future__ import annotations

import asyncio
import signal

from companion.runtime.daemon import Daemon

HEARTBEAT_PERIOD_S = 1.0


class MavlinkLink:
    """The ArduPilot codec over a byte transport. Replies go to the source of the bytes that decoded as the
    autopilot's; `on_heartbeat` (1 Hz) and `on_close` persist what must survive a restart."""

    def __init__(self, transport, codec, on_heartbeat=None, on_close=None):
        self.transport = transport
        self.codec = codec
        self._on_heartbeat = on_heartbeat
        self._on_close = on_close

    async def next_events(self, now_s) -> list:
        data, source = await self.transport.recv()
        heard = self.codec.autopilot_frames
        events = self.codec.receive(data, now_s())
        if self.codec.autopilot_frames > heard:
            self.transport.accept_peer(source)
        return events

    def flush(self) -> None:
        self.transport.send(self.codec.take_output())

    def heartbeat(self) -> None:
        self.codec.heartbeat()
        self.flush()
        if self._on_heartbeat is not None:
            self._on_heartbeat()

    async def close(self) -> None:
        await self.transport.close()
        if self._on_close is not None:
            self._on_close()


class _Loops:
    """The shell's concurrent loops round one daemon and link, and the one way they all stop."""

    def __init__(self, daemon: Daemon, link, clock):
        self.daemon, self.link, self.clock = daemon, link, clock
        self.done = asyncio.Event()

    def settle(self) -> None:
        self.link.flush()
        if self.daemon.exit_code is not None:
            self.done.set()

    def stop(self) -> None:
        self.daemon.shutdown(self.clock.now_s())
        self.settle()

    async def reader(self) -> None:
        while True:
            events = await self.link.next_events(self.clock.now_s)
            self.daemon.on_events(events, self.clock.now_s())
            self.settle()

    async def ticker(self) -> None:
        clock = self.clock
        period = 1.0 / self.daemon.mission.vehicle.setpoint_rate_hz
        next_s = clock.now_s()
        while self.daemon.exit_code is None:  # once the patrol has exited, the log's last row is its last word
            self.daemon.on_tick(clock.now_s())
            self.settle()
            next_s += period
            if next_s < clock.now_s() - period:
                next_s = clock.now_s()  # fell behind (a stall): do not burst to catch up
            await clock.sleep(next_s - clock.now_s())

    async def heartbeats(self) -> None:
        while True:
            self.link.heartbeat()
            await self.clock.sleep(HEARTBEAT_PERIOD_S)

    async def stop_after(self, seconds: float) -> None:
        await self.clock.sleep(seconds)
        self.stop()
        await asyncio.Event().wait()  # the patrol decides when it has stopped

    def fail_safe(self) -> None:
        """A bug or a broken link inside the daemon: leave the rover braked and in HOLD if we still can."""
        self.daemon.emergency_hold(self.clock.now_s())
        try:
            self.link.flush()
        except Exception:  # noqa: BLE001 - the original error is the one to report
            pass


async def run(daemon: Daemon, link, clock, handle_signals: bool = True, duration_s: float | None = None) -> int:
    """Run until the patrol exits; returns its exit code. duration_s: ask for a clean stop after that long."""
    loops = _Loops(daemon, link, clock)
    loop = asyncio.get_running_loop()
    if handle_signals:
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, loops.stop)
    tasks = [asyncio.create_task(c) for c in (loops.reader(), loops.ticker(), loops.heartbeats())]
    if duration_s is not None:
        tasks.append(asyncio.create_task(loops.stop_after(duration_s)))
    waiter = asyncio.create_task(loops.done.wait())
    try:
        finished, _ = await asyncio.wait(tasks + [waiter], return_when=asyncio.FIRST_COMPLETED)
        for task in finished:
            if task is not waiter and task.exception() is not None:
                loops.fail_safe()
                raise task.exception()
    finally:
        waiter.cancel()
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        if handle_signals:
            for sig in (signal.SIGINT, signal.SIGTERM):
                loop.remove_signal_handler(sig)
        await link.close()
    return daemon.exit_code if daemon.exit_code is not None else 1
