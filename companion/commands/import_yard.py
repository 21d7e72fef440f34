"""`chaos-patrol import FILE --out MISSION.toml`: a mission from a QGroundControl plan or Mission Planner files."""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

from companion.errors import MissionError, UsageError


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "import", help="write a mission file from a QGroundControl .plan or Mission Planner waypoint files",
        description="Read the yard as a ground station saved it and write a mission file: a QGroundControl "
                    ".plan (position items become POIs in order, the inclusion polygon or circle the fence, "
                    "exclusion polygons and circles keep-out zones, the planned home the origin) or a Mission "
                    "Planner waypoint file (QGC WPL 110: item 0 is the home), with Mission Planner fence and "
                    "polygon files beside it. Every other setting keeps its documented default. A bad file gets "
                    "one line naming the file, the item and the rule, exit code 2, and nothing is written.")
    p.add_argument("file", help="a .plan (JSON) or a QGC WPL 110 waypoint file")
    p.add_argument("--out", required=True, metavar="MISSION.toml", help="the mission file to write (replaced)")
    p.add_argument("--fence", metavar="FILE", help="Mission Planner fence file (.fen: return point, then the "
                   "polygon closed on its first vertex; or a QGC WPL 110 fence) or polygon file (.poly)")
    p.add_argument("--keep-out", action="append", default=[], metavar="FILE",
                   help="Mission Planner polygon file (.poly) of a keep-out zone; repeatable")
    p.add_argument("--name", help="the mission's name (default: the plan's own, else the file's name)")
    p.add_argument("--speed", type=float, metavar="M_S",
                   help="speed along the path, m/s, when the file sets none (DO_CHANGE_SPEED); default 1")
    return p


def _text(path: str) -> str:
    try:
        return Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise MissionError(path, None, f"cannot read the file ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise MissionError(path, None, "not a plan or waypoint file (not UTF-8 text)") from None


def run(args: argparse.Namespace) -> int:
    from companion.yard_files import WPL_HEADER, mission_toml, read_plan, read_points, read_waypoints

    if args.speed is not None and not args.speed > 0:
        raise UsageError(f"import: --speed: must be a speed > 0 m/s, got {args.speed:g}")
    text = _text(args.file)
    if text.lstrip().startswith(WPL_HEADER):
        yard, kind = read_waypoints(text, args.file), "Mission Planner waypoint file"
    else:
        yard, kind = read_plan(text, args.file), "QGroundControl plan"
    sources = [f"{kind} {args.file}"]
    if args.fence:
        read_points(_text(args.fence), args.fence, yard, inclusion=True, fence_file=args.fence.endswith(".fen"))
        sources.append(f"fence {args.fence}")
    for path in args.keep_out:
        read_points(_text(path), path, yard, inclusion=False, fence_file=False)
        sources.append(f"keep-out {path}")
    if args.name:
        yard.name = args.name
    if args.speed is not None and yard.speed_m_s is None:
        yard.speed_m_s = args.speed
    doc = yard.document()
    comment = [f"Imported by `chaos-patrol import` from the {', '.join(sources)}.",
               "Every setting not written here is at its documented default (`chaos-patrol schema`)."]
    _write_atomically(Path(args.out), mission_toml(doc, comment))
    print(f"wrote {args.out}: {len(doc['poi'])} POIs, {'a fence' if 'fence' in doc else 'no fence'}, "
          f"{len(doc.get('keep_out', []))} keep-out(s)")
    return 0


def _write_atomically(path: Path, text: str) -> None:
    """The whole file or none: a failure (a full disk, no such directory) leaves no half-written mission."""
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent if str(path.parent) else ".", prefix=f".{path.name}.")
    except OSError as exc:
        raise UsageError(f"import: --out: cannot write {path}: {exc.strerror}") from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except OSError as exc:
        os.unlink(tmp)
        raise UsageError(f"import: --out: cannot write {path}: {exc.strerror}") from None
