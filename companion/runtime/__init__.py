"""The daemon's runtime: transports, clocks, the asyncio shell, lockstep driving, and `serve`, which wires a
mission to a vehicle link and runs the patrol until it exits."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from companion.adapters.ardupilot import ArduPilotCodec
from companion.adapters.mavlink_signing import SigningSetup
from companion.config import Mission, VehicleSpec
from companion.errors import MissionError
from companion.runtime.daemon import Daemon
from companion.runtime.learned_store import LearnedStore
from companion.runtime.shell import MavlinkLink, run
from companion.link_url import LinkUrlError, parse_link_url
from companion.runtime.transport import Transport, is_loopback_listener, parse_url
from companion.signing import TIMESTAMPS_FILE, SigningTimestamps, wall_timestamp
from companion.signing_key import PX4_CANNOT_SIGN
from companion.tracklog import TrackLog
from geo.enu import GeoPoint, LocalFrame

# Positions decoded before the first mission is read are about this frame, and forgotten once it is.
UNKNOWN_ORIGIN = LocalFrame(GeoPoint(0.0, 0.0, 0.0))


async def serve(mission: Mission, autopilot: str, url: str, log: TrackLog, rng: np.random.Generator, clock,
                handle_signals: bool = True, duration_s: float | None = None, latch_store=None,
                supervision=None, learned_dir=None) -> int:
    """Connect, patrol until SIGINT/SIGTERM (or duration_s), hand back in HOLD; returns the exit code.
    latch_store: where the pilot latch survives restarts (None: a simulation, which has no pilot);
    learned_dir: where the yard learned is kept across runs (None: learned for this run only);
    supervision: a runtime.supervision.Supervision telling systemd how the daemon is (None: nothing)."""
    link, adapter = await _connect(mission.path, mission.vehicle, autopilot, url, mission.frame, clock, log, mission)
    daemon = Daemon(mission, adapter, log, rng, prestream=autopilot == "px4", latch_store=latch_store,
                    learned_store=None if learned_dir is None else LearnedStore(learned_dir, mission.name))
    return await run(daemon, link, clock, handle_signals=handle_signals, duration_s=duration_s,
                     supervision=supervision)


async def serve_yard(template_path: str, vehicle: VehicleSpec, autopilot: str, url: str, yard, open_log, rng, clock,
                     handle_signals: bool = True, duration_s: float | None = None, latch_store=None,
                     supervision=None, learned_dir=None) -> int:
    """As serve, with the mission read from the autopilot (companion.runtime.yard.YardSource): nothing moves
    until a whole yard has been read and checked; a changed yard replaces the patrol's mission.
    open_log(mission, run_dir, previous TrackLog or None) gives each mission's track log."""
    link, adapter = await _connect(template_path, vehicle, autopilot, url, UNKNOWN_ORIGIN, clock, None)

    def make_daemon(mission: Mission, run_dir, previous: Daemon | None) -> Daemon:
        adapter.use_frame(mission.frame)
        log = open_log(mission, run_dir, previous.log if previous is not None else None)
        return Daemon(mission, adapter, log, rng, prestream=autopilot == "px4", latch_store=latch_store,
                      learned_store=None if learned_dir is None else LearnedStore(learned_dir, mission.name))

    return await run(None, link, clock, handle_signals=handle_signals, duration_s=duration_s, yard=yard,
                     make_daemon=make_daemon, period_s=1.0 / vehicle.setpoint_rate_hz, supervision=supervision)


async def _connect(path: str, vehicle: VehicleSpec, autopilot: str, url: str, frame: LocalFrame, clock,
                   log: TrackLog | None, mission: Mission | None = None):
    """(link for the shell, adapter for the daemon); mission: the one patrolled, when it is known before the
    link opens (its fleet is heard), else None (a yard read from the autopilot)."""
    if autopilot == "px4":
        from companion.adapters.px4 import Px4Link

        if vehicle.signing_key is not None:
            raise MissionError(path, "vehicle.signing_key_file", PX4_CANNOT_SIGN)
        _warn(open_port_warning(autopilot, url, signed=False), log)
        link = await Px4Link.connect(url, frame, clock)
        return link, link
    endpoint = parse_url(url)
    _warn(open_port_warning(autopilot, url, signed=vehicle.signing_key is not None), log)
    on_heartbeat = on_close = None
    signing = None
    if vehicle.signing_key is not None:
        stamps_path = Path(vehicle.log_dir) / TIMESTAMPS_FILE
        stamps = SigningTimestamps.load(stamps_path)
        signing = SigningSetup(vehicle.signing_key, vehicle.require_signing,
                               max(wall_timestamp(), stamps.own + 1), stamps.streams)
    if mission is not None:
        codec = ArduPilotCodec.for_mission(mission, signing=signing)
    else:
        codec = ArduPilotCodec(frame, signing=signing, autopilot_system_id=vehicle.system_id)
    if signing is not None:
        def save_timestamps() -> None:
            SigningTimestamps(*codec.mav.timestamps()).save(stamps_path)

        on_heartbeat = on_close = save_timestamps
    return MavlinkLink(await Transport(endpoint).open(), codec, on_heartbeat, on_close), codec


def open_port_warning(autopilot: str, url: str, signed: bool) -> str | None:
    """A warning when the daemon listens beyond this machine with nothing to tell the autopilot's frames from
    anyone else's."""
    if signed:
        return None
    if autopilot == "px4":
        if not url.startswith("udpin://"):
            return None
        try:
            endpoint = parse_link_url(url, ("udpin",), listening=("udpin",))
        except LinkUrlError:
            return None  # mavsdk says what is wrong with it when it connects
        hint = "PX4 links cannot be signed here: keep the port on loopback behind a router"
    else:
        endpoint = parse_url(url)
        hint = "set [vehicle] signing_key_file"
    if is_loopback_listener(endpoint):
        return None
    return (f"listening on {url} beyond this machine without MAVLink 2 signing: anyone who can reach the port can "
            f"feed this daemon positions, ranges and heartbeats ({hint})")


def _warn(text: str | None, log: TrackLog | None) -> None:
    if text is not None:
        print(f"chaos-patrol: warning: {text}", file=sys.stderr)
        if log is not None:
            log.count_event("warning")
