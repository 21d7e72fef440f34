"""The chaotic patrol planner (paper sections 3-5): sans-IO, driven by the caller like scipy's OdeSolver.

The planner integrates the adapted Lorenz / Chen system of the current cell with RK4 and turns each step
into a knot of the rover's path: a time, an ENU position and an ENU velocity. Setpoints between knots come
from cubic Hermite interpolation (dense output). Model time tau is reparametrised by arc length so that
the rover drives the attractor's shape at `speed_m_s`:

    d tau / dt = v / max(|(xhat', yhat')|, f_min)

f_min (a small fraction of the attractor's typical planar speed) keeps tau from racing where the planar
flow stalls (near an equilibrium, or where the motion is mostly along zhat); there the rover slows down.

Around the integration it keeps the method's rules: segments alternate in `chaos.order` with durations
drawn from `segment_time_s`, carrying the 3-D state over; cells follow the schedule, the rover's position
is re-expressed in the new cell frame and zhat carries over; equilibrium traps are escaped (Pseudocode 2);
periodic motion, detected from the emitted path, first ends the segment early and, if it persists in the
cell, brings in a synthetic POI and the two cells (A, S), (S, B) of section 5.

Cells for surveillance (schedule.kind = "maxent" or cell_end = "visits"; with `watchfulness`, above 0): the
planner counts visits on its knots (companion.metrics, the rule every command uses; with other schedules
only once re-seeded), or on the rover's real path once the patrol reports it (`rover_at`: a car passes wide
of the plan's tight turns round a POI, an avoidance turns the rover away from a pass the plan made), ends a
cell once both POIs were seen enough (with maxent, seen once while a POI outside the cell is overdue), tells
the schedule where the rover is and how long each POI has waited, and steers zhat towards the POI a new cell
starts away from until its first visit, then towards the other if the cell has not seen it. With every
schedule, a POI the cell has not shown for longer than the cell's bound of eq. (2.8) while the rover was
re-seeded round obstacles, which can keep the flow off it for good, is steered for the same way until it is
seen. A cell entered far from both its POIs (a chain wrapping round) is steered for towards its centre.
Steering is the fence's, below.

In a fleet (an optional FleetPicture, companion.fleet), every rule that reads how long a POI has waited
reads the fleet's idleness, the time since this rover or another last left it: the handover, the draw's
tilt and the overdue POIs, which are overdue sooner the more rovers are live; a cell POI overdue so is
steered for as the seeks are. The handover keeps a POI no other rover holds, the draw leans away from the
POIs others hold, and the first cell is one near the start that no other rover holds.

Fence: setpoints stay inside the fence shrunk by its margin by steering with zhat. The planar velocity is
affine in zhat, (xhat', yhat') = u(xhat, yhat) + zhat w(xhat, yhat), so when the next step would leave the
fence, zhat is re-drawn (seeded, among values that make the velocity point back inside). The path stays a
solution of the same chaotic system - only the coordinate the observer never sees jumps, as in
Pseudocode 2 - so there are no clamped stretches along the fence and no mirrored, predictable bounces.
"""

from __future__ import annotations

import bisect
import functools
import math
from array import array
from collections import deque
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from companion.cells import Cell, Handover, Schedule, min_cell_time_s, overdue_s
from companion.chaos import AdaptedSystem, StandardSystem, attractor_speeds
from companion.config import Mission
from companion.metrics import VisitCounter
from companion.periodicity import PeriodicityDetector
from geo.fence import Fence

if TYPE_CHECKING:
    from companion.fleet import FleetPicture

ARC_STEP_M = 0.5  # target arc length per RK4 step; Hermite dense output fills in between
MAX_DTAU = 0.005  # accuracy cap on the model-time step (Chen's fast contraction needs it small)
SLOW_FRACTION = 0.05  # f_min as a fraction of the attractor's typical planar speed
TRAP_RADIUS = 0.01  # normalised distance to an equilibrium that counts as "at" it (Pseudocode 2)
# Lorenz's twin equilibria are weak spirals (growth 0.09 per unit tau against 10 rad of turn): a rover
# that starts or is re-seeded near one circles the POI for minutes. Staying this long this close to it
# counts as a trap too, left as section 5 says: by switching system.
DWELL_LIMIT_S = 20.0
# Started (or re-seeded) at a twin equilibrium's planar position, the flow leaves within a second of model
# time once zhat is at least this far (in z*) from the equilibrium's; closer, it spirals for many seconds.
START_Z_BAND = 0.15
# Obstacles force a loop by sending the rover back to the same spot (Figure 13): re-seeded this many times
# within this radius, each time after at least LOOP_MIN_M of path, the motion counts as periodic even when
# the stretches between the re-seeds differ (a loop with a varying number of turns around one POI).
RESEED_RECURRENCES = 3
RESEED_RADIUS_M = 1.5
RESEED_LOOP_MIN_M = 20.0
RESEED_WINDOW_S = 900.0
DWELL_RADIUS_FRACTION = 0.25  # of mu
HISTORY_S = 60.0  # knots kept behind the newest query, for look-back queries and re-seeding
STEER_CANDIDATES = 24
# A cell whose path the fence turns back more than this often within this much plan time is cramped.
FENCE_CRAMPED_STEERS = 60
FENCE_CRAMPED_S = 30.0
STEER_MIN_COS = 0.5  # a re-drawn zhat must turn the velocity within 60 degrees of the inward normal
# Steered this often at one instant, the next step still leaving the area (beside a keep-out, where the
# area is concave, a large zhat turns the path back out within the step): no zhat will do here.
STEER_RETRIES = 8
# At a system or cell switch the new segment starts heading within 45 degrees of the old one, so the rover is
# never asked for a turn sharper than it can steer; a due system switch may wait this long for such a point.
SWITCH_MAX_TURN_RAD = math.radians(45.0)
SWITCH_SEARCH_S = 15.0
SWITCH_SPACING_S = 3.0  # at least this long between a cell switch and the next system switch
# zhat values (in z*) a switch may jump to: the attractor's usual range, then, as the fence steering does, a
# wider one. A waiting switch first looks for a point where the carried-over zhat already fits.
ZHAT_RANGES = ((0.25, 1.75), (0.0, 6.0))
# A cell entered this far (in units of its mu) from both its POIs is reached by steering zhat towards it,
# until the rover is within HOME_FACTOR * mu of one of them.
FAR_FACTOR = 2.0
HOME_FACTOR = 1.0
DUE_CHECK_S = 1.0  # plan time between checks for a cell POI unseen past the cell's bound
# Once the rover reports where it is, a visit the plan makes but the rover has not driven yet counts for
# the seek steering until the rover's progress is this far past the visit's start: the plan runs the lead
# plus the lag the plan clock allows (1.5 + 3 s) ahead of the rover.
DRIVEN_GRACE_S = 5.0


