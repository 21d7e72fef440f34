"""`mock-rover`: run the mock rover on sockets until SIGINT/SIGTERM, for a ground station to watch."""

from __future__ import annotations

import argparse
import hashlib
import signal
import sys
import threading

from companion.config import SimSpec, load_sim_world
from companion.errors import MissionError
from geo.enu import GeoPoint

from .config import RoverConfig
from .rover import MockRover
from .server import MockRoverServer, parse_url
from .world import World


def _home(text: str) -> tuple[GeoPoint, float]:
    parts = text.split(",")
    if not 2 <= len(parts) <= 4:
        raise argparse.ArgumentTypeError("expected LAT,LON[,ALT,HDG]")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError("LAT,LON[,ALT,HDG] must be numbers") from None
    lat, lon = values[0], values[1]
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise argparse.ArgumentTypeError("latitude/longitude out of range")
    alt = values[2] if len(values) > 2 else 0.0
    hdg = values[3] if len(values) > 3 else 0.0
    return GeoPoint(lat, lon, alt), hdg


def _url(text: str) -> str:
    try:
        parse_url(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _key(text: str) -> bytes:
    # The same derivation as MAVProxy's `signing setup PASSPHRASE`: SHA-256 of the passphrase.
    return hashlib.sha256(text.encode()).digest()


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="mock-rover", description=__doc__)
    p.add_argument("--personality", choices=("ardupilot", "px4"), default="ardupilot")
    p.add_argument("--home", type=_home, default=None, metavar="LAT,LON[,ALT,HDG]",
                   help="boot location (default: the world file's sim.home, else ArduPilot SITL's CMAC)")
    p.add_argument("--world", metavar="FILE",
                   help="TOML with obstacles: a mission file's [sim] table or the same keys at top level")
    p.add_argument("--frame", choices=("skid", "ackermann"), default=None,
                   help=f"steering (default: the world file's sim.frame, else {SimSpec.frame})")
    p.add_argument("--speedup", type=float, default=1.0, help="simulated seconds per wall second")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--sysid", type=int, default=1)
    p.add_argument("--signing-passphrase", metavar="TEXT", help="enable MAVLink 2 signing with sha256(TEXT) as key")
    p.add_argument("--out", action="append", type=_url, required=True, metavar="URL",
                   help="udpout:HOST:PORT, udpin:HOST:PORT or tcpin:HOST:PORT; repeat for several ground stations")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if not args.speedup > 0:
        print("mock-rover: --speedup must be positive", file=sys.stderr)
        return 2
    world, frame = World(), SimSpec.frame
    if args.world:
        try:
            sim, origin = load_sim_world(args.world, RoverConfig().home)
            world = World.from_sim(sim, origin)
        except (MissionError, ValueError) as exc:
            print(f"mock-rover: {exc}", file=sys.stderr)
            return 2
        frame = sim.frame
    home, heading = args.home if args.home else (world.home or RoverConfig().home, 0.0)
    config = RoverConfig(personality=args.personality, home=home, heading_deg=heading, frame=args.frame or frame,
                         seed=args.seed, system_id=args.sysid,
                         signing_key=_key(args.signing_passphrase) if args.signing_passphrase else None)
    rover = MockRover(config, world)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        server = MockRoverServer(rover, args.out, speedup=args.speedup)
    except OSError as exc:
        print(f"mock-rover: cannot open sockets: {exc}", file=sys.stderr)
        return 1
    with server:
        bound = ", ".join(f"{u} -> {h}:{p}" for u, (h, p) in server.addresses.items())
        print(f"mock-rover: {args.personality} at {home.lat_deg:.7f},{home.lon_deg:.7f} "
              f"with {len(world.obstacles)} obstacles, x{args.speedup:g}; {bound}", flush=True)
        while not stop.wait(0.2):
            if server.error is not None:
                print(f"mock-rover: stopped: {server.error!r}", file=sys.stderr)
                return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
