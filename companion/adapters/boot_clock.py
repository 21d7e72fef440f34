"""Tells an autopilot reboot from the time_boot_ms its messages carry (both adapters use it)."""

from __future__ import annotations

REBOOT_BACKSTEP_MS = 2_000  # time_boot_ms falling by more than this means the autopilot restarted


class BootClock:
    def __init__(self):
        self._boot_ms: dict[str, int] = {}  # per message type: their samples are not taken in one order

    def rebooted(self, message_type: str, boot_ms: int) -> bool:
        """Record a message's time_boot_ms; True when it went back: the autopilot restarted."""
        went_back = boot_ms + REBOOT_BACKSTEP_MS < self._boot_ms.get(message_type, -1)
        if went_back:
            self._boot_ms = {}
        self._boot_ms[message_type] = boot_ms
        return went_back