@dataclass(frozen=True)
class Setpoint:
    t_s: float
    east_m: float
    north_m: float
    vel_east_m_s: float
    vel_north_m_s: float
    yaw_rad: float  # ENU: from east, counter-clockwise
    cell_index: int
    a: str
    b: str
    system: str
    tau: float
    xhat: float
    yhat: float
    zhat: float


@dataclass(frozen=True)
class PlanEvent:
    t_s: float
    kind: str  # segment, cell, trap, periodic_switch, periodic_detour, fence_steer, reseed, far_entry, due_seek,
    # overdue_seek, seek_steer, home_steer
    detail: str


@dataclass(frozen=True)
class _Seek:
    """The cell POI the flow is steered for (0: A, 1: B) until it has a visit past `visits_before`; then,
    with then_other, the other one if the cell has not shown it yet."""

    which: int
    visits_before: int
    then_other: bool


class Planner:
    def __init__(self, mission: Mission, rng: np.random.Generator, start_east_m: float | None = None,
                 start_north_m: float | None = None, start_t_s: float = 0.0, fleet: FleetPicture | None = None):
        self._mission = mission
        self._fleet = fleet
        self._rng = rng
        self._speed_m_s = mission.speed_m_s
        chaos = mission.chaos
        self._standard = {"lorenz": StandardSystem.lorenz(chaos.lorenz), "chen": StandardSystem.chen(chaos.chen)}
        self._order = chaos.order
        self._fence = mission.fence
        self._detector = PeriodicityDetector(chaos.periodic_tolerance_m)
        self._schedule = Schedule(mission, rng, self._first_cell_in_fleet(start_east_m, start_north_m, start_t_s))
        self._cells: dict[int, Cell] = {}
        self._events: list[PlanEvent] = []
        self._order_index = 0
        self._t_s = start_t_s
        self._tau = 0.0
        self._periodic_hits = 0
        self._in_trap = False
        self._arc_m = 0.0
        self._reseeds: list[tuple[float, float, float, float]] = []  # (t_s, east_m, north_m, arc_m)
        self._steer_failures = 0
        self._steered_at_s, self._steers_here = -math.inf, 0  # the plan time of the last steer, and how often
        self._fence_steers: deque[float] = deque()  # plan times of this cell's recent fence steers
        self._dwell_since_s = None
        self._upcoming_cell: Cell | None = None  # drawn at a due cell switch that waits for its heading
        self._least_turn_zhat = 0.0
        self._switch_zhat: float | None = None  # found by the check that let a due switch go ahead
        self._homing = False
        self._seek: _Seek | None = None
        self._switched_at_s = -math.inf  # plan time of the last system or cell switch
        self._dial = mission.schedule.watchfulness
        self._seeks_new_cell = (self._dial.seeks if self._dial is not None else
                                mission.schedule.kind == "maxent" or mission.schedule.cell_end == "visits")
        pois = [(p.name, p.east_m, p.north_m) for p in mission.pois]
        self._plan_visits = VisitCounter(pois, mission.visit_radius_m)  # visits on the plan
        self._driven = VisitCounter(pois, mission.visit_radius_m)  # on the rover's real path, if it reports it
        self._driven_t_s: float | None = None  # plan time the rover has reached, once it reports it
        self._in_cell_since: dict[str, float] = {}  # since when each POI has been in the current cell
        self._next_due_check_s = start_t_s
        self._last_reseed_s = -math.inf
        self._watch_index = {p.name: i for i, p in enumerate(mission.pois)}
        self._overdue_s = overdue_s(mission)
        self._enter_cell(self._schedule.current)
        first = self._schedule.current.a
        east = first.east_m if start_east_m is None else start_east_m
        north = first.north_m if start_north_m is None else start_north_m
        x, y = self.cell.frame.to_local(east, north)
        z = self._off_equilibrium_z(x, y, float(rng.uniform(0.5, 1.5)) * self._system.z_star)
        self._segment_end_s = self._t_s + self._draw_segment_time()
        self._knots = _Knots()
        self._set_state(x, y, z)
        self._append_knot()
        if self._dial is not None:  # the dial's first cell steers for its POIs as every later one does
            self._start_seek(east, north)

    # -- public operations -------------------------------------------------------------------------

    @property
    def cell(self) -> Cell:
        return self._cell

    @property
    def system(self) -> str:
        return self._system.name

    @property
    def schedule(self) -> Schedule:
        return self._schedule

    def setpoint_at(self, t_s: float) -> Setpoint:
        """The setpoint at plan time t_s (non-decreasing; may look back up to HISTORY_S)."""
        i, j, s, h = self._interval(t_s)
        k = self._knots
        east, north, ve, vn = _hermite(k, i, j, s, h)
        cell = self._cells[k.cell[i]]
        lin = (lambda arr: arr[i] + s * (arr[j] - arr[i])) if h > 0.0 else (lambda arr: arr[i])
        speed = math.hypot(ve, vn)
        yaw = math.atan2(vn, ve) if speed > 1e-9 else math.atan2(k.vn[i], k.ve[i])
        return Setpoint(t_s, east, north, ve, vn, yaw, cell.index, cell.a.name, cell.b.name, k.system[i],
                        lin(k.tau), lin(k.x), lin(k.y), lin(k.z))

    def positions_at(self, times_s) -> list[tuple[float, float]]:
        """(east_m, north_m) of setpoint_at at each plan time (non-decreasing), without the rest of the
        setpoint: the path checks ask for a few of them at every tick."""
        positions = []
        for t_s in times_s:
            positions.append(_position(self._knots, *self._interval(t_s)))
        return positions

    def _interval(self, t_s: float) -> tuple[int, int, float, float]:
        """The knots about plan time t_s, planned up to there: (i, j, where between them in [0, 1], the
        time between them)."""
        self._check_in_history(t_s)
        self._advance_to(t_s)
        k = self._knots
        i = max(0, bisect.bisect_right(k.t, t_s) - 1)
        j = min(i + 1, len(k.t) - 1)
        h = k.t[j] - k.t[i]
        s = 0.0 if h <= 0.0 else min(max((t_s - k.t[i]) / h, 0.0), 1.0)
        if h <= 0.0:
            i = j
        return i, j, s, h

    def reseed(self, t_s: float, east_m: float, north_m: float, zhat: float | None = None) -> None:
        """Restart the chaotic system from the rover's real position at t_s (section 4.2).

        zhat, the coordinate the rover does not show, carries over unless given (say, restored from a log).
        The path planned after t_s was never driven: it is dropped, and so is what the periodicity
        detector and the plan's visit counter had seen of it (a POI the dropped path passed was not seen)."""
        if zhat is not None:
            z = zhat
        else:
            z = self.setpoint_at(t_s).zhat if self._knots.t[-1] >= t_s else self._state[2]
        self._knots.truncate_after(t_s)
        self._detector.truncate_after(t_s)
        self._plan_visits.truncate_after(t_s)
        self._t_s = max(t_s, self._knots.t[-1]) if self._knots.t else t_s
        x, y = self.cell.frame.to_local(east_m, north_m)
        self._set_state(x, y, self._off_equilibrium_z(x, y, z))
        self._append_knot()
        self._detector.feed(self._t_s, east_m, north_m)
        self._event("reseed", f"at ({east_m:.2f}, {north_m:.2f}) in cell {self.cell.label}")
        self._last_reseed_s = self._t_s
        self._watch_reseeds(east_m, north_m)

    def use_fence(self, fence: Fence | None) -> None:
        """Keep the path planned from now on in another area: the mission's with the obstacles the rover has
        learned (companion.learned_yard) as keep-outs. The path planned already is kept."""
        self._fence = fence

    def rover_at(self, t_s: float, east_m: float, north_m: float) -> None:
        """Where the rover really is at plan time t_s, the plan point it has reached (non-decreasing).

        From the first report on, the rules that read visits (cells ending on visits, the seeks, the
        overdue POIs, the handover) read them on the driven path, not the plan: a car cannot follow the
        plan's tight turns round a POI and passes a metre wide of them, and an avoidance turns the rover
        away from a pass the plan made."""
        self._driven.feed_point(t_s, east_m, north_m)
        self._driven_t_s = t_s

    @property
    def _visits(self) -> VisitCounter:
        """The visits the rules read: on the driven path once the rover reports it, else on the plan."""
        return self._plan_visits if self._driven_t_s is None else self._driven

    def drain_events(self) -> list[PlanEvent]:
        events, self._events = self._events, []
        return events

    def sample(self, times_s: np.ndarray) -> dict[str, np.ndarray]:
        """Setpoints at many times at once (non-decreasing, within the kept history): columns as arrays."""
        times_s = np.asarray(times_s, dtype=float)
        if times_s.size:
            self._check_in_history(float(times_s[0]))
            self._advance_to(float(times_s[-1]), keep_from_s=float(times_s[0]))
        k = self._knots
        t = k.column("t")
        # Elementwise minimum and maximum rather than np.clip, and np.where only where a knot interval is
        # empty: numpy's per-call cost matters at the setpoint rate.
        idx = np.maximum(np.searchsorted(t, times_s, side="right") - 1, 0)
        nxt = np.minimum(idx + 1, len(t) - 1)
        t_idx = t[idx]
        h = t[nxt] - t_idx
        zero = h <= 0.0
        if zero.any():
            s = np.where(zero, 0.0, (times_s - t_idx) / np.where(zero, 1.0, h))
        else:
            s = (times_s - t_idx) / h
        s = np.minimum(np.maximum(s, 0.0), 1.0)
        e, n, ve, vn = (k.column(name) for name in ("e", "n", "ve", "vn"))
        h00, h10, h01, h11 = _hermite_basis(s)
        east = h00 * e[idx] + h10 * h * ve[idx] + h01 * e[nxt] + h11 * h * ve[nxt]
        north = h00 * n[idx] + h10 * h * vn[idx] + h01 * n[nxt] + h11 * h * vn[nxt]

        def lin(name):
            a = k.column(name)
            return a[idx] + s * (a[nxt] - a[idx])

        return {"t_s": times_s, "east_m": east, "north_m": north, "cell": k.column("cell")[idx],
                "system": np.asarray(k.system, dtype=object)[idx], "tau": lin("tau"), "xhat": lin("x"),
                "yhat": lin("y"), "zhat": lin("z")}

    def cell_by_index(self, index: int) -> Cell:
        return self._cells[index]

    def forget_before(self, t_s: float) -> None:
        """Drop knots and cells no longer needed before t_s (long runs keep memory flat)."""
        self._knots.drop_before(t_s)
        if self._knots.cell:
            oldest = self._knots.cell[0]
            for index in [i for i in self._cells if i < oldest]:
                del self._cells[index]

    # -- integration -------------------------------------------------------------------------------

    def _check_in_history(self, t_s: float) -> None:
        if t_s < self._knots.t[0] - 1e-9:
            raise ValueError(f"t_s = {t_s:.3f} s is before the kept history (from {self._knots.t[0]:.3f} s)")

    def _advance_to(self, t_s: float, keep_from_s: float = math.inf) -> None:
        """Plan up to t_s, keeping the knots from HISTORY_S before it (or from keep_from_s, if earlier)."""
        while self._knots.t[-1] < t_s:
            if self._t_s >= self._cell_end_s and not self._cell_switch_waits():
                self._next_cell()
            # A cell switch waiting for its heading holds the system switch back, so that the two never add up.
            elif (self._t_s >= self._segment_end_s and self._upcoming_cell is None
                  and not self._system_switch_waits()):
                self._next_segment("segment")
            else:
                self._integrate(t_s)
        self._knots.drop_before(min(t_s - HISTORY_S, keep_from_s))

    def _integrate(self, t_until_s: float) -> None:
        """RK4 steps, each a knot, until t_until_s or until a cell or system switch is due (at least one step).

        This is the planner's hot loop: the state lives in local variables and is written back to the
        planner only before a rule that reads or changes it (steering, trap escape, fence, periodicity)."""
        t, tau, arc = self._t_s, self._tau, self._arc_m
        x, y, z = self._state
        kx, ky, kz = self._k
        rk4, system_name, cell_index = self._system.rk4, self._system.name, self._cell.index
        frame = self._cell.frame
        cos, sin, origin_e, origin_n = frame.cos_theta, frame.sin_theta, frame.origin_east_m, frame.origin_north_m
        f_min, speed_m_s, trap_speed = self._f_min, self._speed_m_s, 2.0 * self._f_min
        mu = self._system.mu_m
        dwell_radius, dwell_since = DWELL_RADIUS_FRACTION * mu, self._dwell_since_s
        fence, feed_detector = self._fence, self._detector.feed
        # Visits are counted on the knots where a rule reads them: surveillance cells, or once re-seeded.
        watch = self._seeks_new_cell or self._last_reseed_s > -math.inf
        # A knot closer to the last fence-tested knot than that knot's clearance is inside without a test.
        fence_e, fence_n, fence_clear = 0.0, 0.0, -1.0
        knots = self._knots
        add_t, add_e, add_n, add_ve, add_vn = (knots.t.append, knots.e.append, knots.n.append, knots.ve.append,
                                               knots.vn.append)
        add_tau, add_x, add_y, add_z = knots.tau.append, knots.x.append, knots.y.append, knots.z.append
        add_system, add_cell = knots.system.append, knots.cell.append
        hypot = math.hypot
        end_s = min(t_until_s, self._cell_end_s, self._segment_end_s)
        steering = self._homing or self._seek is not None
        in_trap = self._in_trap
        keep = self._keep_integration_state
        while True:
            if steering:
                keep(t, tau, arc, x, y, z, kx, ky, kz, dwell_since, in_trap)
                if self._homing:
                    self._steer_home()
                else:
                    self._steer_seek()
                (x, y, z), (kx, ky, kz) = self._state, self._k
                steering = self._homing or self._seek is not None
            speed = hypot(kx, ky)
            if speed >= trap_speed:
                in_trap = False
            else:
                keep(t, tau, arc, x, y, z, kx, ky, kz, dwell_since, in_trap)
                if self._escape_trap(x, y, z):  # it keeps in_trap, for one event a trap
                    (x, y, z), (kx, ky, kz), in_trap = self._state, self._k, True
                    speed = hypot(kx, ky)
                else:
                    in_trap = False
            h = ARC_STEP_M / (speed if speed > f_min else f_min)
            if h > MAX_DTAU:
                h = MAX_DTAU
            nx, ny, nz, mid_speed, nkx, nky, nkz = rk4(x, y, z, h, kx, ky, kz)
            east, north = origin_e + cos * nx - sin * ny, origin_n + sin * nx + cos * ny
            if fence is not None and hypot(east - fence_e, north - fence_n) >= fence_clear:
                if not fence.contains(east, north):
                    keep(t, tau, arc, x, y, z, kx, ky, kz, dwell_since, in_trap)
                    if fence.contains(origin_e + cos * x - sin * y, origin_n + sin * x + cos * y):
                        self._steer_into_fence(east, north)
                    else:
                        # Re-seeded outside (in the fence's margin, where an avoidance may end): no zhat
                        # keeps the next step inside, and steering would never move the plan on.
                        self._step_back_inside()
                    return
                fence_e, fence_n, fence_clear = east, north, fence.clearance_m(east, north)
            end_speed = hypot(nkx, nky)
            # max() spelled as comparisons: builtin calls cost more than the arithmetic here
            start_rate, mid_rate, end_rate = (speed if speed > f_min else f_min, mid_speed if mid_speed > f_min
                                              else f_min, end_speed if end_speed > f_min else f_min)
            dt = h / 6.0 * (start_rate + 4.0 * mid_rate + end_rate) / speed_m_s
            t += dt
            tau += h
            arc += h / 6.0 * (speed + 4.0 * mid_speed + end_speed)
            x, y, z, kx, ky, kz = nx, ny, nz, nkx, nky, nkz
            rate = speed_m_s / end_rate  # d tau / dt
            add_t(t)
            add_e(east)
            add_n(north)
            vx, vy = kx * rate, ky * rate
            add_ve(cos * vx - sin * vy)
            add_vn(sin * vx + cos * vy)
            add_tau(tau)
            add_x(x)
            add_y(y)
            add_z(z)
            add_system(system_name)
            add_cell(cell_index)
            if watch:
                self._t_s = t
                self._watch_visits(east, north)
                end_s = min(self._cell_end_s, end_s)
                steering = self._homing or self._seek is not None
            if not (-dwell_radius < y < dwell_radius and -dwell_radius < abs(x) - mu < dwell_radius):
                dwell_since = None
            elif dwell_since is None:
                dwell_since = t
            elif t - dwell_since > DWELL_LIMIT_S:
                dwell_since = None
                keep(t, tau, arc, x, y, z, kx, ky, kz, dwell_since, in_trap)
                self._dwell_trap(x)
                end_s = min(self._segment_end_s, end_s)
            period_m = feed_detector(t, east, north)
            if period_m is not None:
                keep(t, tau, arc, x, y, z, kx, ky, kz, dwell_since, in_trap)
                self._on_periodic(f"path retraced with a period of {period_m:.1f} m")
                return
            if t >= end_s:
                break
        keep(t, tau, arc, x, y, z, kx, ky, kz, dwell_since, in_trap)

    def _keep_integration_state(self, t_s, tau, arc_m, x, y, z, kx, ky, kz, dwell_since_s, in_trap) -> None:
        """_integrate's local state, written back before a rule that reads or changes it, and at its end."""
        self._t_s, self._tau, self._arc_m, self._dwell_since_s, self._in_trap = t_s, tau, arc_m, dwell_since_s, in_trap
        self._state, self._k = (x, y, z), (kx, ky, kz)

    def _set_state(self, x: float, y: float, z: float) -> None:
        x, y, z = float(x), float(y), float(z)  # not numpy scalars, whose arithmetic is several times slower
        self._state = (x, y, z)
        self._k = self._system.field(x, y, z)

    def _append_knot(self, east: float | None = None, north: float | None = None,
                     velocity: tuple[float, float] | None = None) -> None:
        x, y, z = self._state
        if east is None:
            east, north = self.cell.frame.to_enu(x, y)
        if velocity is None:
            k = self._k
            rate = self._speed_m_s / max(math.hypot(k[0], k[1]), self._f_min)  # d tau / dt
            ve, vn = self.cell.frame.rotate_to_enu(k[0] * rate, k[1] * rate)
        else:
            ve, vn = velocity
        self._knots.append(self._t_s, east, north, ve, vn, self._tau, x, y, z, self._system.name, self.cell.index)

    # -- the method's rules ------------------------------------------------------------------------

    def _draw_segment_time(self) -> float:
        low, high = self._mission.chaos.segment_time_s
        return float(self._rng.uniform(low, high))

    def _use_system(self, name: str) -> None:
        self._system = _adapted(self._standard[name], self._cell.frame.mu_m, self._mission.chaos.lateral_scale)
        self._f_min = SLOW_FRACTION * attractor_speeds(self._standard[name]).typical_planar_speed(self._system)

    def _enter_cell(self, cell: Cell) -> None:
        self._cell = cell
        self._cells[cell.index] = cell
        self._cell_end_s = self._t_s + cell.time_s
        self._periodic_hits = 0
        self._reseeds.clear()
        self._fence_steers.clear()
        self._use_system(self._order[self._order_index])
        self._cell_visits_from = [self._visits_before(p.name) for p in (cell.a, cell.b)]
        self._in_cell_since = {p.name: self._in_cell_since.get(p.name, self._t_s) for p in (cell.a, cell.b)}
        self._due_bound_s = min_cell_time_s(cell.a, cell.b, self._speed_m_s)

    def _next_cell(self) -> None:
        self._switched_at_s = self._t_s
        east, north = self.cell.frame.to_enu(self._state[0], self._state[1])
        self._enter_cell(self._take_upcoming_cell())
        x, y = self.cell.frame.to_local(east, north)
        self._set_state(x, y, self._start_aligned(x, y, self._state[2]))
        self._append_knot(east, north)
        self._detector.reset()
        self._event("cell", f"{self.cell.label} for {self.cell.time_s:.0f} s")
        self._start_homing_if_far(x, y)
        self._start_seek(east, north)

    # -- cells that end when both POIs were seen, and cells entered from far away ------------------

    def _visits_of(self, name: str) -> int | None:
        k = self._watch_index.get(name)
        return None if k is None else self._visits.visit_count(k)

    def _visits_before(self, name: str) -> int | None:
        """Visits of a POI before the cell began; a visit going on as it begins counts for the cell."""
        k = self._watch_index.get(name)
        return None if k is None else self._visits.visit_count(k) - self._visits.watching(k)

    def _watch_visits(self, east: float, north: float) -> None:
        """Feed the plan's visit counter; steer for a cell POI unseen past the cell's bound; with cell_end =
        "visits" end the cell once both POIs were seen enough."""
        self._plan_visits.feed_point(self._t_s, east, north)
        if self._seek is None and not self._homing and self._t_s >= self._next_due_check_s:
            self._next_due_check_s = self._t_s + DUE_CHECK_S
            self._seek_poi_unseen_past_bound()
            if self._seek is None and self._fleet is not None and self._overdue_s is not None \
                    and self._fleet.peers(self._t_s):
                self._seek_cell_poi_overdue()
        on_visits = self._mission.schedule.cell_end == "visits"
        if not (on_visits or self._overdue_s is not None) or None in self._cell_visits_from:
            return
        seen = self._seen_in_cell()
        if (on_visits and seen >= self._mission.schedule.visits_per_cell) or (seen >= 1 and
                                                                               self._outside_poi_overdue()):
            self._cell_end_s = min(self._cell_end_s, self._t_s)

    def _seen_in_cell(self) -> int:
        """Visits in the cell of its POI seen less."""
        return min(self._visits_of(p.name) - start for p, start in zip((self.cell.a, self.cell.b),
                                                                        self._cell_visits_from))

    def _outside_poi_overdue(self) -> bool:
        """maxent: a POI outside the cell has waited longer than the budget, so one visit of each cell POI
        is enough and the next cell, drawn towards the POI that waited longest, brings it in."""
        if self._overdue_s is None:
            return False
        inside = (self.cell.a.name, self.cell.b.name)
        if self._fleet is not None:
            budget_s = self._fleet_overdue_s()
            return any(idle > budget_s for name, idle in self._idle_now().items() if name not in inside)
        return any(self._visits.idle_s(k, self._t_s) > self._overdue_s
                   for name, k in self._watch_index.items() if name not in inside)

    def _fleet_overdue_s(self) -> float:
        """The idleness past which a POI is overdue in a fleet: K live rovers share the watching, so a POI
        waits about 1/K as long and is overdue sooner. The budget over K left the worst idleness of 2 rovers
        at 0.59x one rover's on Figure 10, over 2K - 1 at 0.49x with the same visit entropy (docs/fleet.md)."""
        return self._overdue_s / (2 * (1 + len(self._fleet.peers(self._t_s))) - 1)

    def _seek_cell_poi_overdue(self) -> None:
        """With live peers, steer for a POI of the cell that is overdue by the fleet's idleness: with every
        POI in some rover's cell, what keeps a POI waiting is the attractor dwelling on its cell's other lobe
        (alone, the overdue rule and the seeks as they are did best)."""
        idle = self._idle_now()
        for which, poi in enumerate((self.cell.a, self.cell.b)):
            k = self._watch_index.get(poi.name)
            if k is not None and idle[poi.name] > self._fleet_overdue_s():
                self._seek = _Seek(which, self._visits.visit_count(k), then_other=False)
                self._event("overdue_seek", f"{poi.name} unwatched by the fleet for {idle[poi.name]:.0f} s: "
                                            f"steering zhat towards it")
                return

    def _handover(self) -> Handover | None:
        """The next cell keeps the cell POI that has waited longer: the one the cell saw least lately, or
        never (it ended at its time); the seek steering takes the rover there if it is elsewhere."""
        if not self._seeks_new_cell:
            return None
        idle = self._idle_now()
        # With the dial, a cell that saw both POIs hands over from the one it saw last, where the rover is:
        # going back for the other would keep the overdue POI the next cell is for waiting.
        last_seen = (self._dial is not None and None not in self._cell_visits_from
                     and self._seen_in_cell() >= 1)
        held = frozenset() if self._fleet is None else self._fleet.held_pois(self._t_s)
        # In a fleet, a POI another rover holds is that rover's to watch: keep the other one if it is not.
        waited = -1.0 if last_seen else 1.0
        kept = max((self.cell.a, self.cell.b), key=lambda p: (p.name not in held, waited * idle.get(p.name, 0.0)))
        return Handover(kept.name, idle, held)

    def _idle_now(self) -> dict[str, float]:
        """How long each POI has gone unwatched: by this rover, or in a fleet by any rover."""
        idle = {name: self._visits.idle_s(k, self._t_s) for name, k in self._watch_index.items()}
        if self._fleet is not None:
            for name, end_s in self._fleet.last_visit_end_s(self._t_s).items():
                if name in idle:
                    idle[name] = min(idle[name], max(0.0, self._t_s - end_s))
        return idle

    def _first_cell_in_fleet(self, east_m: float | None, north_m: float | None,
                             t_s: float) -> tuple[str, str] | None:
        """maxent started somewhere with live peers: the cell of the POI nearest the start and the nearest
        POI to it that no other rover holds (if all are held, the nearest). None: the schedule's own first."""
        m = self._mission
        if (self._fleet is None or east_m is None or m.schedule.kind != "maxent" or len(m.pois) < 2
                or not self._fleet.peers(t_s)):
            return None
        held = self._fleet.held_pois(t_s)
        home = min(m.pois, key=lambda p: math.hypot(p.east_m - east_m, p.north_m - north_m))
        partner = min((p for p in m.pois if p is not home),
                      key=lambda p: (p.name in held, math.hypot(p.east_m - home.east_m, p.north_m - home.north_m)))
        return home.name, partner.name

    def _start_homing_if_far(self, x: float, y: float) -> None:
        """A cell entered far from both its POIs (a chain schedule wrapping round): left alone, the flow can
        take the rover on a loop hundreds of metres out before it settles on the new attractor."""
        mu = self._system.mu_m
        self._homing = min(math.hypot(x - mu, y), math.hypot(x + mu, y)) > FAR_FACTOR * mu
        if self._homing:
            self._event("far_entry", f"{self.cell.label} entered {math.hypot(x, y):.0f} m from its centre; "
                                     f"steering zhat towards it")

    def _start_seek(self, east: float, north: float) -> None:
        """Aim the new cell at its POI the rover is away from, until that POI's first visit in the cell."""
        self._seek = None
        if not self._seeks_new_cell or None in self._cell_visits_from:
            return
        a, b = self.cell.a, self.cell.b
        which = 0 if math.hypot(east - a.east_m, north - a.north_m) > math.hypot(east - b.east_m,
                                                                                   north - b.north_m) else 1
        self._seek = _Seek(which, self._cell_visits_from[which], then_other=True)

    def _seek_poi_unseen_past_bound(self) -> None:
        """Steer for a POI of the cell that the cell has not shown for longer than its bound of eq. (2.8)
        while the rover was re-seeded (section 4.2): re-seeds round an obstacle near a POI restart the flow
        where it keeps missing it, and with one cell they can keep it out of sight for good. The flow's own
        gaps, without re-seeds, are left to the schedule (maxent, cell_end = "visits"). The POIs of a
        synthetic cell are steered for only if they are real."""
        for which, poi in enumerate((self.cell.a, self.cell.b)):
            k = self._watch_index.get(poi.name)
            if k is None:
                continue
            unseen_s = min(self._visits.idle_s(k, self._t_s), self._t_s - self._in_cell_since[poi.name])
            if unseen_s > self._due_bound_s and self._last_reseed_s > self._t_s - unseen_s:
                self._seek = _Seek(which, self._visits.visit_count(k), then_other=False)
                self._event("due_seek", f"{poi.name} unseen for {unseen_s:.0f} s in its cell (bound "
                                        f"{self._due_bound_s:.0f} s): steering zhat towards it")
                return

    def _steer_seek(self) -> None:
        """Re-draw zhat whenever the planar velocity points away from the sought POI, as _steer_home does."""
        seek = self._seek
        if self._seen_since(seek.which, seek.visits_before):
            self._seek = self._seek_after(seek) if seek.then_other else None
            return
        if self._plan_visit_ahead(seek.which):
            return  # the plan is there: steering on would turn it back round the POI
        x, y, _ = self._state
        target_x = self._system.mu_m if seek.which else -self._system.mu_m
        self._steer_towards(x, y, target_x - x, -y, "seek_steer")

    def _seek_after(self, seek: _Seek) -> _Seek | None:
        """Once the sought POI was seen: the cell's other POI if the cell has not seen it yet (a POI the last
        cell never saw is kept for this one, but the rover is not near it), else the flow runs free."""
        other = 1 - seek.which
        if self._seen_since(other, self._cell_visits_from[other]):
            return None
        return _Seek(other, self._cell_visits_from[other], then_other=False)

    def _seen_since(self, which: int, visits_before: int) -> bool:
        """Whether the cell's POI `which` is in a visit now or had one more than `visits_before`."""
        k_poi = self._cell_poi_index(which)
        return self._visits.visit_count(k_poi) > visits_before or self._visits.watching(k_poi)

    def _plan_visit_ahead(self, which: int) -> bool:
        """Whether the plan has just visited the cell's POI `which` and the reporting rover may still be
        driving there (within DRIVEN_GRACE_S of its progress)."""
        if self._driven_t_s is None:
            return False
        starts = self._plan_visits.starts[self._cell_poi_index(which)]
        return bool(starts) and starts[-1] >= self._driven_t_s - DRIVEN_GRACE_S

    def _cell_poi_index(self, which: int) -> int:
        """The visit counters' index of the cell's POI `which` (0: A, 1: B)."""
        return self._watch_index[(self.cell.a, self.cell.b)[which].name]

    def _steer_home(self) -> None:
        """While far from the cell, re-draw zhat whenever the planar velocity points away from the cell's
        centre, among values that turn it towards the centre: the fence's steering, aimed at the cell."""
        x, y, _ = self._state
        mu = self._system.mu_m
        if min(math.hypot(x - mu, y), math.hypot(x + mu, y)) <= HOME_FACTOR * mu:
            self._homing = False
            return
        self._steer_towards(x, y, -x, -y, "home_steer")

    def _steer_towards(self, x: float, y: float, dx: float, dy: float, kind: str) -> None:
        """If the planar velocity at (x, y) points away from the local direction (dx, dy), re-draw zhat."""
        k = self._k
        if k[0] * dx + k[1] * dy >= 0.0 or self._t_s == self._switched_at_s:
            return  # pointing the right way, or just turned by a switch: two turns must not add up
        r = math.hypot(dx, dy)
        new_z = self._zhat_turning_to(x, y, dx / r, dy / r)
        if new_z is not None:
            self._set_state(x, y, new_z)
            self._append_knot()
            self._event(kind, f"zhat -> {new_z:.2f}")

    def _next_segment(self, kind: str) -> None:
        self._switched_at_s = self._t_s
        self._order_index = (self._order_index + 1) % len(self._order)
        self._use_system(self._order[self._order_index])
        self._segment_end_s = self._t_s + self._draw_segment_time()
        x, y, z = self._state
        self._set_state(x, y, self._start_aligned(x, y, z))
        self._append_knot()
        self._event(kind, f"{self._system.name} until t = {self._segment_end_s:.1f} s")

    # -- turns a rover can follow at switches -----------------------------------------------------------

    def _system_switch_waits(self) -> bool:
        """A due system switch waits (the current system runs on, up to SWITCH_SEARCH_S) while the next
        system cannot start here within SWITCH_MAX_TURN_RAD of the path's heading."""
        waited_s = self._t_s - self._segment_end_s
        if waited_s >= SWITCH_SEARCH_S:
            return False
        name = self._order[(self._order_index + 1) % len(self._order)]
        upcoming = _adapted(self._standard[name], self._cell.frame.mu_m, self._mission.chaos.lateral_scale)
        x, y, z = self._state
        self._switch_zhat = self._aligned_zhat(upcoming, self.cell.frame, x, y, z, _zhat_ranges(waited_s))
        return self._switch_zhat is None

    def _cell_switch_waits(self) -> bool:
        """The same for a due cell switch: the next cell is drawn now and entered once its system can start
        here, in its frame, within SWITCH_MAX_TURN_RAD of the heading (or after SWITCH_SEARCH_S)."""
        waited_s = self._t_s - self._cell_end_s
        if waited_s >= SWITCH_SEARCH_S:
            return False
        if self._upcoming_cell is None:
            self._upcoming_cell = self._draw_next_cell()
        cell = self._upcoming_cell
        x, y = cell.frame.to_local(*self.cell.frame.to_enu(self._state[0], self._state[1]))
        self._switch_zhat = self._aligned_zhat(self._system_in(cell), cell.frame, x, y, self._state[2],
                                               _zhat_ranges(waited_s))
        return self._switch_zhat is None

    def _system_in(self, cell: Cell) -> AdaptedSystem:
        return _adapted(self._standard[self._order[self._order_index]], cell.frame.mu_m,
                        self._mission.chaos.lateral_scale)

    def _draw_next_cell(self) -> Cell:
        """The schedule's next cell, handed over from the POI that has waited longer."""
        return self._schedule.advance(self._handover())

    def _take_upcoming_cell(self) -> Cell:
        cell = self._upcoming_cell if self._upcoming_cell is not None else self._draw_next_cell()
        self._upcoming_cell = None
        # A system switch held back meanwhile comes a little later, so that two turns never add up.
        self._segment_end_s = max(self._segment_end_s, self._t_s + SWITCH_SPACING_S)
        return cell

    def _start_aligned(self, x: float, y: float, z: float) -> float:
        """zhat for the segment starting now at (x, y): the one a waiting switch found, else one aligned with
        the heading if any can be, else the one that turns the path least."""
        aligned, self._switch_zhat = self._switch_zhat, None
        if aligned is None:
            aligned = self._aligned_zhat(self._system, self.cell.frame, x, y, z, ZHAT_RANGES)
        return aligned if aligned is not None else self._least_turn_zhat

    def _aligned_zhat(self, system: AdaptedSystem, frame, x: float, y: float, z: float,
                      ranges: tuple[tuple[float, float], ...]) -> float | None:
        """A zhat with which `system`'s planar velocity at (x, y) of `frame` lies within SWITCH_MAX_TURN_RAD
        of the path's heading: z itself if it does, else a seeded draw among those that do from the given
        ranges (in z*). The hidden coordinate jumps, as in Pseudocode 2; the path stays a solution of the
        system. None if no draw does (the least turning one is kept in _least_turn_zhat)."""
        k = self._knots
        hx, hy = frame.rotate_to_local(k.ve[-1], k.vn[-1])
        self._least_turn_zhat = z
        if math.hypot(hx, hy) < 1e-9:
            return z
        ux, uy, wx, wy = system.planar_field_in_z(x, y)
        min_cos = math.cos(SWITCH_MAX_TURN_RAD)

        def cos_to_heading(zs):
            vx, vy = ux + zs * wx, uy + zs * wy
            return (vx * hx + vy * hy) / np.maximum(np.hypot(vx, vy) * math.hypot(hx, hy), 1e-12)

        best_cos = float(cos_to_heading(z))
        if best_cos >= min_cos:
            return z
        for low, high in ranges:
            candidates = self._rng.uniform(low * system.z_star, high * system.z_star, STEER_CANDIDATES)
            cos = cos_to_heading(candidates)
            good = np.flatnonzero(cos >= min_cos)
            if good.size:
                return float(candidates[self._rng.choice(good)])
            if cos.max() > best_cos:
                self._least_turn_zhat, best_cos = float(candidates[int(np.argmax(cos))]), float(cos.max())
        return None

    def _escape_trap(self, x: float, y: float, z: float) -> bool:
        """Pseudocode 2. At the twin equilibria a jump of zhat restarts the motion. At the origin it cannot:
        the zhat axis is the origin's stable manifold (xhat = yhat = 0 stays 0 and zhat decays back), so
        there the jump goes along xhat, which has a component on the unstable direction."""
        mu, z_star, jump = self._system.mu_m, self._system.z_star, self._mission.chaos.equilibrium_jump
        for ex, ey, ez in self._system.equilibria():
            # Anywhere on the zhat axis ends at the origin, so for the origin zhat does not matter.
            dz = 0.0 if ex == 0.0 else (z - ez) / z_star
            if math.sqrt(((x - ex) / mu) ** 2 + ((y - ey) / mu) ** 2 + dz * dz) < TRAP_RADIUS:
                if ex == 0.0:
                    x += mu * jump * (1.0 if self._rng.random() < 0.5 else -1.0)
                else:
                    z += jump
                self._set_state(x, y, z)
                if not self._in_trap:  # one event a trap, however many jumps it takes to leave
                    self._event("trap", f"{self._system.name} equilibrium ({ex:.2f}, {ey:.2f}, {ez:.2f})")
                self._in_trap = True
                return True
        return False

    def _off_equilibrium_z(self, x: float, y: float, z: float) -> float:
        """z, or if (x, y) lies at a twin equilibrium and z near its z*, the nearer of z* +- START_Z_BAND z*
        (a zhat jump, as in Pseudocode 2), so that a start on a POI does not circle it for minutes."""
        mu, z_star = self._system.mu_m, self._system.z_star
        radius = DWELL_RADIUS_FRACTION * mu
        band = START_Z_BAND * z_star
        if abs(abs(x) - mu) < radius and abs(y) < radius and abs(z - z_star) < band:
            new_z = z_star + (band if z >= z_star else -band)
            self._event("trap", f"starting at a {self._system.name} twin equilibrium: zhat {z:.2f} -> {new_z:.2f}")
            return new_z
        return z

    def _dwell_trap(self, x: float) -> None:
        """The rover has circled a twin equilibrium for DWELL_LIMIT_S: a trap, left by switching system."""
        poi = self.cell.b if x > 0 else self.cell.a
        self._event("trap", f"circling {poi.name} for {DWELL_LIMIT_S:.0f} s in {self._system.name}")
        self._segment_end_s = min(self._segment_end_s, self._t_s)  # switch system, at a heading it can

    def _steer_into_fence(self, east_out: float, north_out: float) -> None:
        steers = self._fence_steers
        steers.append(self._t_s)
        while steers and steers[0] < self._t_s - FENCE_CRAMPED_S:
            steers.popleft()
        if len(steers) > FENCE_CRAMPED_STEERS and self._cell_end_s > self._t_s:
            # The cell's attractor does not fit inside the fence here: nearly every step would be turned
            # back, and the rover would crawl along the fence. The schedule's next cell takes over.
            steers.clear()
            self._cell_end_s = self._t_s
            self._event("fence_steer", f"cell {self.cell.label} cramped by the fence: ending it")
        self._steers_here = self._steers_here + 1 if self._steered_at_s == self._t_s else 1
        self._steered_at_s = self._t_s
        x, y, _ = self._state
        n_e, n_n = self._fence.inward_normal(east_out, north_out)
        nx, ny = self.cell.frame.rotate_to_local(n_e, n_n)
        new_z = self._zhat_turning_to(x, y, nx, ny) if self._steers_here <= STEER_RETRIES else None
        if new_z is not None:
            self._set_state(x, y, new_z)
            self._append_knot()
            self._steer_failures = 0
            self._event("fence_steer", f"zhat -> {new_z:.2f}")
            return
        self._steer_failures += 1
        if self._steer_failures <= len(self._order):
            self._event("fence_steer", f"no zhat turns {self._system.name} inward; switching system")
            self._next_segment("segment")
            return
        # No system can be turned inside from this point.
        self._step_back_inside()

    def _step_back_inside(self) -> None:
        """One step straight away from the fence, at the mission speed, to try again from there."""
        x, y, _ = self._state
        e, n = self.cell.frame.to_enu(x, y)
        away_e, away_n = self._fence.inward_normal(e, n)
        dx, dy = self.cell.frame.rotate_to_local(away_e, away_n)
        self._set_state(x + ARC_STEP_M * dx, y + ARC_STEP_M * dy, self._state[2])
        self._t_s += ARC_STEP_M / self._speed_m_s
        self._arc_m += ARC_STEP_M
        self._append_knot(velocity=(self._speed_m_s * away_e, self._speed_m_s * away_n))
        self._steer_failures = 0
        self._event("fence_steer", "one step straight back from the fence")

    def _zhat_turning_to(self, x: float, y: float, nx: float, ny: float) -> float | None:
        """A seeded zhat that turns the planar velocity at (x, y) towards the local direction (nx, ny)."""
        ux, uy, wx, wy = self._system.planar_field_in_z(x, y)
        z_star = self._system.z_star
        # First within the attractor's usual zhat range; far from the cell the flow only turns back with a
        # large zhat (as it would on its own, the x z term bending the orbit home), so then a wider range.
        for low, high, min_cos in ((0.25, 1.75, STEER_MIN_COS), (0.0, 6.0, 0.0)):
            z = self._rng.uniform(low * z_star, high * z_star, STEER_CANDIDATES)
            vx, vy = ux + z * wx, uy + z * wy
            cos = (vx * nx + vy * ny) / np.maximum(np.hypot(vx, vy), 1e-12)
            good = np.flatnonzero(cos > min_cos)
            if good.size:
                return float(z[self._rng.choice(good)])
        return None

    def _watch_reseeds(self, east_m: float, north_m: float) -> None:
        self._reseeds = [r for r in self._reseeds if self._t_s - r[0] <= RESEED_WINDOW_S]
        back = [r for r in self._reseeds if math.hypot(r[1] - east_m, r[2] - north_m) < RESEED_RADIUS_M
                and self._arc_m - r[3] >= RESEED_LOOP_MIN_M]
        self._reseeds.append((self._t_s, east_m, north_m, self._arc_m))
        if len(back) + 1 >= RESEED_RECURRENCES:
            loop_m = (self._arc_m - back[0][3]) / len(back)
            self._on_periodic(f"re-seeded {len(back) + 1} times at ({east_m:.1f}, {north_m:.1f}), "
                              f"a loop of {loop_m:.0f} m")

    def _on_periodic(self, what: str) -> None:
        if self._upcoming_cell is not None:  # the cell is being left anyway, which ends the loop
            self._next_cell()
            return
        self._periodic_hits += 1
        self._detector.reset()
        self._reseeds.clear()
        if self._periodic_hits == 1:
            self._event("periodic_switch", f"{what}: ending the {self._system.name} segment early")
            self._segment_end_s = min(self._segment_end_s, self._t_s)
        else:
            # A POI steered for as overdue keeps that steering, in the detour cell that holds it, taken first.
            sought = None if self._seek is None else (self.cell.a, self.cell.b)[self._seek.which]
            s = self._schedule.insert_detour(b_first=sought is self.cell.b)
            self._event("periodic_detour", f"{what}, again: synthetic POI {s.name} at "
                                           f"({s.east_m:.1f}, {s.north_m:.1f})")
            self._cell_end_s = self._t_s
            self._next_cell()
            if sought is not None:
                which = 0 if self.cell.a is sought else 1
                self._seek = _Seek(which, self._visits.visit_count(self._watch_index[sought.name]), then_other=False)

    def _event(self, kind: str, detail: str) -> None:
        self._events.append(PlanEvent(self._t_s, kind, detail))


