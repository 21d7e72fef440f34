"""The fleet on the ArduPilot link: this rover's own autopilot by its system id, the other members' positions
and intents decoded, this daemon's intent encoded, and spoofed or malformed fleet frames changing nothing."""

import hashlib

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from companion.adapters import COMPANION_COMPONENT_ID
from companion.adapters.ardupilot import ArduPilotCodec
from companion.adapters.fleet_link import FLEET_PAYLOAD_TYPE, NOT_A_POI, encode_intent
from companion.adapters.mavlink_signing import SigningSetup
from companion.config import FleetSpec
from companion.fleet import PeerIntent, PeerPosition
from companion.patrol import Heartbeat, Position
from companion.signing import wall_timestamp
from geo.enu import GeoPoint, LocalFrame

FRAME = LocalFrame(GeoPoint(44.4268, 26.1025, 80.0))
FLEET = FleetSpec((1, 2, 3))
POIS = ("A", "B", "C")
KEY = hashlib.sha256(b"fleet secret").digest()


class Station:
    """Packs frames as one system's component does (signed when given a key)."""

    def __init__(self, sysid, compid=1, key=None):
        self.mav = mavlink2.MAVLink(file=None, srcSystem=sysid, srcComponent=compid)
        if key is not None:
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.timestamp = wall_timestamp()

    def pack(self, msg):
        return msg.pack(self.mav)

    def heartbeat(self, mav_type=mavlink2.MAV_TYPE_GROUND_ROVER, autopilot=mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA):
        base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink2.MAV_MODE_FLAG_SAFETY_ARMED
        return self.pack(mavlink2.MAVLink_heartbeat_message(mav_type, autopilot, base, 15, 4, 3))

    def position(self, boot_ms, east_m, north_m, vx=0, vy=100, hdg=9000):
        lat, lon, _ = FRAME.to_geodetic(east_m, north_m)
        return self.pack(mavlink2.MAVLink_global_position_int_message(boot_ms, round(lat * 1e7), round(lon * 1e7),
                                                                      80000, 0, vx, vy, 0, hdg))

    def intent(self, payload, target=1, target_component=COMPANION_COMPONENT_ID, payload_type=FLEET_PAYLOAD_TYPE):
        return self.pack(mavlink2.MAVLink_tunnel_message(target, target_component, payload_type, len(payload),
                                                         list(payload) + [0] * (128 - len(payload))))


def member(own=1, key=None):
    signing = None if key is None else SigningSetup(key, True, wall_timestamp())
    return ArduPilotCodec(FRAME, signing=signing, autopilot_system_id=own, fleet=FLEET, poi_names=POIS)


def of(events, kind):
    return [e for e in events if isinstance(e, kind)]


def test_the_autopilot_is_the_one_with_the_own_system_id_whoever_is_heard_first():
    codec = member(own=2)
    assert codec.receive(Station(1).heartbeat(), 0.0) == []  # a peer's autopilot, heard first
    assert codec.target_system is None
    assert of(codec.receive(Station(2).heartbeat(), 0.1), Heartbeat)
    assert (codec.target_system, codec.mav.srcSystem) == (2, 2)


def test_a_pinned_system_id_alone_ignores_other_rovers_without_a_fleet():
    codec = ArduPilotCodec(FRAME, autopilot_system_id=5)
    assert codec.receive(Station(1).heartbeat(), 0.0) == []
    assert codec.target_system is None


def test_a_peers_autopilot_position_becomes_a_peer_position_and_never_the_own():
    codec = member()
    codec.receive(Station(1).heartbeat(), 0.0)
    peer = Station(2)
    assert codec.receive(peer.position(1000, 3.0, 4.0), 0.5) == []  # its autopilot not heard yet
    codec.receive(peer.heartbeat(), 0.6)
    events = codec.receive(peer.position(1100, 3.0, 4.0, vx=100, vy=0, hdg=9000), 0.7)
    (p,) = events
    assert isinstance(p, PeerPosition) and p.system_id == 2 and not of(events, Position)
    assert (p.east_m, p.north_m, p.speed_m_s) == (pytest.approx(3.0, abs=0.01), pytest.approx(4.0, abs=0.01), 1.0)
    assert p.yaw_rad == pytest.approx(0.0, abs=1e-9)  # heading 90 deg (east) is ENU yaw 0


def test_a_stranger_and_a_peers_companion_positions_are_ignored():
    codec = member()
    codec.receive(Station(1).heartbeat(), 0.0)
    stranger = Station(9)
    codec.receive(stranger.heartbeat(), 0.1)
    assert codec.receive(stranger.position(1000, 3.0, 4.0), 0.2) == []
    peer, companion = Station(2), Station(2, COMPANION_COMPONENT_ID)
    codec.receive(peer.heartbeat(), 0.3)
    assert codec.receive(companion.position(1000, 3.0, 4.0), 0.4) == []


