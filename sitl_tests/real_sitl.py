"""Real autopilots for the test tier: ArduPilot Rover SITL and PX4 SITL (SIH rover) from prebuilt bundles.

`CHAOS_PATROL_SITL_DIR` names the folder holding `ardupilot-rover/` and `px4-rover/` (each started by its
`start` script); by default the `shared/sitl` beside the checkout. Every SITL is started in its own process
group, on an instance no other SITL of ours holds (a lock file per instance) and whose ports nothing else
listens on, and stopped by killing that group: nothing is left running or listening.

A `Sitl` keeps a second MAVLink link of its own (the watcher), on which it reads the vehicle's ground truth:
position (and ArduPilot's simulated true position, SIMSTATE), every mode and arming change, PX4's own
position target, range readings; and on which it plays the pilot (set_mode, arm, reboot, parameters,
signing). A SITL that dies or stops answering raises `SitlDied` with the tail of its log: from `check()`
and `wait()`, and, once `fail_fast()` is on, in the main thread wherever the test is waiting. A bundle that
is missing, truncated or not executable raises `SitlUnavailable` with one line, before anything is started.
"""

from __future__ import annotations

import atexit
import fcntl
import math
import os
import signal
import socket
import struct
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

from sitl_tests.courses import POSTS_ORIGIN  # noqa: E402

M = mavutil.mavlink
SITL_DIR_ENV = "CHAOS_PATROL_SITL_DIR"
DEFAULT_SITL_DIR = Path(__file__).resolve().parents[2] / "shared" / "sitl"
SILENCE_LIMIT_S = 10.0  # no HEARTBEAT on the watcher for this long: the SITL has stopped answering
BOOT_SPEEDUP = 10  # ArduPilot boots (EKF, arming checks: ~45 s of its clock) at this speedup ...
BOOTED_S = 60.0  # ... until its clock reads this, then runs at real time
BOOT_TIMEOUT_S = 60.0
INSTANCES = range(1, 40)  # instance 0 is left to a user's own SITL
LOCK_DIR = Path(tempfile.gettempdir())
LOG_TAIL_LINES = 30
GUARD_SIGNAL = signal.SIGUSR1  # how fail_fast() interrupts the main thread
SIGNING_EPOCH_UNIX_S = 1420070400  # MAVLink signing timestamps: 10 us units since 2015-01-01
FORCE_REBOOT = 20190226  # ArduPilot's param6 that lets a reboot through while armed (GCS_Common.cpp)

# Range sensors, as parameter sets: one forward SITL rangefinder; or a 360 degree lidar (proximity sectors).
FORWARD_RANGEFINDER = {"RNGFND1_TYPE": 100, "RNGFND1_ORIENT": 0, "RNGFND1_MIN": 0.2, "RNGFND1_MAX": 10,
                       "SIM_SONAR_ROT": 0}
# Rover's own proximity avoidance off (AVOID_ENABLE 1, fence only), as the checklist says: left at its default
# 3 it backs the rover away from every post within AVOID_MARGIN and the daemon's turns never finish.
LIDAR_360 = {"SERIAL4_PROTOCOL": 11, "PRX1_TYPE": 5, "AVOID_ENABLE": 1}
LIDAR_ARGS = ("--serial4", "sim:rplidara2")


class SitlUnavailable(Exception):
    """The bundle is missing or unusable: one line naming what."""


