"""Configuration of one mock rover: which autopilot it plays, where it boots and how it drives."""

from __future__ import annotations

from dataclasses import dataclass

from geo.enu import GeoPoint

PERSONALITIES = ("ardupilot", "px4")
FRAMES = ("skid", "ackermann")
SENSOR_LAYOUTS = ("rangefinder", "rangefinders", "proximity", "obstacle_distance")


@dataclass(frozen=True)
class RoverConfig:
    personality: str = "ardupilot"
    home: GeoPoint = GeoPoint(-35.363262, 149.165237, 584.0)  # ArduPilot SITL's default CMAC home
    heading_deg: float = 0.0  # compass heading at boot: 0 = north, 90 = east
    frame: str = "skid"
    seed: int = 1
    system_id: int = 1
    # Vehicle limits (a small field rover, roughly the ArduPilot SITL "rover" model).
    speed_max_m_s: float = 3.0
    # Speed response: demands act after response_delay_s and within these limits. None: the personality's
    # simulator's (personality.py).
    accel_max_m_s2: float | None = None
    decel_max_m_s2: float | None = None
    response_delay_s: float | None = None
    turn_rate_max_rad_s: float = 2.0
    yaw_accel_max_rad_s2: float = 6.0
    # Ackermann steering: wheelbase, wheel lock, the servo's first-order lag and slew rate. None: the car of
    # the personality's own simulator (ArduPilot's SITL rover or PX4's SIH rover, personality.py).
    wheelbase_m: float | None = None
    steer_max_rad: float | None = None
    steer_lag_s: float | None = None
    steer_slew_rad_s: float | None = None
    # A turn-rate controller between the turn rate asked for and the wheels (ArduPilot's ATC_STR_RAT_FF, _P,
    # _I, _IMAX: a steering output of -1..1, that share of full lock). None: the wheels take the angle the
    # turn rate needs at the current speed (PX4's SIH rover).
    steer_rate_ff: float | None = None
    steer_rate_p: float = 0.0
    steer_rate_i: float = 0.0
    steer_rate_imax: float = 1.0
    lat_accel_max_m_s2: float = 2.0  # ArduPilot ATC_TURN_MAX_G ~0.2 g
    body_radius_m: float = 0.35  # footprint used for contact with obstacles
    # Boot timing: the GPS gets a 3D fix, then the EKF sets its origin and has a position.
    gps_fix_delay_s: float = 1.0
    ekf_settle_s: float = 4.0
    # GPS: Gauss-Markov position error (EKF output) plus white noise on the raw fix.
    gps_bias_sigma_m: float = 0.05
    gps_bias_tau_s: float = 30.0
    gps_raw_noise_m: float = 0.3
    gps_dropout_every_s: float | None = None  # mean time between random dropouts; None = never
    gps_dropout_duration_s: float = 5.0
    # Range sensors (ray cast against the world). None: the personality's simulator's (personality.py).
    rangefinder_max_m: float | None = None
    rangefinder_min_m: float = 0.2
    rangefinder_fov_deg: float | None = None
    proximity_max_m: float = 10.0
    proximity_min_m: float = 0.2
    range_noise_m: float = 0.02
    range_rate_hz: float | None = None  # None: the personality's default stream rate
    sensors: str | None = None  # one of SENSOR_LAYOUTS; None: what the personality usually carries
    # Battery: linear drain so SYS_STATUS and BATTERY_STATUS move.
    battery_full_v: float = 12.6
    battery_empty_v: float = 10.5
    battery_hours: float = 4.0
    # ArduPilot builds of mid-2025 (the SITL this mock is checked against) send no COMMAND_ACK for a SET_MODE
    # message (GCS_MAVLINK::handle_set_mode); later ones ack it as command 11. PX4 always acks it as 176.
    ack_set_mode: bool = False
    # False: PARAM_REQUEST_LIST and PARAM_REQUEST_READ go unanswered, as behind a router that filters them or on
    # a link whose autopilot keeps its parameters to itself (what `chaos-patrol doctor` must report in one line).
    answers_params: bool = True
    # MAVLink 2 signing: with a 32-byte key, unsigned input is refused and output is signed.
    signing_key: bytes | None = None
    physics_dt_s: float = 0.02
    # Parameters set at boot over the personality's defaults, as SITL's --defaults files do: (name, value).
    params: tuple[tuple[str, float], ...] = ()

    def __post_init__(self):
        if self.personality not in PERSONALITIES:
            raise ValueError(f"personality must be one of {PERSONALITIES}, not {self.personality!r}")
        if self.frame not in FRAMES:
            raise ValueError(f"frame must be one of {FRAMES}, not {self.frame!r}")
        if self.sensors is not None and self.sensors not in SENSOR_LAYOUTS:
            raise ValueError(f"sensors must be one of {SENSOR_LAYOUTS}, not {self.sensors!r}")
        if self.signing_key is not None and len(self.signing_key) != 32:
            raise ValueError("signing_key must be 32 bytes")
        if self.physics_dt_s <= 0:
            raise ValueError("physics_dt_s must be positive")
