"""The asyncio shell around a Daemon: a reader, a setpoint ticker, a 1 Hz heartbeat, SIGINT/SIGTERM.

It holds no patrol logic: it moves bytes (or mavsdk calls) and time into the Daemon and stops when the
patrol says Exit. `link` is either a MavlinkLink (ArduPilot: the sans-IO codec over a Transport) or the
PX4 adapter's Px4Link; both offer `next_events(now_s)`, `flush()`, `heartbeat()` and `close()`.
"""

from __future__ import annotations

import asyncio
import signal

from companion.errors import MissionError
from companion.mission_download import MissionAck, MissionCount, MissionCurrent
from companion.mission_items import MissionItem
from companion.runtime.daemon import Daemon
from companion.runtime.status import log_event
from companion.runtime.supervision import CONTROL_LOOP, LINK_READER, Supervision

HEARTBEAT_PERIOD_S = 1.0
READING_YARD = "reading the mission and fence from the autopilot"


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

    def send_mission(self, records) -> None:
        for record in records:
            self.codec.send_mission(record)
        if records:
            self.codec.request_mission_current()
        self.flush()

    def heartbeat(self) -> None:
        self.codec.heartbeat()
        self.flush()
        if self._on_heartbeat is not None:
            self._on_heartbeat()

    async def close(self) -> None:
        await self.transport.close()
        if self._on_close is not None:
            self._on_close()


MISSION_RECORDS = (MissionCount, MissionItem, MissionAck, MissionCurrent)


class _Loops:
    """The shell's concurrent loops round one daemon and link, and the one way they all stop. With a yard
    (companion.runtime.yard) the daemon is made from the mission it reads, and made anew when it changes;
    until the first mission is read there is no daemon, and nothing but heartbeats goes out."""

    def __init__(self, daemon: Daemon | None, link, clock, supervision: Supervision, yard=None, make_daemon=None,
                 period_s: float = 0.1):
        self.daemon, self.link, self.clock, self.supervision = daemon, link, clock, supervision
        self.yard, self.make_daemon, self.period_s = yard, make_daemon, period_s
        self.done = asyncio.Event()
        self.exit_code: int | None = None  # set when the shell decides the code (the yard went wrong)

    def settle(self) -> None:
        self.link.flush()
        if self.daemon is not None and self.daemon.exit_code is not None:
            self.done.set()

    def stop(self) -> None:
        self.supervision.stopping()
        if self.daemon is None:
            self.exit_code = 0
            self.done.set()
            return
        self.daemon.shutdown(self.clock.now_s())
        self.settle()

    async def reader(self) -> None:
        while True:
            with self.supervision.waiting(LINK_READER):
                events = await self.link.next_events(self.clock.now_s)
            now_s = self.clock.now_s()
            if self.yard is not None:
                self.link.send_mission([out for e in events if isinstance(e, MISSION_RECORDS)
                                        for out in self.yard.receive(e, now_s)])
                events = [e for e in events if not isinstance(e, MISSION_RECORDS)]
                self.follow_yard(now_s)
            if self.daemon is not None:
                self.daemon.on_events(events, now_s)
            self.settle()

    def follow_yard(self, now_s: float) -> None:
        """Log what the yard says, start the daemon on its first mission, hand over to a changed one, and
        stop on one that breaks the mission rules (exit 2)."""
        yard = self.yard
        for note in yard.take_notes():
            if self.daemon is not None:
                self.daemon.note(note.t_s, note.kind, note.detail)
            else:
                log_event(note.kind, note.detail)
        if yard.failure is not None:
            if self.daemon is None:
                raise yard.failure
            if self.exit_code is None:
                self.exit_code = 2
                self.daemon.shutdown(now_s)
            return
        mission = yard.take_mission()
        if mission is None:
            return
        if self.daemon is not None:
            self.daemon.brake(now_s)
            self.link.flush()
        self.daemon = self.make_daemon(mission, yard.run_dir, self.daemon)

    async def ticker(self) -> None:
        clock = self.clock
        period = self.period_s if self.daemon is None else 1.0 / self.daemon.mission.vehicle.setpoint_rate_hz
        next_s = clock.now_s()
        while self.daemon is None or self.daemon.exit_code is None:  # once the patrol has exited, the log's last row is its last word
            if self.yard is not None:
                self.link.send_mission(self.yard.poll(clock.now_s()))
                self.follow_yard(clock.now_s())
            now_s = clock.now_s()
            if self.daemon is not None:
                self.daemon.on_tick(now_s)
            self.settle()
            self.supervision.beat(CONTROL_LOOP)
            if self.daemon is not None:
                self.supervision.on_tick(now_s, self.daemon.patrol.status, self.daemon.log.summary)
            else:
                self.supervision.say(READING_YARD)
            if self.done.is_set():
                break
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
        if self.daemon is None:
            return
        self.daemon.emergency_hold(self.clock.now_s())
        try:
            self.link.flush()
        except Exception:  # noqa: BLE001 - the original error is the one to report
            pass


async def run(daemon: Daemon | None, link, clock, handle_signals: bool = True, duration_s: float | None = None,
              yard=None, make_daemon=None, period_s: float = 0.1, supervision: Supervision | None = None) -> int:
    """Run until the patrol exits; returns its exit code. duration_s: ask for a clean stop after that long.
    With a yard, `daemon` is None and make_daemon(mission, run_dir, previous daemon or None) makes each one;
    a first yard that breaks the mission rules raises its MissionError before anything has moved.
    supervision: what systemd is told (None: nothing)."""
    supervision = supervision or Supervision(None, clock)
    loops = _Loops(daemon, link, clock, supervision, yard, make_daemon, period_s)
    loop = asyncio.get_running_loop()
    if handle_signals:
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, loops.stop)
    tasks = [asyncio.create_task(c) for c in (loops.reader(), loops.ticker(), loops.heartbeats())]
    if duration_s is not None:
        tasks.append(asyncio.create_task(loops.stop_after(duration_s)))
    waiter = asyncio.create_task(loops.done.wait())
    supervision.start()
    try:
        finished, _ = await asyncio.wait(tasks + [waiter], return_when=asyncio.FIRST_COMPLETED)
        for task in finished:
            if task is not waiter and task.exception() is not None:
                if isinstance(task.exception(), MissionError) and loops.daemon is None:
                    raise task.exception()  # the first yard read is no mission: nothing has moved
                loops.fail_safe()
                raise task.exception()
    finally:
        supervision.stop()
        waiter.cancel()
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        if handle_signals:
            for sig in (signal.SIGINT, signal.SIGTERM):
                loop.remove_signal_handler(sig)
        await link.close()
    if loops.exit_code is not None:
        return loops.exit_code
    return loops.daemon.exit_code if loops.daemon.exit_code is not None else 1