class SitlDied(AssertionError):
    """The SITL exited or stopped answering mid-test (args: the message with the log's tail[, first])."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


def sitl_dir() -> Path:
    return Path(os.environ.get(SITL_DIR_ENV) or DEFAULT_SITL_DIR)


def bundle(name: str) -> Path:
    """The bundle's folder, or SitlUnavailable naming in one line what is missing, truncated or not executable."""
    root = sitl_dir()
    if not root.is_dir():
        raise SitlUnavailable(f"no SITL bundles at {root} (set {SITL_DIR_ENV} to a folder with ardupilot-rover/ "
                              f"and px4-rover/)")
    binary = {"ardupilot-rover": "bin/ardurover", "px4-rover": "bin/px4"}[name]
    folder = root / name
    for path in (folder / "start", folder / binary):
        if not path.is_file():
            raise SitlUnavailable(f"no {path} (set {SITL_DIR_ENV} to a folder with {name}/)")
        if not os.access(path, os.X_OK):
            raise SitlUnavailable(f"{path} is not executable")
    if problem := _elf_problem(folder / binary):
        raise SitlUnavailable(f"{folder / binary} {problem}")
    if subprocess.run(["bash", "-n", str(folder / "start")], capture_output=True).returncode != 0:
        raise SitlUnavailable(f"{folder / 'start'} is not a complete shell script")
    if name == "ardupilot-rover" and not (folder / "ardupilot/Tools/autotest/default_params/rover.parm").is_file():
        raise SitlUnavailable(f"no rover.parm under {folder}/ardupilot/Tools/autotest/default_params")
    return folder


def _elf_problem(path: Path) -> str | None:
    """Why the file is no whole x86-64 ELF executable (a copy cut short ends before its segments or its section
    header table), or None."""
    size = path.stat().st_size
    with open(path, "rb") as fh:
        head = fh.read(64)
        if len(head) < 64 or head[:4] != b"\x7fELF" or head[4] != 2 or head[5] != 1:
            return "is not a 64-bit little-endian ELF file"
        phoff, shoff = struct.unpack_from("<QQ", head, 32)
        phentsize, phnum, shentsize, shnum = struct.unpack_from("<HHHH", head, 54)
        if shoff + shentsize * shnum > size or phoff + phentsize * phnum > size:
            return f"is truncated ({size} bytes, its headers reach beyond)"
        fh.seek(phoff)
        table = fh.read(phentsize * phnum)
    for i in range(phnum):
        _, _, offset, _, _, filesz = struct.unpack_from("<IIQQQQ", table, i * phentsize)
        if offset + filesz > size:
            return f"is truncated ({size} bytes, a segment ends at {offset + filesz})"
    return None


def _port_free(kind: int, port: int) -> bool:
    """Nothing binds the port. TCP binds with SO_REUSEADDR, so that connections of a stopped SITL still in
    TIME_WAIT do not count; without it, as UDP binds, any socket on the port does."""
    with socket.socket(socket.AF_INET, kind) as s:
        if kind == socket.SOCK_STREAM:
            s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("0.0.0.0", port))
        except OSError:
            return False
    return True


class _InstanceLock:
    """An instance number held by this process until released (a lock file, so parallel test workers and
    other checkouts on the machine never share one), whose ports were free when it was taken."""

    def __init__(self, family: str, ports_of, busy_extra=lambda n: False, instances=INSTANCES):
        for n in instances:
            fh = open(LOCK_DIR / f"chaos-patrol-sitl-{family}-{n}.lock", "w")
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                fh.close()
                continue
            if busy_extra(n) or not all(_port_free(k, p) for k, p in ports_of(n)):
                fh.close()
                continue
            self.number, self._fh = n, fh
            return
        raise SitlUnavailable(f"no free {family} SITL instance among {min(instances)}-{max(instances)}")

    def release(self) -> None:
        self._fh.close()


@dataclass
class Watch:
    """What the watcher link has seen of the vehicle."""

    track: list[tuple[float, float, float, float, int]] = field(default_factory=list)  # (t_s, lat, lon, yaw_deg, boot_ms)
    truth: list[tuple[float, float, float]] = field(default_factory=list)  # ArduPilot's SIMSTATE: (t_s, lat, lon)
    modes: list[tuple[float, int, bool]] = field(default_factory=list)  # (t_s, custom_mode, armed) at each change
    # POSITION_TARGET_GLOBAL_INT: (t_s, lat_int, lon_int), the point the autopilot's own controller is holding
    # (PX4 reports it outside Offboard: its Hold point)
    targets: list[tuple[float, int, int]] = field(default_factory=list)
    mode: int | None = None
    armed: bool = False
    last_heartbeat_s: float = 0.0
    texts: list[str] = field(default_factory=list)
    ranges: dict[int, float] = field(default_factory=dict)  # sensor id -> last distance, m
    boots: int = 0  # how often time_boot_ms went back
    mission_replies: list = field(default_factory=list)  # MISSION_REQUEST(_INT) / MISSION_ACK to the watcher
    health: int = 0  # SYS_STATUS onboard_control_sensors_health, last heard


