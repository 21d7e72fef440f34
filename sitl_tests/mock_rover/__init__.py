"""A pure-Python MAVLink 2 rover that behaves like ArduPilot Rover or PX4, for tests and for `mock-rover`.

Interface (stable; the daemon's integration tests build against it)::

    from geo.enu import GeoPoint
    from sitl_tests.mock_rover import MockRover, RoverConfig, World, Circle, Polygon, MockRoverServer

    rover = MockRover(RoverConfig(personality="ardupilot",          # or "px4"
                                  home=GeoPoint(lat, lon, alt_m), heading_deg=0.0,
                                  frame="skid",                     # or "ackermann"
                                  seed=1),
                      world=World([Polygon([(e, n), ...]), Circle(e, n, radius_m)]))

    port = rover.open_memory_port()   # one MAVLink channel with no transport (a GCS or a companion)
    port.send(data)                   # companion -> rover bytes, handled on the next step
    port.receive() -> bytes           # everything the rover sent to this port since the last call
    rover.step(dt_s)                  # advance simulated time: input, physics, sensors, streams, heartbeat
    rover.now_s                       # simulated seconds since the mock was created (monotonic; a
                                      # reboot restarts time_boot_ms in messages, not now_s)
    rover.truth                       # Truth(east_m, north_m, yaw_rad (ENU, from east, CCW), speed_m_s,
                                      #       mode (name), armed, contacts, in_contact, lat_deg, lon_deg)
    rover.statustexts                 # [(now_s, severity, text)] every STATUSTEXT sent
    rover.statustexts_heard           # [(now_s, severity, text)] every STATUSTEXT received (a companion's)
    rover.contact_log                 # [Contact(t_s, east_m, north_m, lat_deg, lon_deg, obstacle, kind)]: each
                                      # contact as it began, the obstacle by its index in world.obstacles
                                      # (a [sim] world keeps the order of its list) and kind "polygon"/"circle"
    rover.faults.packet_loss(p[, port]) / .packet_delay(s[, port]) / .cut_link(s[, port])
                .clear_link_faults() / .reboot(silent_s=2) / .gps_loss(s) / .gps_restore()
                .pilot_mode_change("HOLD") / .range_sensor_stuck("rangefinder"|"proximity")
                .range_sensor_stuck_at(distance_m[, sensor]) / .range_sensor_dead(...) / .range_sensor_restore(...)

    server = MockRoverServer(rover, urls=["udpout:127.0.0.1:14550", "tcpin:127.0.0.1:5760",
                                          "udpin:127.0.0.1:14551"], speedup=1.0)
    server.start(); ...; server.stop()   # a background thread pacing rover.step by wall clock x speedup
    with MockRoverServer(...) as server: # also a context manager
        server.addresses                 # {url: (host, port) actually bound}, for URLs with port 0
        with server.lock: rover.truth    # hold the lock to read or poke the rover while it runs
    server.error                         # an exception that stopped the server thread, else None

    from sitl_tests.mock_rover.client import LockstepClient
    client = LockstepClient(rover)       # a pymavlink client on a memory port: send(msg), run(seconds),
                                         # command(cmd, *params) -> COMMAND_ACK, goto(east_m, north_m),
                                         # received[type] / last(type) / log [(now_s, msg)]

Mode names are the autopilot's own: ArduPilot MANUAL, HOLD, GUIDED, RTL, ... (custom_mode numbers);
PX4 MANUAL, HOLD, OFFBOARD, RTL, ... (custom_mode = main << 16 | sub << 24). The world is ENU metres
about `RoverConfig.home`; `World.from_sim(spec, origin)` builds it from `companion.config.load_sim_world(path)`
(a mission file's [sim] section or a bare world file: the one reader of the world format), and
`rover_for(mission, personality)` builds the whole mock a loaded mission's [sim] section describes, and
`fleet_for(mission, personality, seed, [(system_id, (east_m, north_m)), ...])` several in one world, each
rover's body an obstacle in the others' (world.SharedWorld).
"""

from .config import RoverConfig
from .from_mission import fleet_for, rover_for
from .rover import Contact, MockRover, Truth
from .server import MockRoverServer
from .world import Circle, Polygon, World

__all__ = ["MockRover", "RoverConfig", "World", "Circle", "Polygon", "MockRoverServer", "Truth", "Contact", "rover_for",
           "fleet_for"]
