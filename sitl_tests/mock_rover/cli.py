"""mock-rover: a pure-Python MAVLink 2 rover that plays ArduPilot Rover or PX4 on real sockets.

Runs until SIGINT or SIGTERM, for a ground station (QGroundControl, MAVProxy) or chaos-patrol to connect
to. Every --out is its own MAVLink channel with its own stream rates, as on the real autopilots.
"""

from __future__ import annotations

import argparse
import hashlib
import re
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

# Options whose value may start with a minus (a latitude south of the equator, a longitude west of
# Greenwich), which argparse would otherwise read as an option of its own.
COORDINATE_OPTIONS = ("--home",)
NEGATIVE_NUMBER = re.compile(r"-\.?\d")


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


def _speedup(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not 0 < value < float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def _whole_number(low: int, high: int | None, what: str):
    """An argparse type: a whole number from low to high (no upper end when high is None)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a whole number, got {text!r}") from None
        if value < low or (high is not None and value > high):
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
        return value

    return parse


def build_parser() -> argparse.ArgumentParser:
    defaults = RoverConfig()
    p = argparse.ArgumentParser(prog="mock-rover", description=__doc__)
    p.add_argument("--personality", choices=("ardupilot", "px4"), default=defaults.personality,
                   help="which autopilot to play: its modes, messages, streams and failsafes (default: %(default)s)")
    p.add_argument("--home", type=_home, default=None, metavar="LAT,LON[,ALT,HDG]",
                   help="boot position, altitude (m) and compass heading (deg), e.g. -35.363262,149.165237,584,90 "
                        "(default: the world file's sim.home, else ArduPilot SITL's CMAC field)")
    p.add_argument("--world", metavar="FILE",
                   help="TOML with obstacles: a mission file's [sim] table or the same keys at top level")
    p.add_argument("--frame", choices=("skid", "ackermann"), default=None,
                   help=f"skid-steer (turns on the spot) or car-like steering (default: the world file's "
                        f"sim.frame, else {SimSpec.frame})")
    p.add_argument("--speedup", type=_speedup, default=1.0, metavar="K",
                   help="simulated seconds per wall second (default: %(default)g)")
    p.add_argument("--seed", type=_whole_number(0, None, ">= 0"), default=defaults.seed, metavar="N",
                   help="seed of the GPS and sensor noise: the same seed gives the same noise (default: %(default)s)")
    p.add_argument("--sysid", type=_whole_number(1, 255, "a MAVLink system id 1-255"), default=defaults.system_id,
                   metavar="ID",
                   help="MAVLink system id of the vehicle (default: %(default)s)")
    p.add_argument("--signing-passphrase", metavar="TEXT",
                   help="MAVLink 2 signing with key sha256(TEXT), as MAVProxy's `signing setup TEXT`; unsigned "
                        "input is refused (default: no signing)")
    p.add_argument("--no-param-answers", action="store_true",
                   help="leave PARAM_REQUEST_LIST and PARAM_REQUEST_READ unanswered (a link that refuses parameter "
                        "reads)")
    p.add_argument("--out", action="append", type=_url, required=True, metavar="URL",
                   help="udpout:HOST:PORT (send to a ground station there), udpin:HOST:PORT (listen, reply to "
                        "the last sender) or tcpin:HOST:PORT (listen); port 0 picks a free one; repeatable")
    return p


def parse_args(argv: list[str]) -> argparse.Namespace:
    """Parse a command line, reading `--home -35.3,149.1` as `--home=-35.3,149.1`: a negative latitude is a
    value there, not an option."""
    joined: list[str] = []
    i = 0
    while i < len(argv):
        if argv[i] in COORDINATE_OPTIONS and i + 1 < len(argv) and NEGATIVE_NUMBER.match(argv[i + 1]):
            joined.append(f"{argv[i]}={argv[i + 1]}")
            i += 2
        else:
            joined.append(argv[i])
            i += 1
    return build_parser().parse_args(joined)


def describe(url: str, bound: tuple[str, int]) -> str:
    """A listener by the address it bound (port 0 picks one); a sender by where it sends."""
    if url.startswith("udpout"):
        return f"{url} (sending)"
    return f"{url} -> {bound[0]}:{bound[1]} (listening)"


def main(argv: list[str] | None = None) -> int:
    try:
        args = parse_args(sys.argv[1:] if argv is None else argv)
    except SystemExit as exc:
        return 0 if exc.code is None else int(exc.code)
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
                         seed=args.seed, system_id=args.sysid, answers_params=not args.no_param_answers,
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
        bound = ", ".join(describe(u, a) for u, a in server.addresses.items())
        print(f"mock-rover: {args.personality} at {home.lat_deg:.7f},{home.lon_deg:.7f} "
              f"with {len(world.obstacles)} obstacles, x{args.speedup:g}; {bound}", flush=True)
        while not stop.wait(0.2):
            if server.error is not None:
                print(f"mock-rover: stopped: {server.error!r}", file=sys.stderr)
                return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
