"""`sim --rovers K`: K mock rovers in one world, each driven by its own daemon with its own autopilot system id,
in lockstep through an in-process router (companion.runtime.fleet_lockstep). Writes DIR/rover-N/ (track.csv,
track.png, summary.json) for each rover N and DIR/fleet.json: the closest approach between two rovers, the
contacts (with each other and with the world) and the fleet's visits per POI."""

from __future__ import annotations

import dataclasses
import json
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from companion.errors import MissionError

if TYPE_CHECKING:
    from companion.config import FleetSpec, Mission

SHUTDOWN_GRACE_S = 10.0  # simulated seconds every daemon gets to hand its rover back in HOLD
SAMPLE_S = 0.2  # positions sampled this often for the closest approach and the fleet's visits
START_GAP_M = 1.0  # rovers boot at least separation_m plus this apart, this far from any obstacle


def member_mission(mission: Mission, fleet: FleetSpec, system_id: int, personality: str, log_dir: Path) -> Mission:
    """One member's mission as a simulation flies it: its own system id and log directory, the fleet's members."""
    from companion.config import as_simulated

    simulated = as_simulated(mission, personality, log_dir)
    return dataclasses.replace(simulated, fleet=fleet,
                               vehicle=dataclasses.replace(simulated.vehicle, system_id=system_id))


def start_positions(mission: Mission, count: int, separation_m: float) -> list[tuple[float, float]]:
    """Where the rovers boot, ENU about the [sim] home: the home, then the POIs in file order, each taken when
    it is inside the fence, clear of the world's obstacles and far enough from the rovers placed before it."""
    import shapely
    import shapely.affinity

    sim = mission.sim
    home_e, home_n, _ = mission.frame.to_enu(sim.home.lat_deg, sim.home.lon_deg)
    candidates = [(0.0, 0.0)] + [(p.east_m - float(home_e), p.north_m - float(home_n)) for p in mission.pois]
    solid = [shapely.Point(c[0], c[1]).buffer(c[2]) if kind == "circle" else shapely.Polygon(c)
             for kind, c in sim.obstacles()]
    solid = [shapely.affinity.translate(g, -float(home_e), -float(home_n)) for g in solid]
    chosen: list[tuple[float, float]] = []
    for e, n in candidates:
        point = shapely.Point(e, n)
        origin_e, origin_n = e + float(home_e), n + float(home_n)
        if mission.fence is not None and not mission.fence.contains(origin_e, origin_n):
            continue
        if any(g.distance(point) < START_GAP_M for g in solid):
            continue
        if all(math.hypot(e - ce, n - cn) >= separation_m + START_GAP_M for ce, cn in chosen):
            chosen.append((e, n))
        if len(chosen) == count:
            return chosen
    raise MissionError(mission.path, "sim.home", f"room for only {len(chosen)} of {count} rovers to boot at the "
                                                 f"home or a POI, {separation_m + START_GAP_M:g} m apart and clear "
                                                 f"of the obstacles")


