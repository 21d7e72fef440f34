"""`chaos-patrol sim MISSION --duration S [--seed N] [--realtime [--speedup K]] [--personality P] --out DIR`.

Runs the real daemon against the mock rover in the mission's [sim] world; then writes DIR/track.csv,
DIR/track.png and DIR/summary.json, where each contact of the mock's body with an obstacle is a `contact:`
event row, an entry of summary.json's `contacts_at` and a mark on the map. There is no pilot in a
simulation, so the daemon selects GUIDED/Offboard and arms by itself. DIR is the simulation's log directory:
the yard the rover learns is kept there (`learned-yard-NAME.json`), so a second `sim` into the same DIR
starts with what the first learned, and track.png draws it.

The daemon and the mock advance in lockstep on the mock's simulated clock through a memory port: as fast
as the CPU allows, and the same seed gives the same track.csv byte for byte whatever the machine's load.
PX4 goes there through companion.adapters.px4_codec, the bytes mavsdk would send. `--realtime` serves the
mock on loopback UDP paced at `--speedup` times the wall clock instead, so a ground station can watch; PX4
then runs through mavsdk itself, which paces its own setpoint stream on the wall clock: above
PX4_MAX_SPEEDUP its gaps trip the mock's 1 s Offboard-loss failsafe.
"""

from __future__ import annotations

import argparse
import dataclasses
import socket
import sys
from typing import TYPE_CHECKING

from companion.commands.arguments import (add_qgc_plan_option, make_out_dir, out_dir, positive_seconds, rover_count,
                                         seed_number, speedup_factor, write_qgc_plan)
from companion.errors import MissionError
from companion.extras import require
from companion.mission_format import AUTOPILOTS

if TYPE_CHECKING:  # the command's heavy imports wait until it runs, so that `--help` answers at once
    from companion.config import Mission
    from companion.runtime.lockstep import Lockstep
    from companion.tracklog import TrackLog

# Measured on two loaded cores (docs/simulation.md): above this, mavsdk's wall-clock-paced stream leaves
# gaps longer than the mock's 1 s (simulated) COM_OF_LOSS_T.
PX4_MAX_SPEEDUP = 10.0
SHUTDOWN_GRACE_S = 10.0  # simulated seconds the daemon gets to hand the rover back in HOLD


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "sim", help="run the daemon against the mock rover in the mission's [sim] world",
        description="Run the real daemon against the bundled mock rover in the obstacles of the mission's [sim] "
                    "section for S simulated seconds; the daemon selects GUIDED/Offboard and arms by itself. "
                    "It runs in lockstep (as fast as the CPU allows, the same seed gives the same track.csv); "
                    "--realtime runs over loopback UDP, PX4 then through mavsdk. Writes DIR/track.csv, DIR/track.png "
                    "and DIR/summary.json.")
    p.add_argument("mission", help="mission file (TOML) with a [sim] section")
    p.add_argument("--duration", type=positive_seconds, required=True, metavar="S",
                   help="simulated seconds of patrol")
    p.add_argument("--seed", type=seed_number, default=None, metavar="N", help="random seed of the patrol and the "
                   "mock (default: the mission's, else fresh entropy)")
    p.add_argument("--realtime", action="store_true", help="serve the mock on loopback UDP, paced by the wall "
                   "clock, instead of lockstep (PX4: through mavsdk)")
    p.add_argument("--speedup", type=speedup_factor, default=1.0, metavar="K", help="with --realtime: simulated seconds "
                   f"per wall second (default 1; PX4 at most {PX4_MAX_SPEEDUP:g})")
    p.add_argument("--personality", choices=AUTOPILOTS, help="autopilot the mock plays (default: [vehicle] autopilot)")
    p.add_argument("--rovers", type=rover_count, default=1, metavar="K",
                   help="K rovers in one world, each with its own daemon and autopilot system id, through an "
                        "in-process router (lockstep; ArduPilot): the mission's [fleet], else system ids 1..K "
                        "with its defaults; writes DIR/rover-N/ per rover and DIR/fleet.json (docs/fleet.md)")
    p.add_argument("--out", type=out_dir, required=True, metavar="DIR",
                   help="output directory (made if missing; files in it are replaced)")
    add_qgc_plan_option(p)
    return p


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _mock():
    """The mock autopilot ships with the test suite: the product reaches it here only, when `sim` runs."""
    import sitl_tests.mock_rover as mock

    return mock


def run_lockstep(lockstep: Lockstep, duration_s: float) -> int:
    """Patrol duration_s simulated seconds, then stop as SIGTERM would; returns the daemon's exit code."""
    lockstep.run_for(duration_s)
    if lockstep.daemon.exit_code is None:
        lockstep.shutdown()
        lockstep.run_for(SHUTDOWN_GRACE_S, until=lambda: lockstep.daemon.exit_code is not None)
    return 1 if lockstep.daemon.exit_code is None else lockstep.daemon.exit_code


