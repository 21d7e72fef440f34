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
    """The ArduPilot codec over a byte transport."""

    def __init__(self, transport, codec):
        self.transport = transport
        self.codec = codec

    async def next_events(self, now_s) -> list:
        data = await self.transport.recv()
        return self.codec.receive(data, now_s())

    def flush(self) -> None:
        self.transport.send(self.codec.take_output())

    def heartbeat(self) -> None:
        self.transport.send(self.codec.heartbeat())

    async def close(self) -> None:
        await self.transport.close()


async def run(daemon: Daemon, link, clock, handle_signals: bool = True, duration_s: float | None = None) -> int:
    """Run until the patrol exits; returns its exit code. duration_s: ask for a clean stop after that long."""
    done = asyncio.Event()
    loop = asyncio.get_running_loop()

    def settle() -> None:
        link.flush()
        if daemon.exit_code is not None:
            done.set()

    def stop() -> None:
        daemon.shutdown(clock.now_s())
        settle()

    async def reader() -> None:
        while True:
            events = await link.next_events(clock.now_s)
            daemon.on_events(events, clock.now_s())
            settle()

    async def ticker() -> None:
        period = 1.0 / daemon.mission.vehicle.setpoint_rate_hz
        next_s = clock.now_s()
        while True:
            now = clock.now_s()
            daemon.on_tick(now)
            settle()
            next_s += period
            if next_s < clock.now_s() - period:
                next_s = clock.now_s()  # fell behind (a stall): do not burst to catch up
            await clock.sleep(next_s - clock.now_s())

    async def heartbeats() -> None:
        while True:
            link.heartbeat()
            await clock.sleep(HEARTBEAT_PERIOD_S)

    async def stop_after(seconds: float) -> None:
        await clock.sleep(seconds)
        stop()
        await asyncio.Event().wait()  # the patrol decides when it has stopped

    if handle_signals:
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop)
    tasks = [asyncio.create_task(c) for c in (reader(), ticker(), heartbeats())]
    if duration_s is not None:
        tasks.append(asyncio.create_task(stop_after(duration_s)))
    waiter = asyncio.create_task(done.wait())
    try:
        finished, _ = await asyncio.wait(tasks + [waiter], return_when=asyncio.FIRST_COMPLETED)
        for task in finished:
            if task is not waiter and task.exception() is not None:
                # A bug or a broken link inside the daemon: leave the rover braked and in HOLD if we still can.
                daemon.emergency_hold(clock.now_s())
                try:
                    link.flush()
                except Exception:  # noqa: BLE001 - the original error is the one to report
                    pass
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
