"""PX4 Offboard without mavsdk: the setpoints a patrol intent becomes (shared with the mavsdk driver) and the
lockstep codec that sends them as mavsdk would."""

import math
import struct

import pytest
from pymavlink.dialects.v20 import common as M

from companion.adapters.px4_codec import (MASK_POSITION, MASK_POSITION_VELOCITY, MASK_VELOCITY, OFFBOARD_GRACE_S,
                                          RESEND_INTERVAL_S, Px4Codec, airframe_of)
from companion.adapters.px4_offboard import (TURN_ANGLE_RAD, GlobalTarget, LocalTarget, OffboardSetpoints,
                                             VelocityTarget)
from companion.avoidance import STOP, Drive, Heading, TurnOnSpot
from companion.patrol import Heartbeat, Position, PositionTarget, RequestControl, SteeringReport
from geo.enu import GeoPoint, LocalFrame

FRAME = LocalFrame(GeoPoint(44.4268, 26.1025, 80.0))
POSE = Position(0.0, 3.0, 4.0, math.radians(90.0), 0.0)  # facing north


def test_mavsdk_masks_ignore_accelerations_the_yaw_rate_and_what_the_setpoint_leaves_out():
    # MAVSDK offboard_impl.cpp: send_position_global, send_position_velocity_ned, send_velocity_ned.
    assert MASK_POSITION == 0b1001_1111_1000
    assert MASK_POSITION_VELOCITY == 0b1001_1100_0000
    assert MASK_VELOCITY == 0b1001_1100_0111


def test_a_turn_on_the_spot_is_a_slow_velocity_to_the_side_and_a_stop_holds_where_it_began():
    setpoints = OffboardSetpoints()
    left = setpoints.setpoint(TurnOnSpot(0.5), POSE, FRAME, None)
    assert isinstance(left, VelocityTarget)
    assert math.atan2(left.vel_north_m_s, left.vel_east_m_s) == pytest.approx(math.radians(90.0) + TURN_ANGLE_RAD)
    stop = setpoints.setpoint(STOP, POSE, FRAME, None)
    moved = Position(1.0, 5.0, 6.0, 0.0, 0.2)
    assert setpoints.setpoint(STOP, moved, FRAME, None) == stop  # latched: a hold that followed would drag
    east, north, _ = FRAME.to_enu(stop.lat_deg, stop.lon_deg)
    assert (float(east), float(north)) == pytest.approx((3.0, 4.0), abs=1e-6)
    assert setpoints.setpoint(Drive(-0.3, 0.0), moved, FRAME, None) == stop  # PX4 cannot back up: a stop


def test_a_heading_is_a_north_east_velocity_and_a_target_is_local_ned_once_the_ekf_origin_is_known():
    setpoints = OffboardSetpoints()
    v = setpoints.setpoint(Heading(0.0, 1.0), POSE, FRAME, None)  # due east
    assert (v.vel_north_m_s, v.vel_east_m_s, v.yaw_deg) == pytest.approx((0.0, 1.0, 90.0), abs=1e-9)
    target = PositionTarget(10.0, 20.0, 0.5, -0.5, 0.0)
    assert isinstance(setpoints.setpoint(target, POSE, FRAME, None), GlobalTarget)
    local = setpoints.setpoint(target, POSE, FRAME, FRAME)
    assert isinstance(local, LocalTarget)
    assert (local.north_m, local.east_m, local.vel_north_m_s, local.vel_east_m_s) == \
        pytest.approx((20.0, 10.0, -0.5, 0.5), abs=1e-6)


class Autopilot:
    """A PX4 heartbeat and replies, encoded as the autopilot (system 7, component 1)."""

    def __init__(self):
        self.mav = M.MAVLink(None, srcSystem=7, srcComponent=1)

    def heartbeat(self, main_mode: int, armed: bool = True) -> bytes:
        base = M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (M.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
        return self.mav.heartbeat_encode(M.MAV_TYPE_GROUND_ROVER, M.MAV_AUTOPILOT_PX4, base, main_mode << 16,
                                         M.MAV_STATE_ACTIVE).pack(self.mav)


def sent(codec: Px4Codec, kinds=("SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT",
                                  "COMMAND_LONG")) -> list:
    parser = M.MAVLink(None)
    return [m for m in parser.parse_buffer(codec.take_output()) or [] if m.get_type() in kinds]


def test_the_codec_finds_px4_asks_for_streams_and_reads_the_airframe():
    codec, px4 = Px4Codec(FRAME), Autopilot()
    events = codec.receive(px4.heartbeat(4), 0.0)
    assert any(isinstance(e, Heartbeat) for e in events)
    out = sent(codec, ("COMMAND_LONG", "PARAM_REQUEST_READ"))
    assert {m.get_type() for m in out} == {"COMMAND_LONG", "PARAM_REQUEST_READ"}
    assert all(m.target_system == 7 and m.get_srcSystem() == 7 for m in out if m.get_type() == "COMMAND_LONG")
    bytewise = struct.unpack("<f", struct.pack("<i", 5))[0]
    reply = px4.mav.param_value_encode(b"CA_AIRFRAME", bytewise, M.MAV_PARAM_TYPE_INT32, 1, 0).pack(px4.mav)
    assert airframe_of(bytewise) == 5
    assert [e.steering for e in codec.receive(reply, 0.1) if isinstance(e, SteeringReport)] == ["ackermann"]
    stranger = M.MAVLink(None, srcSystem=9, srcComponent=1)
    hb = stranger.heartbeat_encode(M.MAV_TYPE_GROUND_ROVER, M.MAV_AUTOPILOT_PX4, 0, 0, 0).pack(stranger)
    assert codec.receive(hb, 0.2) == []  # another vehicle on the network is not ours


def test_the_last_setpoint_is_repeated_at_20_hz_until_px4_stays_out_of_offboard():
    codec, px4 = Px4Codec(FRAME), Autopilot()
    codec.receive(px4.heartbeat(4), 0.0)
    codec.take_output()
    codec.execute(RequestControl())  # before any setpoint mavsdk refuses start(): nothing goes out
    assert sent(codec) == [] and any(n.kind == "refused" for n in codec.receive(b"", 0.0))
    codec.execute(Heading(0.0, 1.0))
    assert [m.get_type() for m in sent(codec)] == ["SET_POSITION_TARGET_LOCAL_NED"]
    repeats = 0
    t = 0.0
    while t < 1.0:
        t += 0.01
        codec.advance(t)
        repeats += len(sent(codec))
    assert repeats == pytest.approx(1.0 / RESEND_INTERVAL_S, abs=1)
    codec.execute(RequestControl())
    assert [m.command for m in sent(codec)] == [M.MAV_CMD_DO_SET_MODE]
    codec.receive(px4.heartbeat(4), t + 1.0)  # still HOLD within the grace: keep streaming
    codec.advance(t + 1.0)
    assert len(sent(codec)) == 1
    codec.receive(px4.heartbeat(4), t + OFFBOARD_GRACE_S + 0.5)
    codec.advance(t + OFFBOARD_GRACE_S + 0.6)
    assert sent(codec) == []
