"""Vehicle adapters: one per autopilot family, turning MAVLink into patrol events and intents into MAVLink.

- `ardupilot.ArduPilotCodec`: sans-IO, bytes in -> events, intents -> bytes (pymavlink's MAVLink 2 codec);
  the runtime moves the bytes over UDP, TCP or serial.
- `px4.Px4Link`: PX4 through mavsdk (telemetry, Offboard, actions), with range messages through mavsdk's
  MavlinkDirect plugin.
- `px4_codec.Px4Codec`: sans-IO, the bytes mavsdk would exchange with PX4, for the lockstep simulation;
  it shares the decoding (`px4_decode`) and the setpoints (`px4_offboard`) with the mavsdk driver.

Adapters translate and never decide: which mode to ask for and when, what to send each tick, all come from
the patrol state machine. What they report beyond the patrol's events (command acks, autopilot text) is a
`LinkNote` for the track log.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class LinkNote:
    t_s: float
    kind: str
    detail: str


COMPANION_COMPONENT_ID = 191  # MAV_COMP_ID_ONBOARD_COMPUTER

# The telemetry the patrol needs, asked for by SET_MESSAGE_INTERVAL: message id (common.xml; plain numbers so
# that the PX4 adapter needs no pymavlink) -> interval in microseconds.
GLOBAL_POSITION_INT, ATTITUDE, DISTANCE_SENSOR, GPS_RAW_INT, GPS_GLOBAL_ORIGIN = 33, 30, 132, 24, 49
OBSTACLE_DISTANCE, HOME_POSITION = 330, 242
STREAMS_US = {GLOBAL_POSITION_INT: 100_000, ATTITUDE: 100_000, DISTANCE_SENSOR: 100_000, GPS_RAW_INT: 500_000,
              GPS_GLOBAL_ORIGIN: 1_000_000}
# PX4 also sends OBSTACLE_DISTANCE (ArduPilot only takes it in), and its HOME_POSITION tells the adapter
# that the EKF origin is set.
PX4_STREAMS_US = STREAMS_US | {OBSTACLE_DISTANCE: 100_000, HOME_POSITION: 1_000_000}