class Sitl:
    """A started SITL: its process group, its links and the watcher."""

    def __init__(self, personality: str, process: subprocess.Popen | None, pgid: int, run_dir: Path,
                 log_path: Path, lock: _InstanceLock, daemon_url: str, watch_url: str, ports: list[tuple[int, int]],
                 system_id: int = 1):
        self.personality, self.process, self.pgid = personality, process, pgid
        self.system_id = system_id
        self.run_dir, self.log_path, self._lock = run_dir, log_path, lock
        self.instance = lock.number
        self.daemon_url, self.watch_url, self.ports = daemon_url, watch_url, ports
        self.watch = Watch()
        self.link = None
        self._stop = threading.Event()
        self._reader: threading.Thread | None = None
        self.lock = threading.Lock()  # held by the watcher while it updates self.watch
        atexit.register(self._kill_at_exit)
        self._guard: tuple | None = None
        self._guard_failure: SitlDied | None = None
        self._died = False
        self._death_lock = threading.Lock()

    # -- lifetime ------------------------------------------------------------------------------------------
    def log_tail(self, lines: int = LOG_TAIL_LINES) -> str:
        try:
            text = self.log_path.read_text(errors="replace").splitlines()
        except OSError:
            return "(no log)"
        return "\n".join(text[-lines:])

    def alive(self) -> bool:
        if self.process is not None:  # ArduPilot: the script execs the binary, so the child is the SITL
            return self.process.poll() is None
        return _group_alive(self.pgid)

    def check(self) -> None:
        """SitlDied unless the SITL runs and has answered within SILENCE_LIMIT_S."""
        self._death()

    def _death(self) -> bool:
        """As check(); True when it raised for the first time (the guard then interrupts the test, unless a
        wait in the test's own thread saw it first)."""
        problem = None
        if not self.alive():
            problem = "exited"
        else:
            silent_s = time.monotonic() - self.watch.last_heartbeat_s
            if self.watch.last_heartbeat_s and silent_s > SILENCE_LIMIT_S:
                problem = f"silent for {silent_s:.0f} s"
        if problem is None:
            return False
        with self._death_lock:
            first, self._died = not self._died, True
        raise SitlDied(f"{self.personality} SITL (instance {self.instance}) {problem}; its log:\n{self.log_tail()}",
                       first)

    def wait(self, cond, timeout_s: float, what: str, poll_s: float = 0.2):
        """Wait for cond() to be truthy, checking the SITL is alive; AssertionError naming `what` on timeout."""
        deadline = time.monotonic() + timeout_s
        while True:
            with self.lock:
                got = cond()
            if got:
                return got
            self.check()
            if time.monotonic() > deadline:
                raise AssertionError(f"{what}: not within {timeout_s:.0f} s; the {self.personality} SITL's log:\n"
                                     f"{self.log_tail(12)}")
            time.sleep(poll_s)

    def _kill_at_exit(self) -> None:
        """The last resort against a SITL outliving its test run (a test process that dies unawares)."""
        try:
            os.killpg(self.pgid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass

    def fail_fast(self, poll_s: float = 0.5) -> None:
        """From now on a SITL that dies or falls silent raises SitlDied (with its log's tail) in the main thread,
        wherever the test is waiting - a socket read, a sleep, an event loop - within poll_s of check() seeing
        it, not when the test's own timeout runs out. Ends at stop(). Only from the main thread (a signal)."""
        if threading.current_thread() is not threading.main_thread() or self._guard is not None:
            return
        previous = signal.getsignal(GUARD_SIGNAL)

        def raise_failure(signum, frame):
            if self._guard_failure is not None:
                failure, self._guard_failure = self._guard_failure, None
                raise failure
            if callable(previous):
                previous(signum, frame)

        signal.signal(GUARD_SIGNAL, raise_failure)
        done = threading.Event()
        main = threading.main_thread().ident

        def guard():
            while not done.wait(poll_s):
                try:
                    self._death()
                except SitlDied as exc:
                    if exc.args[1]:  # nobody has raised it in the test's own thread yet
                        self._guard_failure = SitlDied(exc.args[0])
                        signal.pthread_kill(main, GUARD_SIGNAL)
                    return

        thread = threading.Thread(target=guard, name=f"guard-{self.personality}", daemon=True)
        thread.start()
        self._guard = (thread, done, previous)

    def _end_guard(self) -> None:
        if self._guard is None:
            return
        thread, done, previous = self._guard
        self._guard = None
        done.set()
        thread.join(5.0)
        self._guard_failure = None  # a failure not delivered yet is moot: the SITL is being stopped
        if threading.current_thread() is threading.main_thread():
            signal.signal(GUARD_SIGNAL, previous if previous is not None else signal.SIG_DFL)

    def stop(self) -> None:
        """Kill the group, close the watcher, free the instance. Safe to call twice."""
        for _ in range(3):
            try:
                self._end_guard()
                break
            except SitlDied:  # the guard fired while being ended: the SITL is being stopped anyway
                continue
        atexit.unregister(self._kill_at_exit)
        self._stop.set()
        if self._reader is not None:
            self._reader.join(5.0)
        if self.link is not None:
            try:
                self.link.close()
            except (AttributeError, OSError):  # a TCP link left half-closed by a reconnect that failed
                pass
        for sig, wait_s in ((signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            try:
                os.killpg(self.pgid, sig)
            except ProcessLookupError:
                break
            deadline = time.monotonic() + wait_s
            while time.monotonic() < deadline and _group_alive(self.pgid):
                if self.process is not None:
                    self.process.poll()
                time.sleep(0.05)
            if not _group_alive(self.pgid):
                break
        if self.process is not None:
            try:
                self.process.wait(5.0)
            except subprocess.TimeoutExpired:
                pass
        self._lock.release()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()

    # -- the watcher ---------------------------------------------------------------------------------------
    def open_watch(self, timeout_s: float = 20.0) -> None:
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                self.link = mavutil.mavlink_connection(self.watch_url, source_system=254, source_component=190,
                                                       autoreconnect=True)
                break
            except (ConnectionRefusedError, OSError):
                self.check()
                if time.monotonic() > deadline:
                    raise SitlDied(f"cannot connect to {self.watch_url}; the SITL's log:\n{self.log_tail()}")
                time.sleep(0.2)
        self._reader = threading.Thread(target=self._read, name=f"watch-{self.personality}", daemon=True)
        self._reader.start()
        self.wait(lambda: self.watch.last_heartbeat_s, timeout_s, "a HEARTBEAT on the watcher link")
        self.request_streams()

    def request_streams(self) -> None:
        """The watcher's streams at 10 Hz: the position and, from ArduPilot's simulator, the true one."""
        self.request_interval(M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10.0)
        if self.personality == "ardupilot":
            self.request_interval(M.MAVLINK_MSG_ID_SIMSTATE, 10.0)
        else:
            self.request_interval(M.MAVLINK_MSG_ID_POSITION_TARGET_GLOBAL_INT, 2.0)

    def send(self, fn, *args) -> None:
        with self.lock:
            fn(*args)

    def request_interval(self, msg_id: int, hz: float) -> None:
        self.send(self.link.mav.command_long_send, self.system_id, 1, M.MAV_CMD_SET_MESSAGE_INTERVAL, 0, msg_id, 1e6 / hz,
                  0, 0, 0, 0, 0)

    def command(self, cmd: int, *params: float) -> None:
        p = list(params) + [0.0] * (7 - len(params))
        self.send(self.link.mav.command_long_send, self.system_id, 1, cmd, 0, *p)

    def set_param(self, name: str, value: float) -> None:
        self.send(self.link.mav.param_set_send, self.system_id, 1, name.encode(), float(value), M.MAV_PARAM_TYPE_REAL32)

    # -- what a pilot or a ground station does, from the watcher link ---------------------------------------
    def set_mode(self, custom_mode: int, sub_mode: int = 0) -> None:
        """MAV_CMD_DO_SET_MODE with a custom mode: ArduPilot's mode number; PX4's main mode (and sub mode)."""
        self.command(M.MAV_CMD_DO_SET_MODE, M.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom_mode, sub_mode)

    def arm(self) -> None:
        self.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)

    def setup_signing(self, key: bytes) -> None:
        """Key ArduPilot's MAVLink 2 signing from the watcher, then sign the watcher link with it.

        GCS_Signing.cpp: SETUP_SIGNING is taken on any link while disarmed (refused armed), stored, and
        applied at once to every link: from then on the autopilot signs all it sends and refuses unsigned
        or wrongly signed frames on every link but SERIAL0 (channel 0, taken for a secure USB port), except
        RADIO_STATUS. Its timestamp starts a minute past initial_timestamp; a new stream is accepted while
        no more than a minute behind it, so the key's timestamp is set a minute back."""
        initial = int((time.time() - SIGNING_EPOCH_UNIX_S - 60.0) * 1e5)
        self.send(self.link.mav.setup_signing_send, self.system_id, 1, key, initial)
        time.sleep(0.5)  # let the unsigned SETUP_SIGNING leave before this link signs
        with self.lock:
            self.link.setup_signing(key, sign_outgoing=True)

    def upload(self, rows: list[tuple], mission_type: int, timeout_s: float = 20.0) -> int:
        """Upload a list from the watcher link, as a ground station does (sitl_tests.mission_upload rows);
        returns the MISSION_ACK result."""
        with self.lock:
            self.watch.mission_replies.clear()
        self.send(self.link.mav.mission_count_send, self.system_id, 1, len(rows), mission_type)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self.lock:
                replies, self.watch.mission_replies[:] = list(self.watch.mission_replies), []
            for msg in replies:
                if msg.mission_type != mission_type:
                    continue
                if msg.get_type() == "MISSION_ACK":
                    return msg.type
                frame, command, params, lat, lon = rows[msg.seq]
                self.send(self.link.mav.mission_item_int_send, self.system_id, 1, msg.seq, frame, command, 0, 1,
                          *params, round(lat * 1e7), round(lon * 1e7), 0.0, mission_type)
            self.check()
            time.sleep(0.02)
        raise AssertionError(f"no MISSION_ACK for the upload of {len(rows)} items within {timeout_s:g} s")

    def reboot(self, timeout_s: float = 30.0) -> None:
        """MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN 1, forced (ArduPilot refuses a reboot while armed unless param6 is
        20190226), then what start_ardupilot does: ArduPilot SITL re-execs itself with its command line, so it
        boots at BOOT_SPEEDUP again (SIM_SPEEDUP 1 does not survive the reboot) until its clock reads BOOTED_S,
        and is then put back to real time."""
        boots = self.watch.boots
        self.command(M.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1, 0, 0, 0, 0, FORCE_REBOOT)
        self.wait(lambda: self.watch.boots > boots, timeout_s, "the autopilot rebooting")
        _wait_booted(self)
        self.set_param("SIM_SPEEDUP", 1)
        self.wait(lambda: _real_time(self), 15.0, "SIM_SPEEDUP 1 taking effect after the reboot")

    def _positions(self, since_s: float, truth: bool) -> list:
        rows = self.watch.truth if truth and self.watch.truth else self.watch.track
        return [r for r in rows if r[0] >= since_s]

    def moved_m(self, since_s: float, truth: bool = True) -> float:
        """How far the vehicle got from where it was at since_s (monotonic), by the simulator's own position
        where there is one (ArduPilot's SIMSTATE), else the autopilot's."""
        rows = self._positions(since_s, truth)
        if not rows:
            return 0.0
        lat0, lon0 = rows[0][1], rows[0][2]
        return max(_flat_m(lat0, lon0, r[1], r[2]) for r in rows)

    def driven_m(self, since_s: float, truth: bool = True, step_s: float = 0.5) -> float:
        """The length of the path driven since since_s, from positions step_s apart (so that noise at rest
        does not add up)."""
        rows, total, last = self._positions(since_s, truth), 0.0, None
        for r in rows:
            if last is None or r[0] - last[0] >= step_s:
                if last is not None:
                    total += _flat_m(last[1], last[2], r[1], r[2])
                last = r
        return total

    def _read(self) -> None:
        last_hb_sent, last_boot_ms = 0.0, None
        while not self._stop.is_set():
            if time.monotonic() - last_hb_sent > 1.0:
                try:
                    self.send(self.link.mav.heartbeat_send, M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                except OSError:
                    pass
                last_hb_sent = time.monotonic()
            try:
                msg = self.link.recv_match(blocking=True, timeout=0.2)
            except (OSError, ValueError):
                time.sleep(0.1)
                continue
            now = time.monotonic()
            if msg is None or msg.get_srcSystem() != self.system_id or msg.get_srcComponent() != 1:
                continue
            kind = msg.get_type()
            rebooted = False
            with self.lock:
                w = self.watch
                if kind == "HEARTBEAT":
                    w.last_heartbeat_s = now
                    armed = bool(msg.base_mode & M.MAV_MODE_FLAG_SAFETY_ARMED)
                    if (msg.custom_mode, armed) != (w.mode, w.armed) or not w.modes:
                        w.modes.append((now, msg.custom_mode, armed))
                    w.mode, w.armed = msg.custom_mode, armed
                elif kind == "GLOBAL_POSITION_INT":
                    if last_boot_ms is not None and msg.time_boot_ms + 2000 < last_boot_ms:
                        w.boots += 1
                        rebooted = True
                    last_boot_ms = msg.time_boot_ms
                    w.track.append((now, msg.lat * 1e-7, msg.lon * 1e-7, msg.hdg / 100.0, msg.time_boot_ms))
                elif kind == "POSITION_TARGET_GLOBAL_INT":
                    w.targets.append((now, msg.lat_int, msg.lon_int))
                elif kind == "SIMSTATE":
                    w.truth.append((now, msg.lat * 1e-7, msg.lng * 1e-7))
                elif kind == "STATUSTEXT":
                    w.texts.append(msg.text)
                elif kind == "DISTANCE_SENSOR":
                    w.ranges[msg.id] = msg.current_distance / 100.0
                elif kind in ("MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK") and msg.target_system == 254:
                    w.mission_replies.append(msg)
                elif kind == "SYS_STATUS":
                    w.health = msg.onboard_control_sensors_health
            if rebooted:  # a new boot streams its defaults again
                try:
                    self.request_streams()
                except OSError:
                    pass


def _read(path: Path) -> str:
    try:
        return path.read_text(errors="replace")
    except OSError:
        return ""


def _last_line(path: Path) -> str:
    lines = [line for line in _read(path).splitlines() if line.strip()]
    return lines[-1].strip() if lines else "no output"


def _flat_m(lat0: float, lon0: float, lat1: float, lon1: float) -> float:
    """Distance in metres between two nearby points (equirectangular: ample over a test course)."""
    north = math.radians(lat1 - lat0) * 6_371_000.0
    east = math.radians(lon1 - lon0) * 6_371_000.0 * math.cos(math.radians(lat0))
    return math.hypot(north, east)


def _group_alive(pgid: int) -> bool:
    """Some process of the group runs (a zombie left to be reaped does not count)."""
    try:
        os.killpg(pgid, 0)
    except ProcessLookupError:
        return False
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            return True
    return False


def _ardupilot_ports(n: int) -> list[tuple[int, int]]:
    base = 5760 + 10 * n
    return [(socket.SOCK_STREAM, base), (socket.SOCK_STREAM, base + 2), (socket.SOCK_STREAM, base + 3),
            (socket.SOCK_DGRAM, 5501 + 10 * n)]


def start_ardupilot(work: Path, model: str = "rover", params: dict | None = None, args: tuple[str, ...] = (),
                    home: tuple[float, float] = POSTS_ORIGIN, alt_m: float = 50.0, heading_deg: float = 0.0,
                    instances=INSTANCES) -> Sitl:
    """ArduPilot Rover SITL (`model` rover: Ackermann; rover-skid: skid steer, with rover-skid.parm), booted
    until its arming checks pass and then running at real time. SERIAL0 is the daemon's, SERIAL1 the watcher's.
    `args` may name "{instance}" (replaced by the instance number), e.g. for a serial port of its own."""
    folder = bundle("ardupilot-rover")
    lock = _InstanceLock("ardupilot", _ardupilot_ports, instances=instances)
    run_dir = Path(tempfile.mkdtemp(prefix=f"ardupilot-{lock.number}-", dir=work))
    extra = []
    if model == "rover-skid":
        extra.append(str(folder / "ardupilot/Tools/autotest/default_params/rover-skid.parm"))
    if params:
        parm = run_dir / "extra.parm"
        parm.write_text("".join(f"{k} {v}\n" for k, v in params.items()), encoding="ascii")
        extra.append(str(parm))
    env = {**os.environ, "SITL_RUNDIR": str(run_dir / "sitl"), "SITL_MODEL": model, "SITL_NOWAIT": "1",
           "SITL_SPEEDUP": str(BOOT_SPEEDUP), "SITL_INSTANCE": str(lock.number), "SITL_EXTRA_PARM": ",".join(extra),
           "SITL_ARGS": " ".join(a.replace("{instance}", str(lock.number)) for a in args)}
    log_path = run_dir / "sitl.log"
    with open(log_path, "wb") as log:
        proc = subprocess.Popen([str(folder / "start"), f"{home[0]},{home[1]},{alt_m},{heading_deg}"], env=env,
                                stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True)
    base = 5760 + 10 * lock.number
    sitl = Sitl("ardupilot", proc, proc.pid, run_dir, log_path, lock, f"tcp:127.0.0.1:{base}",
                f"tcp:127.0.0.1:{base + 2}", _ardupilot_ports(lock.number))
    try:
        try:
            sitl.open_watch()
        except SitlDied:
            if "Starting sketch" not in _read(log_path):  # the binary never ran: the bundle is at fault
                raise SitlUnavailable(f"{folder / 'start'} exited ({proc.poll()}) without starting ArduPilot: "
                                      f"{_last_line(log_path)}") from None
            raise
        _wait_booted(sitl)
        sitl.set_param("SIM_SPEEDUP", 1)
        sitl.wait(lambda: _real_time(sitl), 15.0, "SIM_SPEEDUP 1 taking effect")
    except BaseException:
        sitl.stop()
        raise
    return sitl


def _wait_booted(sitl: Sitl) -> None:
    """Until the autopilot's clock reads BOOTED_S: its EKF then uses GPS and it accepts arming at once.
    (SYS_STATUS's pre-arm bit is set seconds before "AHRS: not using configured AHRS type" stops refusing,
    and an arm-and-disarm probe at the boot speedup upsets the EKF for a while.)"""
    sitl.wait(lambda: sitl.watch.track and sitl.watch.track[-1][4] >= BOOTED_S * 1000, BOOT_TIMEOUT_S,
              f"ArduPilot's clock reaching {BOOTED_S:.0f} s")


def _real_time(sitl: Sitl) -> bool:
    """The autopilot's clock runs at about wall speed over the last second of fixes."""
    track = sitl.watch.track
    recent = [t for t in track if t[0] > time.monotonic() - 1.5]
    if len(recent) < 5:
        return False
    (t0, *_, b0), (t1, *_, b1) = recent[0], recent[-1]
    return t1 - t0 > 0.8 and 0.7 < (b1 - b0) / 1000.0 / (t1 - t0) < 1.3


def _px4_ports(n: int) -> list[tuple[int, int]]:
    """The ports PX4 instance n binds (offboard 14580, GCS 18570, payload 14280, gimbal 13030, SIH display
    19450, each + n) and the one its offboard link sends to (14540 + n, the daemon's)."""
    return [(socket.SOCK_DGRAM, p + n) for p in (14540, 14580, 18570, 14280, 13030, 19450)]


def start_px4(work: Path, home: tuple[float, float] = POSTS_ORIGIN, alt_m: float = 50.0,
              params: dict | None = None, instances=INSTANCES) -> Sitl:
    """PX4 SITL with the SIH Ackermann rover. The daemon's link is the offboard one (udp 14540+N, PX4 sends
    there), the watcher talks to the GCS link's own port (18570+N), which answers whoever wrote to it first. PX4's
    system id is N+1."""
    folder = bundle("px4-rover")
    lock = _InstanceLock("px4", _px4_ports, busy_extra=lambda n: _px4_lock_held(n), instances=instances)
    run_dir = Path(tempfile.mkdtemp(prefix=f"px4-{lock.number}-", dir=work))
    log_path = run_dir / "px4.log"
    env = {**os.environ, "PX4_INSTANCE": str(lock.number), "PX4_HOME_LAT": repr(home[0]),
           "PX4_HOME_LON": repr(home[1]), "PX4_HOME_ALT": repr(alt_m), "PX4_NO_LOG": "1",
           "PX4_WORKDIR": str(run_dir / "px4"), "PX4_LOG": str(log_path),
           **{f"PX4_PARAM_{k}": str(v) for k, v in (params or {}).items()}}
    done = subprocess.run([str(folder / "start")], env=env, capture_output=True, text=True, timeout=90)
    if done.returncode != 0:
        lock.release()
        if "[px4] instance" not in _read(log_path):  # the binary never ran: the bundle is at fault
            raise SitlUnavailable(f"{folder / 'start'} exited ({done.returncode}) without starting PX4: "
                                  f"{(done.stderr.strip().splitlines() or ['no output'])[-1]}")
        raise SitlDied(f"PX4 did not start: {done.stderr.strip()[-2000:]}")
    pgid = int(done.stdout.strip().split("=")[1])
    n = lock.number
    sitl = Sitl("px4", None, pgid, run_dir, log_path, lock, f"udpin://127.0.0.1:{14540 + n}",
                f"udpout:127.0.0.1:{18570 + n}", _px4_ports(n), system_id=n + 1)
    try:
        sitl.open_watch()
        sitl.wait(lambda: sitl.watch.track and abs(sitl.watch.track[-1][1]) > 1e-6, 30.0, "a position from PX4")
    except BaseException:
        sitl.stop()
        raise
    return sitl


def _px4_lock_held(n: int) -> bool:
    """PX4's own per-instance lock (/tmp/px4_lock-N): held while a PX4 of that instance runs."""
    path = Path(f"/tmp/px4_lock-{n}")
    if not path.exists():
        return False
    try:
        with open(path, "r+") as fh:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            fcntl.flock(fh, fcntl.LOCK_UN)
    except OSError:
        return True
    return False


def listening(ports: list[tuple[int, int]]) -> list[int]:
    """Those of the ports something still binds."""
    return [p for k, p in ports if not _port_free(k, p)]

