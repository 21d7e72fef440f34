"""The daemon's runtime: transports, clocks, the asyncio shell, lockstep driving, and `serve`, which wires a
mission to a vehicle link and runs the patrol until it exits."""

from __future__ import annotations

import numpy as np

from companion.adapters.ardupilot import ArduPilotCodec
from companion.config import Mission
from companion.runtime.daemon import Daemon
from companion.runtime.shell import MavlinkLink, run
from companion.runtime.transport import open_transport
from companion.tracklog import TrackLog


async def serve(mission: Mission, autopilot: str, url: str, log: TrackLog, rng: np.random.Generator, clock,
                handle_signals: bool = True, duration_s: float | None = None, latch_store=None) -> int:
    """Connect, patrol until SIGINT/SIGTERM (or duration_s), hand back in HOLD; returns the exit code.
    latch_store: where the pilot latch survives restarts (None: a simulation, which has no pilot)."""
    if autopilot == "px4":
        from companion.adapters.px4 import Px4Link

        link = await Px4Link.connect(url, mission.frame, clock)
        daemon = Daemon(mission, link, log, rng, prestream=True, latch_store=latch_store)
    else:
        codec = ArduPilotCodec(mission.frame)
        link = MavlinkLink(await open_transport(url), codec)
        daemon = Daemon(mission, codec, log, rng, prestream=False, latch_store=latch_store)
    return await run(daemon, link, clock, handle_signals=handle_signals, duration_s=duration_s)