class _Knots:
    """Parallel columns of the path's knots: cheap appends in the hot loop, numpy views on demand (C arrays
    of doubles, so that sample() reads them without copying)."""

    FIELDS = ("t", "e", "n", "ve", "vn", "tau", "x", "y", "z", "system", "cell")
    NUMERIC = ("t", "e", "n", "ve", "vn", "tau", "x", "y", "z")

    def __init__(self):
        for f in self.NUMERIC:
            setattr(self, f, array("d"))
        self.system: list[str] = []
        self.cell = array("q")

    def column(self, name: str) -> np.ndarray:
        """A numpy view of a numeric column (or the cell indices); valid until the next change of the knots."""
        return np.frombuffer(getattr(self, name), dtype=np.int64 if name == "cell" else float)

    def append(self, t, e, n, ve, vn, tau, x, y, z, system, cell) -> None:
        # One append a column, spelled out: this runs at every rule that adds a knot.
        self.t.append(t)
        self.e.append(e)
        self.n.append(n)
        self.ve.append(ve)
        self.vn.append(vn)
        self.tau.append(tau)
        self.x.append(x)
        self.y.append(y)
        self.z.append(z)
        self.system.append(system)
        self.cell.append(cell)

    def truncate_after(self, t_s: float) -> None:
        keep = bisect.bisect_right(self.t, t_s)
        keep = max(keep, 1)
        for f in self.FIELDS:
            del getattr(self, f)[keep:]

    def drop_before(self, t_s: float) -> None:
        cut = bisect.bisect_left(self.t, t_s) - 1
        if cut > 256:  # amortise: trimming a column costs a copy
            for f in self.FIELDS:
                del getattr(self, f)[:cut]


