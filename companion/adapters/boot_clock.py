"""Tells an autopilot reboot from the time_boot_ms its messages carry (both adapters use it).

Each message type is a stream with its own time_boot_ms, sampled and queued on its own (mavsdk hands each
type over separately), so streams are compared only with themselves. A reboot sends every stream back at
once and for good; one frame going back (a spoof, a stray packet from another vehicle, a corrupted field)
does neither: the next real frame continues where its stream was.

So a reboot is believed only when at least two streams have gone back, agree on when the new boot began,
and for CONFIRM_S no frame of any stream has continued its old boot. Frames not believed are dropped by the
adapter: those that went back while a reboot is unconfirmed, and those that jump further ahead than the time
that has passed since their stream's last frame (no clock runs ahead of time; this also keeps a spoofed huge
time_boot_ms from making every later real frame look like a reboot). Sans-IO: receipt times come in as now_s.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

SLACK_MS = 2_000.0  # sampling latency, queueing and link delay
CONFIRM_S = 1.0  # a new boot must stand this long, unrefuted, before it is believed
STREAMS_TO_CONFIRM = 2


class BootVerdict(Enum):
    ON_CLOCK = "on_clock"  # the frame belongs to the autopilot's running boot
    OFF_CLOCK = "off_clock"  # not believed: drop it
    REBOOTED = "rebooted"  # this frame confirms a reboot; it belongs to the new boot


@dataclass
class _Sample:
    boot_ms: int
    t_s: float

    def start_ms(self) -> float:
        """When the boot began, in our clock's milliseconds."""
        return self.t_s * 1000.0 - self.boot_ms


class BootClock:
    def __init__(self):
        self._last: dict[str, _Sample] = {}  # per stream, on the believed boot
        self._new: dict[str, _Sample] = {}  # per stream, on a boot not yet believed
        self._new_since_s = 0.0
        self._old_streams: set[str] = set()  # streams known when the new boot appeared: they can refute it

    def observe(self, stream: str, boot_ms: int, now_s: float) -> BootVerdict:
        sample = _Sample(boot_ms, now_s)
        last = self._last.get(stream)
        if last is None:
            self._last[stream] = sample
            if self._agrees_with_new(sample):
                return self._add_to_new(stream, sample)  # a stream first heard on the new boot backs it
            return BootVerdict.ON_CLOCK
        if boot_ms > last.boot_ms + (now_s - last.t_s) * 1000.0 + SLACK_MS:
            return BootVerdict.OFF_CLOCK
        if boot_ms >= last.boot_ms - SLACK_MS:
            if stream in self._old_streams:
                self._new.clear()  # the running boot goes on: whatever went back was not a reboot
            self._last[stream] = sample if boot_ms >= last.boot_ms else last
            return BootVerdict.ON_CLOCK
        if not self._agrees_with_new(sample):
            self._new, self._new_since_s, self._old_streams = {}, now_s, set(self._last)
        return self._add_to_new(stream, sample)

    def _agrees_with_new(self, sample: _Sample) -> bool:
        return bool(self._new) and all(abs(s.start_ms() - sample.start_ms()) <= SLACK_MS for s in self._new.values())

    def _add_to_new(self, stream: str, sample: _Sample) -> BootVerdict:
        self._new[stream] = sample
        if len(self._new) >= STREAMS_TO_CONFIRM and sample.t_s - self._new_since_s >= CONFIRM_S:
            self._last = {k: v for k, v in self._last.items() if k not in self._old_streams} | self._new
            self._new = {}
            return BootVerdict.REBOOTED
        return BootVerdict.OFF_CLOCK