class FleetRun:
    """K mock rovers and their daemons in lockstep through the router, with what the fleet summary needs
    sampled as they go. mock: the mock rover package (sitl_tests.mock_rover), which `sim` alone reaches."""

    def __init__(self, mock, mission: Mission, fleet: FleetSpec, count: int, personality: str, seed: int,
                 out: Path):
        from companion.adapters.ardupilot import ArduPilotCodec
        from companion.fleet_summary import ClosestApproach
        from companion.metrics import VisitCounter
        from companion.runtime.daemon import Daemon
        from companion.runtime.fleet_lockstep import FleetLockstep, Router
        from companion.runtime.lockstep import Lockstep
        from companion.tracklog import TrackLog

        self.mission, self.fleet, self.personality, self.seed = mission, fleet, personality, seed
        self.ids = fleet.system_ids[:count]
        starts = start_positions(mission, count, fleet.separation_m)
        self.rovers = mock.fleet_for(mission, personality, seed, list(zip(self.ids, starts)))
        self.router = Router(self.now_s)
        members, self.logs, self.missions = [], [], []
        for k, (system_id, rover) in enumerate(zip(self.ids, self.rovers)):
            directory = out / f"rover-{system_id}"
            directory.mkdir(parents=True, exist_ok=True)
            m = member_mission(mission, fleet, system_id, personality, directory)
            log = TrackLog(directory, m, contacts=lambda r=rover: r.kinematics.contacts,
                           contacts_at=lambda r=rover: r.contact_log)
            daemon = Daemon(m, ArduPilotCodec.for_mission(m), log, np.random.default_rng([seed, k]), prestream=False)
            members.append(Lockstep(daemon, self.router.add(system_id, rover.open_memory_port("router")), rover.step,
                                    lambda r=rover: r.now_s))
            self.logs.append(log)
            self.missions.append(m)
        home_e, home_n, _ = mission.frame.to_enu(mission.sim.home.lat_deg, mission.sim.home.lon_deg)
        self._home = (float(home_e), float(home_n))
        self.closest = ClosestApproach()
        self.visits = [VisitCounter([(p.name, p.east_m, p.north_m) for p in mission.pois], mission.visit_radius_m)
                       for _ in self.rovers]
        self._next_sample_s = 0.0
        self.lockstep = FleetLockstep(members, self.router, self._step_vehicles, self.now_s)

    def now_s(self) -> float:
        return self.rovers[0].now_s

    def positions(self) -> dict[int, tuple[float, float]]:
        """Every rover's true position, ENU about the mission origin."""
        he, hn = self._home
        return {sid: (r.state.east_m + he, r.state.north_m + hn) for sid, r in zip(self.ids, self.rovers)}

    def _step_vehicles(self, dt_s: float) -> None:
        for rover in self.rovers:
            rover.kinematics.forget_clearance()  # the other bodies move: the free distance it kept is no more
            rover.step(dt_s)
        t = self.now_s()
        if t >= self._next_sample_s - 1e-9:
            self._next_sample_s += SAMPLE_S
            positions = self.positions()
            self.closest.feed(t, positions)
            for counter, (e, n) in zip(self.visits, positions.values()):
                counter.feed_point(t, e, n)

    def stop(self) -> list[int]:
        """Hand every rover back as SIGTERM would; each daemon's exit code."""
        self.lockstep.shutdown()
        self.lockstep.run_for(SHUTDOWN_GRACE_S, until=self.lockstep.all_exited)
        return [1 if m.daemon.exit_code is None else m.daemon.exit_code for m in self.lockstep.members]

    def close(self, codes: list[int], out: Path) -> dict:
        """Close every track log, draw every track; write and return fleet.json."""
        from companion.metrics import fleet_visit_stats
        from companion.plot import plot_track

        summaries = [log.close({"seed": self.seed, "personality": self.personality, "clock": "lockstep",
                                "system_id": sid, "exit_code": code})
                     for log, sid, code in zip(self.logs, self.ids, codes)]
        for m, log, summary in zip(self.missions, self.logs, summaries):
            plot_track(log.directory / "track.png", m, log.directory / "track.csv", summary)
        between = [c for r in self.rovers for c in r.contact_log if c.kind == "rover"]
        report = {
            "seed": self.seed, "rovers": list(self.ids), "duration_s": round(self.now_s(), 1),
            "separation_m": self.fleet.separation_m,
            "closest_approach": self.closest.as_dict(),
            "contacts_between_rovers": len(between),
            "contacts": {str(sid): s["contacts"] for sid, s in zip(self.ids, summaries)},
            "pois": {v.name: {"visits": v.visits, "longest_gap_s": round(v.longest_gap_s, 1),
                              "mean_gap_s": round(v.mean_gap_s, 1)} for v in fleet_visit_stats(self.visits)},
            "exit_codes": {str(sid): code for sid, code in zip(self.ids, codes)},
        }
        (out / "fleet.json").write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
        return report


def simulate_fleet(mock, mission: Mission, fleet: FleetSpec, count: int, personality: str, seed: int | None,
                   duration_s: float, out: Path) -> int:
    """mock: the mock rover package (sitl_tests.mock_rover), which `sim` alone reaches."""
    from companion.console import polled_progress
    from companion.seeding import make_rng

    _, seed = make_rng(seed if seed is not None else mission.seed)
    run = FleetRun(mock, mission, fleet, count, personality, seed, out)
    print(f"chaos-patrol: simulating {duration_s:g} s of {mission.name!r} with {count} mock {personality} "
          f"({run.rovers[0].config.frame}) rovers, system ids {', '.join(map(str, run.ids))}, in lockstep, "
          f"seed {seed}", file=sys.stderr)
    codes = [1] * count
    with polled_progress(duration_s, "simulating", run.now_s):
        try:
            run.lockstep.run_for(duration_s)
            codes = run.stop()
        finally:
            report = run.close(codes, out)
    worst = max(p["longest_gap_s"] for p in report["pois"].values())
    print(f"chaos-patrol: closest approach {report['closest_approach']['distance_m']:.2f} m (separation "
          f"{fleet.separation_m:g} m), {report['contacts_between_rovers']} contact(s) between rovers, fleet's "
          f"worst idleness {worst:.0f} s; wrote {out}/rover-N/ and {out}/fleet.json", file=sys.stderr)
    return max(codes)