@functools.lru_cache(maxsize=64)
def _adapted(standard: StandardSystem, mu_m: float, lateral_scale: float) -> AdaptedSystem:
    """The adapted system of a cell, made once: a due switch asks for the next one at every step it waits."""
    return AdaptedSystem(standard, mu_m, lateral_scale)


def _hermite_basis(s):
    """Cubic Hermite basis at s in [0, 1] (a float or an array)."""
    s2, s3 = s * s, s * s * s
    return 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2


def _position(k: _Knots, i: int, j: int, s: float, h: float) -> tuple[float, float]:
    if h <= 0.0:
        return k.e[i], k.n[i]
    h00, h10, h01, h11 = _hermite_basis(s)
    return (h00 * k.e[i] + h10 * h * k.ve[i] + h01 * k.e[j] + h11 * h * k.ve[j],
            h00 * k.n[i] + h10 * h * k.vn[i] + h01 * k.n[j] + h11 * h * k.vn[j])


def _hermite(k: _Knots, i: int, j: int, s: float, h: float) -> tuple[float, float, float, float]:
    if h <= 0.0:
        return k.e[i], k.n[i], k.ve[i], k.vn[i]
    east, north = _position(k, i, j, s, h)
    s2 = s * s
    d00, d10, d01, d11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s
    ve = (d00 * k.e[i] + d01 * k.e[j]) / h + d10 * k.ve[i] + d11 * k.ve[j]
    vn = (d00 * k.n[i] + d01 * k.n[j]) / h + d10 * k.vn[i] + d11 * k.vn[j]
    return east, north, ve, vn


def _zhat_ranges(waited_s: float) -> tuple[tuple[float, float], ...]:
    """What a due switch may do after waiting waited_s: keep zhat, then jump it within the usual range, then
    within the wide one (each for a third of SWITCH_SEARCH_S)."""
    return ZHAT_RANGES[:int(3 * waited_s / SWITCH_SEARCH_S)]