def _run_sockets(mission: Mission, personality: str, rover, log: TrackLog, rng, speedup: float,
                 duration_s: float) -> int:
    import asyncio

    from companion.runtime import serve
    from companion.runtime.clock import ScaledClock

    serve_mock = _mock().MockRoverServer
    if personality == "px4":
        port = _free_udp_port()
        server = serve_mock(rover, urls=[f"udpout:127.0.0.1:{port}"], speedup=speedup)
        url = f"udpin://127.0.0.1:{port}"
    else:
        server = serve_mock(rover, urls=["udpin:127.0.0.1:0"], speedup=speedup)
        url = f"udpout:127.0.0.1:{server.addresses['udpin:127.0.0.1:0'][1]}"
    with server:
        code = asyncio.run(serve(mission, personality, url, log, rng, ScaledClock(speedup), duration_s=duration_s,
                                 learned_dir=mission.vehicle.log_dir))
    if server.error is not None:
        raise server.error
    return code


def _refusal(args: argparse.Namespace, personality: str) -> str | None:
    if args.rovers > 1 and (args.realtime or personality == "px4"):
        return "--rovers: a fleet runs in lockstep with ArduPilot only (no --realtime, no PX4)"
    if personality == "px4" and args.speedup > PX4_MAX_SPEEDUP:
        return (f"--speedup: PX4 runs through mavsdk on the wall clock and keeps Offboard only up to "
                f"x{PX4_MAX_SPEEDUP:g}, got x{args.speedup:g}")
    if args.speedup != 1.0 and not args.realtime:
        return "--speedup: only with --realtime (lockstep runs as fast as the CPU allows)"
    return None


def _fleet_of(mission: Mission, rovers: int):
    """The mission's [fleet], or one of system ids 1..rovers with the defaults; refused when it has fewer
    members than rovers to simulate."""
    from companion.config import FleetSpec

    fleet = mission.fleet or FleetSpec(tuple(range(1, rovers + 1)))
    if len(fleet.system_ids) < rovers:
        raise MissionError(mission.path, "fleet.system_ids", f"{len(fleet.system_ids)} members cannot make "
                                                             f"--rovers {rovers}")
    return fleet


def run(args: argparse.Namespace) -> int:
    require("plot", "sim")
    from companion.config import as_simulated, load_mission
    from companion.console import polled_progress
    from companion.plot import plot_track
    from companion.cells import build_cells
    from companion.learned_yard import plan_area, shapes
    from companion.runtime.learned_store import LearnedStore
    from companion.runtime.lockstep import lockstep_daemon
    from companion.seeding import make_rng
    from companion.tracklog import TrackLog

    mission = load_mission(args.mission)
    if mission.sim is None:
        raise MissionError(mission.path, "sim", "a [sim] section (home, obstacles) is required by `chaos-patrol sim`")
    personality = args.personality or mission.vehicle.autopilot
    if personality == "px4" and args.realtime:
        require("px4", "sim --realtime with PX4")
    refusal = _refusal(args, personality)
    if refusal is not None:
        print(f"chaos-patrol: sim: {refusal}", file=sys.stderr)
        return 2
    realtime = args.realtime
    if args.rovers > 1:
        from companion.commands.sim_fleet import simulate_fleet

        fleet = _fleet_of(mission, args.rovers)
        out = make_out_dir(args.out)
        write_qgc_plan(args.qgc_plan, mission)
        return simulate_fleet(_mock(), mission, fleet, args.rovers, personality, args.seed, args.duration, out)
    out = make_out_dir(args.out)
    write_qgc_plan(args.qgc_plan, mission)
    # One rover of a fleet, simulated alone, patrols as a rover without one: nobody else is on its network.
    mission = dataclasses.replace(as_simulated(mission, personality, out), fleet=None)
    rng, seed = make_rng(args.seed if args.seed is not None else mission.seed)
    rover = _mock().rover_for(mission, personality, seed)
    log = TrackLog(out, mission, contacts=lambda: rover.kinematics.contacts, contacts_at=lambda: rover.contact_log)
    pace = f"at x{args.speedup:g} over loopback UDP" if realtime else "in lockstep"
    print(f"chaos-patrol: simulating {args.duration:g} s of {mission.name!r} on a mock {personality} "
          f"({rover.config.frame}) rover {pace}, seed {seed}", file=sys.stderr)
    store = LearnedStore(out, mission.name)
    code = 1
    with polled_progress(args.duration, "simulating", lambda: rover.now_s):
        try:
            if realtime:
                code = _run_sockets(mission, personality, rover, log, rng, args.speedup, args.duration)
            else:
                code = run_lockstep(lockstep_daemon(mission, rover, log, rng, learned_store=store), args.duration)
        finally:
            clock = {"speedup": args.speedup} if realtime else {"clock": "lockstep"}
            summary = log.close({"seed": seed, "personality": personality, **clock, "exit_code": code})
    learned, _ = store.load(mission.frame)  # the daemon said so if it was unreadable
    area = plan_area(mission.fence, mission.pois, shapes(learned), build_cells(mission))
    plot_track(out / "track.png", mission, out / "track.csv", summary, area.learned)
    visits = ", ".join(f"{name} {p['visits']} (longest gap {p['longest_gap_s']:.0f} s)"
                       for name, p in summary["pois"].items())
    print(f"chaos-patrol: visits {visits}; {summary['avoidance_events']} avoidance(s), "
          f"{summary['time_avoiding_s']:.0f} s avoiding, {summary['contacts']} contact(s); wrote {out}/track.csv, "
          f"track.png, summary.json", file=sys.stderr)
    return code
