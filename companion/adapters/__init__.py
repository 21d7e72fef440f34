"""Vehicle adapters: one per autopilot family, turning MAVLink into patrol events and intents into MAVLink.

- `ardupilot.ArduPilotCodec`: sans-IO, bytes in -> events, intents -> bytes (pymavlink's MAVLink 2 codec);
  the runtime moves the bytes over UDP, TCP or serial.
- `px4.Px4Link`: PX4 through mavsdk (telemetry, Offboard, actions), with range messages through mavsdk's
  MavlinkDirect plugin.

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