def test_an_implausible_peer_position_is_dropped_and_counted():
    codec = member()
    codec.receive(Station(1).heartbeat(), 0.0)
    peer = Station(2)
    codec.receive(peer.heartbeat(), 0.1)
    assert of(codec.receive(peer.position(1000, 0.0, 0.0), 1.0), PeerPosition)
    assert not of(codec.receive(peer.position(1100, 0.0, 0.0, vx=30000), 1.1), PeerPosition)  # 300 m/s
    assert not of(codec.receive(peer.position(1200, 500.0, 0.0), 1.2), PeerPosition)  # 500 m in 0.2 s
    report = codec.input_report()
    assert any("fleet member 2" in rule for rule in report), report


def test_intents_round_trip_between_two_members():
    one, two = member(own=1), member(own=2)
    one.receive(Station(1).heartbeat(), 0.0)
    two.receive(Station(2).heartbeat(), 0.0)
    one.take_output()
    one.announce(0xDEADBEEF, ("B", "C"))
    events = two.receive(one.take_output(), 1.0)
    assert events == [PeerIntent(1.0, 1, ("B", "C"), 0xDEADBEEF)]


def test_an_intent_goes_to_each_other_member_companion():
    one = member(own=1)
    one.receive(Station(1).heartbeat(), 0.0)
    one.take_output()
    one.announce(7, ("A", "B"))
    frames = mavlink2.MAVLink(file=None).parse_buffer(one.take_output())
    assert [(m.target_system, m.target_component) for m in frames] == [(2, COMPANION_COMPONENT_ID),
                                                                       (3, COMPANION_COMPONENT_ID)]


def test_a_synthetic_partner_is_announced_as_no_mission_poi():
    one, two = member(own=1), member(own=2)
    one.receive(Station(1).heartbeat(), 0.0)
    two.receive(Station(2).heartbeat(), 0.0)
    one.take_output()
    one.announce(7, ("A", "A*"))
    (intent,) = two.receive(one.take_output(), 1.0)
    assert intent.cell == ("A", "")


def test_malformed_intents_change_nothing_and_are_counted():
    codec = member(own=1)
    codec.receive(Station(1).heartbeat(), 0.0)
    peer = Station(2, COMPANION_COMPONENT_ID)
    good = encode_intent(7, len(POIS), (0, 1))
    bad = [good[:-1], bytes([2]) + good[1:], encode_intent(7, 4, (0, 1)), encode_intent(7, 3, (0, 0)),
           encode_intent(7, 3, (0, 3)), encode_intent(7, 3, (NOT_A_POI, NOT_A_POI))]
    for payload in bad:
        assert not of(codec.receive(peer.intent(payload), 1.0), PeerIntent)
    assert sum(n for rule, n in codec.input_report().items() if "fleet member 2" in rule) == len(bad)
    # Addressed to another member, or another payload type: not ours, not counted.
    assert codec.receive(peer.intent(good, target=3), 1.0) == []
    assert codec.receive(peer.intent(good, payload_type=FLEET_PAYLOAD_TYPE + 1), 1.0) == []
    assert of(codec.receive(peer.intent(good), 1.0), PeerIntent)


def test_on_a_signed_link_unsigned_fleet_frames_are_refused():
    codec = member(own=1, key=KEY)
    codec.receive(Station(1, key=KEY).heartbeat(), 0.0)
    spoof = Station(2)  # no key
    codec.receive(spoof.heartbeat(), 0.1)
    assert codec.receive(spoof.position(1000, 1.0, 1.0), 0.2) == []
    assert codec.receive(Station(2, COMPANION_COMPONENT_ID).intent(encode_intent(7, 3, (0, 1))), 0.3) == []
    signed = Station(2, key=KEY)
    codec.receive(signed.heartbeat(), 0.4)
    assert of(codec.receive(signed.position(1000, 1.0, 1.0), 0.5), PeerPosition)
    assert codec.input_report()["unsigned or wrongly signed"] >= 3


def test_the_announcement_is_signed_on_a_signed_link():
    codec = member(own=1, key=KEY)
    codec.receive(Station(1, key=KEY).heartbeat(), 0.0)
    codec.take_output()
    codec.announce(7, ("A", "B"))
    receiver = member(own=2, key=KEY)
    receiver.receive(Station(2, key=KEY).heartbeat(), 0.0)
    assert of(receiver.receive(codec.take_output(), 1.0), PeerIntent)
    assert receiver.input_report() == {}
