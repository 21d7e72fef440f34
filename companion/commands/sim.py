"""`chaos-patrol sim MISSION --duration S [--speedup K] [--personality ardupilot|px4] --out DIR`.

Starts the mock rover in the mission's [sim] world behind loopback sockets and runs the real daemon against
it, as it would run against an autopilot; then writes DIR/track.csv, DIR/track.png and DIR/summary.json.
There is no pilot in a simulation, so the daemon selects GUIDED/Offboard and arms by itself.
"""

from __future__ import annotations

import argparse
import dataclasses
import socket
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from companion.adapters import AUTOPILOTS
from companion.commands.arguments import make_out_dir, out_dir, positive_seconds, speedup_factor
from companion.errors import MissionError

if TYPE_CHECKING:
    from companion.config import Mission


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "sim", help="run the daemon against the mock rover in the mission's [sim] world",
        description="Run the real daemon against the bundled mock rover over loopback MAVLink, in the obstacles "
                    "of the mission's [sim] section, for S simulated seconds; the daemon selects GUIDED/Offboard "
                    "and arms by itself. Writes DIR/track.csv, DIR/track.png and DIR/summary.json.")
    p.add_argument("mission", help="mission file (TOML) with a [sim] section")
    p.add_argument("--duration", type=positive_seconds, required=True, metavar="S", help="simulated seconds of patrol")
    p.add_argument("--speedup", type=speedup_factor, default=1.0, metavar="K", help="simulated seconds per wall second "
                   "(PX4: keep it at 10 or below)")
    p.add_argument("--personality", choices=AUTOPILOTS, help="autopilot the mock plays (default: [vehicle] autopilot)")
    p.add_argument("--out", type=out_dir, required=True, metavar="DIR",
                   help="output directory (made if missing; files in it are replaced)")
    return p


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def sim_mission(mission: Mission, personality: str, out: Path) -> Mission:
    """The mission as the simulation flies it: the chosen autopilot, engaging and arming by itself."""
    vehicle = dataclasses.replace(mission.vehicle, autopilot=personality, engage="switch", arm=True, log_dir=str(out))
    return dataclasses.replace(mission, vehicle=vehicle)


def make_rover(mission: Mission, personality: str, frame: str = "skid"):
    from sitl_tests.mock_rover import Circle, MockRover, Polygon, RoverConfig, World

    # The mission's obstacles are ENU about the mission origin; the mock's world is ENU about its home.
    home = mission.sim.home
    he, hn, _ = mission.frame.to_enu(home.lat_deg, home.lon_deg)
    polygons = [Polygon([(e - he, n - hn) for e, n in p]) for p in mission.sim.polygons_enu]
    circles = [Circle(e - he, n - hn, r) for e, n, r in mission.sim.circles_enu]
    world = World(polygons + circles, home=home)
    seed = 1 if mission.seed is None else mission.seed
    config = RoverConfig(personality=personality, home=mission.sim.home, frame=frame, seed=seed,
                         sensors=mission.sim.sensors)
    return MockRover(config, world=world)


def run(args: argparse.Namespace) -> int:
    import asyncio

    from companion.config import load_mission
    from companion.console import polled_progress
    from companion.plot import plot_track
    from companion.runtime import serve
    from companion.runtime.clock import ScaledClock
    from companion.seeding import make_rng
    from companion.tracklog import TrackLog

    mission = load_mission(args.mission)
    if mission.sim is None:
        raise MissionError(mission.path, "sim", "a [sim] section (home, obstacles) is required by `chaos-patrol sim`")
    from sitl_tests.mock_rover import MockRoverServer

    personality = args.personality or mission.vehicle.autopilot
    out = make_out_dir(args.out)
    mission = sim_mission(mission, personality, out)
    rover = make_rover(mission, personality)
    if personality == "px4":
        port = _free_udp_port()
        server = MockRoverServer(rover, urls=[f"udpout:127.0.0.1:{port}"], speedup=args.speedup)
        url = f"udpin://127.0.0.1:{port}"
    else:
        server = MockRoverServer(rover, urls=["udpin:127.0.0.1:0"], speedup=args.speedup)
        url = f"udpout:127.0.0.1:{server.addresses['udpin:127.0.0.1:0'][1]}"

    def contacts() -> int:
        with server.lock:
            return rover.truth.contacts

    rng, seed = make_rng(mission.seed)
    log = TrackLog(out, mission, contacts=contacts)
    print(f"chaos-patrol: simulating {args.duration:g} s of {mission.name!r} on a mock {personality} rover at "
          f"x{args.speedup:g}, seed {seed}", file=sys.stderr)
    code = 1
    clock = ScaledClock(args.speedup)
    with server, polled_progress(args.duration, "simulating", clock.now_s):
        try:
            code = asyncio.run(serve(mission, personality, url, log, rng, clock, duration_s=args.duration))
        finally:
            summary = log.close({"seed": seed, "personality": personality, "speedup": args.speedup,
                                 "exit_code": code})
    if server.error is not None:
        raise server.error
    plot_track(out / "track.png", mission, out / "track.csv", summary)
    visits = ", ".join(f"{name} {p['visits']} (longest gap {p['longest_gap_s']:.0f} s)"
                       for name, p in summary["pois"].items())
    print(f"chaos-patrol: visits {visits}; {summary['avoidance_events']} avoidance(s), "
          f"{summary['time_avoiding_s']:.0f} s avoiding, {summary['contacts']} contact(s); wrote {out}/track.csv, "
          f"track.png, summary.json", file=sys.stderr)
    return code
