"""`chaos-patrol doctor MISSION [--connect URL]`: what the autopilot still needs before a patrol."""

from __future__ import annotations

import argparse

from companion.errors import UsageError
from companion.mission_format import AUTOPILOTS

# The kinds of link a PX4 mavsdk URL names, as the probe opens them (udp:// is mavsdk's older listening form).
PX4_KINDS = ("udpin", "udpout", "udp", "tcp", "tcpout", "serial")
PX4_KIND_AS = {"udp": "udpin", "tcpout": "tcp"}
EXIT_BLOCKED = 1


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "doctor", help="read the autopilot's parameters, state and streams: what to set before a patrol",
        description="Connect as `run` would, read the autopilot's parameters, state and streams for a few "
                    "seconds, and print one line per finding: the parameter to set, the value, and why. BLOCKS "
                    "lines keep the patrol from running as the mission says; advice lines are safer settings. "
                    "Exit 0 when nothing blocks, 1 when something does, 2 when there is no autopilot to read.")
    p.add_argument("mission", help="mission file (TOML)")
    p.add_argument("--connect", metavar="URL", help="autopilot link, instead of the mission's [vehicle] connect "
                   "(the forms `run` takes)")
    p.add_argument("--autopilot", choices=AUTOPILOTS, help="autopilot family, instead of [vehicle] autopilot")
    return p


def endpoint_of(autopilot: str, url: str, where: str):
    """The link `run` would open for this URL, as an Endpoint; UsageError in one line if it cannot work."""
    from companion.commands.run import check_url
    from companion.link_url import Endpoint, LinkUrlError, parse_link_url
    from companion.runtime.transport import parse_url

    problem = check_url(autopilot, url, where)
    if problem:
        raise UsageError(problem)
    if autopilot != "px4":
        return parse_url(url)
    try:
        e = parse_link_url(url, PX4_KINDS, listening=("udpin", "udp"))
    except LinkUrlError as exc:
        raise UsageError(f"{where}: {exc}") from None
    return Endpoint(PX4_KIND_AS.get(e.kind, e.kind), e.host, e.port)


def run(args: argparse.Namespace) -> int:
    from companion.adapters import PX4_STREAMS_US, STREAMS_US
    from companion.adapters.probe import ProbeError, probe
    from companion.config import load_mission
    from companion.preflight import findings

    mission = load_mission(args.mission)
    autopilot = args.autopilot or mission.vehicle.autopilot
    url = args.connect or mission.vehicle.connect
    endpoint = endpoint_of(autopilot, url, "--connect" if args.connect else f"{mission.path}: vehicle.connect")
    streams = PX4_STREAMS_US if autopilot == "px4" else STREAMS_US
    try:
        result = probe(endpoint, url, streams, mission.vehicle.signing_key)
    except ProbeError as exc:
        raise UsageError(str(exc)) from None
    o = result.observation
    version = f" {result.firmware}" if result.firmware else ""
    print(f"{o.autopilot}{version}, system {result.system_id}, on {url} ({'MAVLink 2' if o.mavlink2 else 'MAVLink 1'}"
          f"{', signed' if o.signed_frames else ''}): {result.params_read} of {result.params_total} parameters, "
          f"streams over {result.elapsed_s:.0f} s")
    print("streams: " + ", ".join(f"{name} {o.rates_hz.get(name, 0.0):.1f} Hz (asked {hz:g})"
                                  for name, hz in o.asked_hz.items()))
    found = findings(o, mission)
    for f in found:
        print(f.line())
    blocking = sum(f.blocking for f in found)
    if result.unread:
        print(f"{len(result.unread)} parameters never answered (indices {', '.join(map(str, result.unread[:10]))}"
              f"{' ...' if len(result.unread) > 10 else ''}): rules on them were skipped")
    print(f"{blocking} blocking, {len(found) - blocking} advice: "
          f"{'a patrol cannot run as the mission says' if blocking else 'nothing blocks a patrol'}")
    return EXIT_BLOCKED if blocking else 0
