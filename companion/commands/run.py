"""`chaos-patrol run MISSION [--connect URL] [--autopilot ardupilot|px4]`: the on-board daemon."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from companion.mission_format import AUTOPILOTS
from companion.commands.arguments import system_id
from companion.console import LOG_LEVELS, LOGGER_NAME, configure_logging
from companion.errors import MissionError, UsageError
from companion.extras import require

logger = logging.getLogger(LOGGER_NAME)


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "run", help="patrol with a real rover: connect to the autopilot and stream setpoints",
        description="The on-board daemon: connect to the autopilot, wait for a 3-D fix and the EKF origin, take "
                    "control when allowed ([vehicle] engage, arm), patrol, turn around obstacles, and hand the "
                    "rover back in HOLD on SIGINT/SIGTERM. It logs what it does to stderr (timestamps left to "
                    "journald under systemd) and writes track.csv and summary.json under [vehicle] log_dir.")
    p.add_argument("mission", help="mission file (TOML)")
    p.add_argument("--connect", metavar="URL", help="autopilot link, instead of the mission's [vehicle] connect: "
                   "udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, serial:DEVICE:BAUD; PX4: a mavsdk URL "
                   "such as udpin://0.0.0.0:14540")
    p.add_argument("--autopilot", choices=AUTOPILOTS, help="autopilot family, instead of [vehicle] autopilot")
    p.add_argument("--system-id", type=system_id, metavar="N", help="this rover's autopilot system id, instead of "
                   "[vehicle] system_id: on a network several vehicles share, only its HEARTBEAT is taken as "
                   "the autopilot's (required with [fleet])")
    p.add_argument("--log-level", choices=LOG_LEVELS, default="info",
                   help="least severe log line shown (debug adds command acks and every plan segment)")
    p.add_argument("--quiet", action="store_true", help="only warnings and errors (same as --log-level warning)")
    return p


def check_url(autopilot: str, url: str, where: str) -> str | None:
    """A one-line reason when `url` cannot work for `autopilot`, else None."""
    if autopilot == "px4":
        if "://" not in url:
            return f"{where}: a PX4 link is a mavsdk URL such as udpin://0.0.0.0:14540, got {url!r}"
        return None
    from companion.link_url import LinkUrlError
    from companion.runtime.transport import parse_url

    try:
        parse_url(url)
    except LinkUrlError as exc:
        return f"{where}: {exc}"
    return None


def _link(args: argparse.Namespace, vehicle, mission_path) -> tuple[str, str]:
    """(autopilot, URL) from the command line or the mission, checked, with logging set up: one line and
    exit 2 for a bad URL or a missing extra, before anything connects."""
    autopilot = args.autopilot or vehicle.autopilot
    url = args.connect or vehicle.connect
    where = "--connect" if args.connect else f"{mission_path}: vehicle.connect"
    if autopilot == "px4":
        require("px4", "run with PX4")
    problem = check_url(autopilot, url, where)
    if problem:
        raise UsageError(problem)
    configure_logging("warning" if args.quiet else args.log_level)
    return autopilot, url


def run(args: argparse.Namespace) -> int:
    from companion.config import read_template

    template = read_template(args.mission)
    if template is not None:
        return _run_from_autopilot(args, *template)
    return _run_file(args)


def _run_from_autopilot(args: argparse.Namespace, data: dict, vehicle) -> int:
    """[mission] source = "autopilot": the POIs and the fence are downloaded before anything moves."""
    import dataclasses

    if args.system_id is not None:
        vehicle = dataclasses.replace(vehicle, system_id=args.system_id)
    import asyncio

    from companion.runtime import serve_yard
    from companion.runtime.clock import WallClock
    from companion.runtime.latch_store import LatchStore
    from companion.runtime.run_dirs import claim_run_dir
    from companion.runtime.sd_notify import Notifier
    from companion.runtime.supervision import Supervision
    from companion.runtime.yard import YardSource
    from companion.seeding import make_rng
    from companion.tracklog import TrackLog
    from companion.yard_items import mission_from_items

    autopilot, url = _link(args, vehicle, args.mission)
    seed = data.get("mission", {}).get("seed")
    rng, seed = make_rng(seed)
    logs: list = []

    def new_run_dir() -> Path:
        try:
            return claim_run_dir(vehicle.log_dir)
        except OSError as exc:
            raise MissionError(args.mission, "vehicle.log_dir",
                               f"cannot write {exc.filename or vehicle.log_dir}: {exc.strerror}") from None

    def open_log(mission, run_dir: Path, previous):
        if previous is not None:
            previous.close({"seed": seed, "autopilot": autopilot, "connect": url, "exit_code": 0,
                            "mission_replaced_by": str(run_dir)})
            logs.remove(previous)
        log = TrackLog(run_dir, mission)
        logs.append(log)
        logger.info("mission %r from the autopilot, seed %d, log %s", mission.name, seed, run_dir)
        return log

    yard = YardSource(data, str(args.mission), mission_from_items, new_run_dir, f"autopilot mission at {url}",
                      home_is_item_0=autopilot == "ardupilot")
    logger.info("connecting to the %s autopilot at %s; the mission and fence come from it", autopilot, url)
    code = 1
    clock = WallClock()
    try:
        code = asyncio.run(serve_yard(str(args.mission), vehicle, autopilot, url, yard, open_log, rng, clock,
                                      latch_store=LatchStore(vehicle.log_dir), learned_dir=vehicle.log_dir,
                                      supervision=Supervision(Notifier.from_environment(), clock)))
    finally:
        for log in logs:
            summary = log.close({"seed": seed, "autopilot": autopilot, "connect": url, "exit_code": code})
            logger.info("stopped: %d setpoints sent, %d avoidance(s); summary in %s", summary["setpoints_sent"],
                        summary["avoidance_events"], log.directory / "summary.json")
    return code


def with_system_id(mission, system_id: int | None):
    """The mission with --system-id as its [vehicle] system_id (a member of its fleet, if it has one); a fleet
    mission needs one or the other."""
    import dataclasses

    if system_id is None:
        if mission.fleet is not None and mission.vehicle.system_id is None:
            raise MissionError(mission.path, "vehicle.system_id", "is required with [fleet] (or `run --system-id "
                                                                  "N`): which autopilot on the fleet's network is "
                                                                  "this rover's")
        return mission
    if mission.fleet is not None and system_id not in mission.fleet.system_ids:
        raise UsageError(f"--system-id: {system_id} is not among {mission.path}'s fleet.system_ids "
                         f"{list(mission.fleet.system_ids)}")
    return dataclasses.replace(mission, vehicle=dataclasses.replace(mission.vehicle, system_id=system_id))


def _run_file(args: argparse.Namespace) -> int:
    import asyncio

    from companion.config import load_mission
    from companion.runtime import serve
    from companion.runtime.clock import WallClock
    from companion.runtime.latch_store import LatchStore
    from companion.runtime.run_dirs import claim_run_dir
    from companion.runtime.sd_notify import Notifier
    from companion.runtime.supervision import Supervision
    from companion.seeding import make_rng
    from companion.tracklog import TrackLog

    mission = with_system_id(load_mission(args.mission), args.system_id)
    autopilot, url = _link(args, mission.vehicle, mission.path)
    rng, seed = make_rng(mission.seed)
    try:
        run_dir = claim_run_dir(mission.vehicle.log_dir)
        log = TrackLog(run_dir, mission)
    except OSError as exc:
        raise MissionError(mission.path, "vehicle.log_dir",
                           f"cannot write {exc.filename or mission.vehicle.log_dir}: {exc.strerror}") from None
    logger.info("mission %r, seed %d, log %s", mission.name, seed, run_dir)
    logger.info("connecting to the %s autopilot at %s", autopilot, url)
    code = 1
    clock = WallClock()
    try:
        code = asyncio.run(serve(mission, autopilot, url, log, rng, clock,
                                 latch_store=LatchStore(mission.vehicle.log_dir),
                                 learned_dir=mission.vehicle.log_dir,
                                 supervision=Supervision(Notifier.from_environment(), clock)))
    finally:
        summary = log.close({"seed": seed, "autopilot": autopilot, "connect": url, "exit_code": code})
    logger.info("stopped: %d setpoints sent, %d avoidance(s); summary in %s", summary["setpoints_sent"],
                summary["avoidance_events"], run_dir / "summary.json")
    return code
