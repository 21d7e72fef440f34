"""The yard read from the autopilot ([mission] source = "autopilot"): download, mission, and re-reads.

`YardSource` runs the mission-protocol download (companion.mission_download) against the link's records,
turns the mission and fence items into a mission document (`convert`, items -> document), fills the rest
from the mission file, writes it as `mission.toml` into a run directory and loads that file: the mission
is checked exactly as a file is, and the run directory holds the mission the patrol really used.

A download that fails (no answer, an error ack, a partial list) is said in one line and started again after
RETRY_S; until one succeeds there is no mission, so nothing patrols. Once patrolling, the yard is read again
when the autopilot announces a change in MISSION_CURRENT - PX4's mission_id and fence_id (CRC32s of its
lists), or the mission's item count (`total`), all ArduPilot announces - and every REREAD_S, for what
ArduPilot does not announce (a fence, an edit that keeps the count). A re-read that gives the same items
changes nothing; a new valid mission replaces the running one, an invalid one stops the patrol.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

from companion.config import Mission, load_mission
from companion.errors import MissionError
from companion.mission_download import MissionCurrent, YardDownload
from companion.mission_items import MissionItem
from companion.toml_text import document_text

RETRY_S = 5.0  # a failed download is started again after this long
REREAD_S = 60.0  # the yard is read again this often, for the changes ArduPilot does not announce
MISSION_FILE = "mission.toml"

Convert = Callable[..., dict]  # (mission_items, fence_items, *, source, home) -> mission document


@dataclass(frozen=True)
class YardNote:
    t_s: float
    kind: str
    detail: str


class YardSource:
    """What the daemon knows of the autopilot's yard. Records in (`receive`), records out, time passed in
    (`poll`); new missions are taken with `take_mission`, notes for the log with `take_notes`.

    `home_is_item_0`: ArduPilot's mission begins with its home, which is no POI; it becomes the conversion's
    `home` (the mission origin unless the file names one), the first read's home for every later read, so
    that re-reads keep the frame. `new_run_dir()` gives the directory each mission is written into."""

    def __init__(self, template: dict, template_path: str, convert: Convert, new_run_dir: Callable[[], Path],
                 source: str, home_is_item_0: bool):
        self._template = template
        self._template_path = template_path
        self._convert = convert
        self._new_run_dir = new_run_dir
        self._source = source
        self._home_is_item_0 = home_is_item_0
        self._home: MissionItem | None = None
        self._download: YardDownload | None = None
        self._next_start_s = -math.inf
        self._items: tuple | None = None  # (mission items, fence items) of the mission in use
        self._announced: MissionCurrent | None = None
        self._read_s = -math.inf
        self._mission: Mission | None = None
        self._new_mission: Mission | None = None
        self.failure: MissionError | None = None  # the downloaded yard broke a mission rule
        self._notes: list[YardNote] = []
        self.run_dir: Path | None = None

    # -- the daemon's side ------------------------------------------------------------------------------
    def take_mission(self) -> Mission | None:
        mission, self._new_mission = self._new_mission, None
        return mission

    def take_notes(self) -> list[YardNote]:
        notes, self._notes = self._notes, []
        return notes

    @property
    def reading(self) -> bool:
        return self._download is not None

    # -- the link's side --------------------------------------------------------------------------------
    def poll(self, now_s: float) -> list:
        if self.failure is not None:
            return []
        if self._download is None:
            due = self._next_start_s if self._mission is None else self._read_s + REREAD_S
            if now_s < due:
                return []
            return self._start(now_s, "reading the mission and fence from the autopilot" if self._mission is None
                               else f"reading the mission and fence again (every {REREAD_S:g} s)")
        return self._settle(self._download.poll(now_s), now_s)

    def receive(self, record, now_s: float) -> list:
        if isinstance(record, MissionCurrent):
            return self._announcement(record, now_s)
        if self._download is None or self.failure is not None:
            return []
        return self._settle(self._download.receive(record, now_s), now_s)

    def _announcement(self, current: MissionCurrent, now_s: float) -> list:
        before, self._announced = self._announced, current
        if self._mission is None or self._download is not None or before is None or self.failure is not None:
            return []
        changed = [what for what, old, new in (("mission_id", before.mission_id, current.mission_id),
                                               ("fence_id", before.fence_id, current.fence_id),
                                               ("total", before.total, current.total)) if old != new]
        if not changed:
            return []
        return self._start(now_s, f"the autopilot announced a changed plan (MISSION_CURRENT {', '.join(changed)}): "
                                  f"reading it again")

    def _start(self, now_s: float, why: str) -> list:
        self._notes.append(YardNote(now_s, "yard", why))
        self._download = YardDownload()
        return self._download.start(now_s)

    def _settle(self, out: list, now_s: float) -> list:
        d = self._download
        if not d.done:
            return out
        self._download = None
        self._read_s = now_s
        if d.failure is not None:
            self._next_start_s = now_s + RETRY_S
            still = "the patrol keeps to the mission read before" if self._mission is not None else \
                "not patrolling on a half-read mission"
            self._notes.append(YardNote(now_s, "yard_failed", f"{d.failure}; {still}, trying again in {RETRY_S:g} s"))
            return out
        items = (d.mission.items, d.fence.items)
        if items == self._items:
            return out
        self._use(items, now_s)
        return out

    def _use(self, items: tuple, now_s: float) -> None:
        mission_items, fence_items = items
        if self._home_is_item_0 and mission_items:
            if self._home is None:
                self._home = mission_items[0]
            mission_items = mission_items[1:]
        run_dir = self._new_run_dir()
        path = run_dir / MISSION_FILE
        try:
            document = self._document(mission_items, fence_items)
            path.write_text(document_text(document, f"The yard of {self._template_path} as read from the "
                                                    f"{self._source}: {len(mission_items)} mission "
                                                    f"item(s), {len(fence_items)} fence item(s)."), encoding="utf-8")
            mission = load_mission(path)
        except MissionError as exc:
            self.failure = exc
            self._notes.append(YardNote(now_s, "yard_invalid", str(exc)))
            return
        self._items, self.run_dir = items, run_dir
        first = self._mission is None
        self._mission = self._new_mission = mission
        self._notes.append(YardNote(now_s, "yard", f"{'read' if first else 'changed'}: {len(mission.pois)} POI(s)"
                                                   f"{', a fence' if mission.fence else ', no fence'}; mission in "
                                                   f"{path}"))

    def _document(self, mission_items: Sequence[MissionItem], fence_items: Sequence[MissionItem]) -> dict:
        """The converted yard with the file's other settings; the file's origin, if it has one, wins."""
        home = self._home if self._home_is_item_0 else None
        yard = self._convert(mission_items, fence_items, source=self._source, home=home)
        document = copy.deepcopy(self._template)
        section = document.setdefault("mission", {})
        section.pop("source", None)
        yard_section = yard.get("mission", {})
        if "origin" in yard_section and "origin" not in section:
            section["origin"] = yard_section["origin"]
        for key, value in yard.items():
            if key != "mission":
                document[key] = value
        return document
