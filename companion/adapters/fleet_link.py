"""The fleet on an ArduPilot link (docs/fleet.md): the other members' autopilots and daemons, heard through
the router the rovers share, and this daemon's own announcement. Sans-IO, like the codec that feeds it.

- A member's autopilot is the component whose HEARTBEAT says it is a ground rover's autopilot; its
  GLOBAL_POSITION_INT, checked as the own autopilot's is (on the globe, at a speed a rover makes, no jump no
  rover can drive), becomes a PeerPosition in this rover's mission frame.
- A member's daemon announces its cell in a TUNNEL frame addressed to each other member's companion
  (target system, MAV_COMP_ID_ONBOARD_COMPUTER): a router delivers a targeted frame only where that system
  was heard, autopilots drop frames not addressed to them, and one frame carries the cell and the mission
  digest together. The payload type is in TUNNEL's range for local use (above 32767):

      version u8 = 1 | mission digest u32 (little-endian) | POI count u8 | cell: two POI indices u8, u8

  POI indices are in the order of the mission file, which the digest covers; 255 is a POI the mission does
  not have (a lone POI's synthetic partner). Anything else - another length, version, payload type or
  target, a POI count or index the mission does not have - is dropped and counted, and changes nothing.
- Signing is the codec's: on a signed link unsigned or wrongly signed frames never get here, and the
  announcements go out signed like every frame.
"""

from __future__ import annotations

import math
import struct

from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion.adapters import COMPANION_COMPONENT_ID
from companion.adapters.plausibility import InputGuard
from companion.fleet import PeerIntent, PeerPosition
from geo.angles import enu_yaw_from_ned
from geo.enu import LocalFrame

FLEET_PAYLOAD_TYPE = 32801  # TUNNEL payload types above 32767 are for local use, unregistered
INTENT_VERSION = 1
INTENT = struct.Struct("<BIBBB")  # version, mission digest, POI count, the cell's two POI indices
NOT_A_POI = 255
ANNOUNCE_PERIOD_S = 1.0


def encode_intent(mission_digest: int, poi_count: int, cell_indices: tuple[int, int]) -> bytes:
    return INTENT.pack(INTENT_VERSION, mission_digest & 0xFFFFFFFF, poi_count, *cell_indices)


class FleetLink:
    """Decodes the other members' frames into PeerPosition and PeerIntent; encodes this daemon's intent."""

    def __init__(self, frame: LocalFrame, own_system_id: int, member_ids, poi_names: tuple[str, ...],
                 guard: InputGuard):
        self.frame = frame
        self.own_system_id = own_system_id
        self.peer_ids = frozenset(member_ids) - {own_system_id}
        self.poi_names = tuple(poi_names)
        self.guard = guard  # the codec's: fleet input dropped shows in the run's summary with the rest
        self._autopilots: dict[int, int] = {}  # peer system id -> its autopilot's component id
        self._position_guards: dict[int, InputGuard] = {}  # a jump check per peer autopilot

    def decode(self, msg, now_s: float) -> list:
        """Events from one frame that is not this rover's autopilot's: [] for anything not a member's."""
        system_id = msg.get_srcSystem()
        if system_id not in self.peer_ids:
            return []
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            if msg.type == mavlink2.MAV_TYPE_GROUND_ROVER and msg.autopilot != mavlink2.MAV_AUTOPILOT_INVALID:
                self._autopilots.setdefault(system_id, msg.get_srcComponent())
            return []
        if kind == "GLOBAL_POSITION_INT" and self._autopilots.get(system_id) == msg.get_srcComponent():
            return self._position(msg, system_id, now_s)
        if kind == "TUNNEL" and msg.payload_type == FLEET_PAYLOAD_TYPE:
            return self._intent(msg, system_id, now_s)
        return []

    def _position(self, msg, system_id: int, now_s: float) -> list:
        if msg.lat == 0 and msg.lon == 0:
            return []  # no EKF position yet
        guard = self.guard
        problem = guard.latlon_problem(msg.lat * 1e-7, msg.lon * 1e-7) or guard.speed_problem(msg.vx, msg.vy)
        if problem:
            return guard.drop(now_s, f"fleet member {system_id}: {problem}")
        east, north, _ = self.frame.to_enu(msg.lat * 1e-7, msg.lon * 1e-7)
        jump_guard = self._position_guards.setdefault(system_id, InputGuard())
        if jump_guard.reject_position(now_s, float(east), float(north)) is not None:
            return guard.drop(now_s, f"fleet member {system_id}: position jump no rover can drive")
        speed = math.hypot(msg.vx, msg.vy) / 100.0
        if msg.hdg < 36000:
            yaw = enu_yaw_from_ned(math.radians(msg.hdg / 100.0))
        else:
            yaw = math.atan2(msg.vx, msg.vy)  # ENU from north and east velocity: its way, for want of a heading
        return [PeerPosition(now_s, system_id, float(east), float(north), yaw, speed)]

    def _intent(self, msg, system_id: int, now_s: float) -> list:
        if msg.target_system != self.own_system_id or msg.target_component != COMPANION_COMPONENT_ID:
            return []  # another member's, which the router passed here too
        payload = bytes(msg.payload[:msg.payload_length])
        if msg.payload_length != INTENT.size:
            return self.guard.drop(now_s, f"fleet member {system_id}: intent of {msg.payload_length} bytes")
        version, digest, count, a, b = INTENT.unpack(payload)
        n = len(self.poi_names)
        if version != INTENT_VERSION or count != n or a == b or not all(i < n or i == NOT_A_POI for i in (a, b)):
            return self.guard.drop(now_s, f"fleet member {system_id}: intent not for {n} POIs")
        cell = tuple(self.poi_names[i] if i < n else "" for i in (a, b))
        return [PeerIntent(now_s, system_id, cell, digest)]

    def intent_messages(self, mav, mission_digest: int, cell: tuple[str, str]) -> list:
        """One TUNNEL frame per peer: this daemon's cell and mission digest."""
        indices = tuple(self.poi_names.index(name) if name in self.poi_names else NOT_A_POI for name in cell)
        payload = encode_intent(mission_digest, len(self.poi_names), indices)
        padded = list(payload) + [0] * (128 - len(payload))
        return [mav.tunnel_encode(peer, COMPANION_COMPONENT_ID, FLEET_PAYLOAD_TYPE, len(payload), padded)
                for peer in sorted(self.peer_ids)]
