"""What one rover knows of the rest of its fleet (sans-IO: time comes in as t_s).

The link hears two things from every other member: its autopilot's position (PeerPosition, in this rover's
mission frame) and what its daemon announced it is patrolling (PeerIntent). FleetPicture keeps the latest of
each, counts the peers' visits with the rule every command uses (companion.metrics), and answers what the
planner's draw needs: which POIs a live peer holds, and when a peer last left each POI.

A peer is live while its position was heard within silence_s; a silent one leaves the picture (its cell
returns to the pool) but the visits it made before falling silent still count, and it re-joins as soon as
it is heard again. Announcements count only from members patrolling the same mission (mission_digest), so a
rover on another mission file, or a malformed claim, changes nothing.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

from companion.metrics import VisitCounter

if TYPE_CHECKING:
    from companion.cells import Poi
    from companion.config import Mission

DIGEST_DEGREES = 7  # decimals of lat/lon hashed: 1e-7 degree is 1.1 cm of latitude
DIGEST_METRES = 2  # decimals of a fence margin hashed


@dataclass(frozen=True)
class PeerPosition:
    """Another rover's autopilot position, as the link heard it (ENU, about this rover's mission origin)."""

    t_s: float
    system_id: int
    east_m: float
    north_m: float
    yaw_rad: float
    speed_m_s: float


@dataclass(frozen=True)
class PeerIntent:
    """What another rover's daemon announced it is patrolling: the POI names of its current cell, and the
    digest of the mission it patrols (mission_digest)."""

    t_s: float
    system_id: int
    cell: tuple[str, str]
    mission_digest: int


def mission_digest(mission: "Mission") -> int:
    """A 32-bit digest of what a fleet must agree on: the POIs (names, positions to 1 cm, in order) and the
    fence with its keep-outs and margins. Positions are hashed as lat/lon, so two mission files that place
    the same ground about different origins agree."""
    frame = mission.frame
    parts = [f"poi {p.name} {p.lat_deg:.{DIGEST_DEGREES}f} {p.lon_deg:.{DIGEST_DEGREES}f}" for p in mission.pois]
    fence = mission.fence
    if fence is not None:
        if fence.polygon_enu is not None:
            parts.append(f"fence {fence.margin_m:.{DIGEST_METRES}f} " + _geodetic_text(frame, fence.polygon_enu))
        for zone in fence.keep_outs:
            if zone.circle_enu is not None:
                east, north, radius = zone.circle_enu
                shape = f"circle {_geodetic_text(frame, [(east, north)])} {radius:.{DIGEST_METRES}f}"
            else:
                shape = "polygon " + _geodetic_text(frame, zone.polygon_enu)
            parts.append(f"keep_out {zone.name} {zone.margin_m:.{DIGEST_METRES}f} {shape}")
    return zlib.crc32("\n".join(parts).encode("utf-8"))


def _geodetic_text(frame, points_enu) -> str:
    out = []
    for east, north in points_enu:
        lat, lon, _ = frame.to_geodetic(float(east), float(north))
        out.append(f"{lat:.{DIGEST_DEGREES}f},{lon:.{DIGEST_DEGREES}f}")
    return " ".join(out)


class _Peer:
    """The latest of one peer, and its visits counted on the positions heard."""

    def __init__(self, pois: list[tuple[str, float, float]], visit_radius_m: float):
        self.position: PeerPosition | None = None
        self.intent: PeerIntent | None = None
        self.visits = VisitCounter(pois, visit_radius_m)


class FleetPicture:
    """The fleet as this rover's link hears it. Events come in with their t_s; the queries take the time
    they are asked at, so that silence is judged on the caller's clock (plan time, or the daemon's)."""

    def __init__(self, own_system_id: int, member_ids: frozenset[int], pois: "list[Poi] | tuple[Poi, ...]",
                 visit_radius_m: float, silence_s: float, mission_digest: int):
        self.own_system_id = own_system_id
        self.member_ids = frozenset(member_ids)
        self.silence_s = silence_s
        self.mission_digest = mission_digest
        self._pois = [(p.name, p.east_m, p.north_m) for p in pois]
        self._poi_names = frozenset(p[0] for p in self._pois)
        self._visit_radius_m = visit_radius_m
        self._peers: dict[int, _Peer] = {}

    def _is_peer(self, system_id: int) -> bool:
        return system_id in self.member_ids and system_id != self.own_system_id

    def _peer(self, system_id: int) -> _Peer:
        peer = self._peers.get(system_id)
        if peer is None:
            peer = self._peers[system_id] = _Peer(self._pois, self._visit_radius_m)
        return peer

    def on_peer_position(self, ev: PeerPosition) -> None:
        """A member's autopilot position; others (our own, a stranger's) are ignored, and so is one older
        than the latest heard (a router may deliver out of order), which cannot un-count a visit."""
        if not self._is_peer(ev.system_id):
            return
        peer = self._peer(ev.system_id)
        if peer.position is not None and ev.t_s < peer.position.t_s:
            return
        peer.position = ev
        peer.visits.feed_point(ev.t_s, ev.east_m, ev.north_m)

    def on_peer_intent(self, ev: PeerIntent) -> None:
        """A member's announced cell on the same mission; any other announcement is ignored."""
        if not self._is_peer(ev.system_id) or ev.mission_digest != self.mission_digest:
            return
        peer = self._peer(ev.system_id)
        if peer.intent is None or ev.t_s >= peer.intent.t_s:
            peer.intent = ev

    def _live(self, peer: _Peer, t_s: float) -> bool:
        return peer.position is not None and t_s - peer.position.t_s <= self.silence_s

    def peers(self, t_s: float) -> list[PeerPosition]:
        """The latest position of each peer heard within silence_s of t_s, by system id."""
        return [self._peers[sid].position for sid in sorted(self._peers) if self._live(self._peers[sid], t_s)]

    def held_pois(self, t_s: float) -> frozenset[str]:
        """The mission's POIs in the cells live peers announced within silence_s of t_s (a synthetic POI of
        a detour, or a name the mission does not have, holds nothing)."""
        held: set[str] = set()
        for peer in self._peers.values():
            intent = peer.intent
            if self._live(peer, t_s) and intent is not None and t_s - intent.t_s <= self.silence_s:
                held.update(name for name in intent.cell if name in self._poi_names)
        return frozenset(held)

    def last_visit_end_s(self, t_s: float) -> dict[str, float]:
        """Per POI a peer has visited: when a peer last left it (the rule of companion.metrics: leaving twice
        the visit radius). A live peer still inside a visit watches the POI now (t_s); a silent one that
        fell silent inside a visit is taken to have left when it was last heard."""
        out: dict[str, float] = {}
        for peer in self._peers.values():
            visits = peer.visits
            for k, name in enumerate(visits.names):
                if visits.watching(k):
                    end = t_s if self._live(peer, t_s) else peer.position.t_s
                elif visits.ends[k]:
                    end = visits.ends[k][-1]
                else:
                    continue
                out[name] = max(out.get(name, end), end)
        return out
