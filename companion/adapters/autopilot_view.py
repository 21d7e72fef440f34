"""What both adapters keep of the autopilot between messages, and what its reboot wipes."""

from __future__ import annotations

from companion.adapters import LinkNote
from companion.adapters.boot_clock import BootClock, BootVerdict
from companion.adapters.plausibility import InputGuard
from companion.adapters.pose_track import PoseTrack
from companion.patrol import Rebooted


class AutopilotView:
    """The fix, whether the EKF origin is set, the last NED yaw heard, the pose track for range messages, the
    input guard and the boot clock.

    A frame from another boot (time_boot_ms gone back for good) is a reboot: fix, origin and yaw are
    forgotten and the streams asked for again (`_request_streams_again`, per adapter)."""

    def __init__(self):
        self.guard = InputGuard()
        self._boot_clock = BootClock()
        self._fix_ok = False
        self._origin_known = False
        self._yaw_ned_rad: float | None = None
        self._track = PoseTrack()

    def _request_streams_again(self, now_s: float) -> None:
        raise NotImplementedError

    def use_frame(self, frame) -> None:
        """Decode positions about another mission origin from now on (a mission read from the autopilot
        anew): what was kept in the old frame is forgotten, so the first fix in the new one is no jump."""
        self.frame = frame
        self._track.forget()
        self.guard.forget_fix()

    def _check_boot(self, name: str, boot_ms, now_s: float) -> tuple[list, bool]:
        """(events, whether the frame belongs to the autopilot's running boot); boot_ms None when the
        message carries no time_boot_ms."""
        if boot_ms is None:
            return [], True
        verdict = self._boot_clock.observe(name, int(boot_ms), now_s)
        if verdict is BootVerdict.ON_CLOCK:
            return [], True
        if verdict is BootVerdict.OFF_CLOCK:
            return self.guard.drop(now_s, "time_boot_ms off the autopilot's clock"), False
        self._fix_ok = self._origin_known = False
        self._yaw_ned_rad = None
        self._track.forget()
        self.guard.forget_fix()
        self._request_streams_again(now_s)
        return [Rebooted(now_s), LinkNote(now_s, "reboot", "autopilot restarted: streams requested again")], True
