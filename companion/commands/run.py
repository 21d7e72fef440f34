"""`chaos-patrol run MISSION [--connect URL] [--autopilot ardupilot|px4]`: the on-board daemon."""

from __future__ import annotations

import argparse
import asyncio
import sys
import time
from pathlib import Path

from companion.config import AUTOPILOTS, load_mission
from companion.runtime import serve
from companion.runtime.clock import WallClock
from companion.runtime.latch_store import LatchStore
from companion.runtime.transport import TransportError, parse_url
from companion.seeding import make_rng
from companion.tracklog import TrackLog


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser("run", help="patrol with a real rover: connect to the autopilot and stream setpoints")
    p.add_argument("mission", help="mission file (TOML)")
    p.add_argument("--connect", metavar="URL", help="override [vehicle] connect (udpin:HOST:PORT, udpout:HOST:PORT, "
                   "tcp:HOST:PORT, serial:DEVICE:BAUD; PX4: a mavsdk URL such as udpin://0.0.0.0:14540)")
    p.add_argument("--autopilot", choices=AUTOPILOTS, help="override [vehicle] autopilot")
    return p


def check_url(autopilot: str, url: str, where: str) -> str | None:
    """A one-line reason when `url` cannot work for `autopilot`, else None."""
    if autopilot == "px4":
        if "://" not in url:
            return f"{where}: a PX4 link is a mavsdk URL such as udpin://0.0.0.0:14540, got {url!r}"
        return None
    try:
        parse_url(url)
    except TransportError as exc:
        return f"{where}: {exc}"
    return None


def run(args: argparse.Namespace) -> int:
    mission = load_mission(args.mission)
    autopilot = args.autopilot or mission.vehicle.autopilot
    url = args.connect or mission.vehicle.connect
    where = "--connect" if args.connect else f"{mission.path}: vehicle.connect"
    problem = check_url(autopilot, url, where)
    if problem:
        print(f"chaos-patrol: {problem}", file=sys.stderr)
        return 2
    rng, seed = make_rng(mission.seed)
    run_dir = Path(mission.vehicle.log_dir) / time.strftime("run-%Y%m%d-%H%M%S")
    log = TrackLog(run_dir, mission)
    print(f"chaos-patrol: {mission.name!r} on {autopilot} at {url}, seed {seed}, log {run_dir}", file=sys.stderr)
    code = 1
    try:
        code = asyncio.run(serve(mission, autopilot, url, log, rng, WallClock(),
                                 latch_store=LatchStore(mission.vehicle.log_dir)))
    finally:
        summary = log.close({"seed": seed, "autopilot": autopilot, "connect": url, "exit_code": code})
    print(f"chaos-patrol: stopped; {summary['setpoints_sent']} setpoints, {summary['avoidance_events']} avoidance(s); "
          f"summary in {run_dir / 'summary.json'}", file=sys.stderr)
    return code
