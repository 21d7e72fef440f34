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

Fence: setpoints stay inside the fence shrunk by its margin by steering with zhat. The planar velocity is
affine in zhat, (xhat', yhat') = u(xhat, yhat) + zhat w(xhat, yhat), so when the next step would leave the
fence, zhat is re-drawn (seeded, among values that make the velocity point back inside). The path stays a
solution of the same chaotic system - only the coordinate the observer never sees jumps, as in
Pseudocode 2 - so there are no clamped stretches along the fence and no mirrored, predictable bounces.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from companion.cells import Cell, Schedule
from companion.chaos import AdaptedSystem, StandardSystem, attractor_speeds
from companion.config import Mission
from companion.periodicity import PeriodicityDetector

ARC_STEP_M = 0.5  # target arc length per RK4 step; Hermite dense output fills in between
MAX_DTAU = 0.005  # accuracy cap on the model-time step (Chen's fast contraction needs it small)
SLOW_FRACTION = 0.05  # f_min as a fraction of the attractor's typical planar speed
TRAP_RADIUS = 0.01  # normalised distance to an equilibrium that counts as "at" it (Pseudocode 2)
# Lorenz's twin equilibria are weak spirals (growth 0.09 per unit tau against 10 rad of turn): a rover
# that starts or is re-seeded near one circles the POI for minutes. Staying this long this close to it
# counts as a trap too, left as section 5 says: by switching system.
DWELL_LIMIT_S = 20.0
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
STEER_MIN_COS = 0.5  # a re-drawn zhat must turn the velocity within 60 degrees of the inward normal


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
    kind: str  # segment, cell, trap, periodic_switch, periodic_detour, fence_steer, reseed
    detail: str


class Planner:
    def __init__(self, mission: Mission, rng: np.random.Generator, start_east_m: float | None = None,
                 start_north_m: float | None = None, start_t_s: float = 0.0):
        self._mission = mission
        self._rng = rng
        self._speed_m_s = mission.speed_m_s
        chaos = mission.chaos
        self._standard = {"lorenz": StandardSystem.lorenz(chaos.lorenz), "chen": StandardSystem.chen(chaos.chen)}
        self._order = chaos.order
        self._fence = mission.fence
        self._detector = PeriodicityDetector(chaos.periodic_tolerance_m)
        self._schedule = Schedule(mission, rng)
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
        self._dwell_since_s = None
        self._enter_cell(self._schedule.current)
        first = self._schedule.current.a
        east = first.east_m if start_east_m is None else start_east_m
        north = first.north_m if start_north_m is None else start_north_m
        x, y = self.cell.frame.to_local(east, north)
        z = float(rng.uniform(0.5, 1.5)) * self._system.z_star
        self._segment_end_s = self._t_s + self._draw_segment_time()
        self._knots = _Knots()
        self._set_state(x, y, z)
        self._append_knot()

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
        self._check_in_history(t_s)
        self._advance_to(t_s)
        k = self._knots
        i = max(0, bisect.bisect_right(k.t, t_s) - 1)
        j = min(i + 1, len(k.t) - 1)
        h = k.t[j] - k.t[i]
        s = 0.0 if h <= 0.0 else min(max((t_s - k.t[i]) / h, 0.0), 1.0)
        if h <= 0.0:
            i = j
        east, north, ve, vn = _hermite(k, i, j, s, h)
        cell = self._cells[k.cell[i]]
        lin = (lambda arr: arr[i] + s * (arr[j] - arr[i])) if h > 0.0 else (lambda arr: arr[i])
        speed = math.hypot(ve, vn)
        yaw = math.atan2(vn, ve) if speed > 1e-9 else math.atan2(k.vn[i], k.ve[i])
        return Setpoint(t_s, east, north, ve, vn, yaw, cell.index, cell.a.name, cell.b.name, k.system[i],
                        lin(k.tau), lin(k.x), lin(k.y), lin(k.z))

    def reseed(self, t_s: float, east_m: float, north_m: float, zhat: float | None = None) -> None:
        """Restart the chaotic system from the rover's real position at t_s (section 4.2).

        zhat, the coordinate the rover does not show, carries over unless given (say, restored from a log).
        The path planned after t_s was never driven: it is dropped, and so is what the periodicity
        detector had seen of it."""
        if zhat is not None:
            z = zhat
        else:
            z = self.setpoint_at(t_s).zhat if self._knots.t[-1] >= t_s else self._state[2]
        self._knots.truncate_after(t_s)
        self._detector.truncate_after(t_s)
        self._t_s = max(t_s, self._knots.t[-1]) if self._knots.t else t_s
        x, y = self.cell.frame.to_local(east_m, north_m)
        self._set_state(x, y, z)
        self._append_knot()
        self._detector.feed(self._t_s, east_m, north_m)
        self._event("reseed", f"at ({east_m:.2f}, {north_m:.2f}) in cell {self.cell.label}")
        self._watch_reseeds(east_m, north_m)

    def drain_events(self) -> list[PlanEvent]:
        events, self._events = self._events, []
        return events

    def sample(self, times_s: np.ndarray) -> dict[str, np.ndarray]:
        """Setpoints at many times at once (non-decreasing, within the kept history): columns as arrays."""
        times_s = np.asarray(times_s, dtype=float)
        if times_s.size:
            self._check_in_history(float(times_s[0]))
            self._advance_to(float(times_s[-1]))
        k = self._knots
        t = np.asarray(k.t)
        idx = np.clip(np.searchsorted(t, times_s, side="right") - 1, 0, len(t) - 1)
        nxt = np.minimum(idx + 1, len(t) - 1)
        h = t[nxt] - t[idx]
        zero = h <= 0.0
        s = np.where(zero, 0.0, (times_s - t[idx]) / np.where(zero, 1.0, h))
        s = np.clip(s, 0.0, 1.0)
        e, n, ve, vn = (np.asarray(a) for a in (k.e, k.n, k.ve, k.vn))
        h00, h10, h01, h11 = _hermite_basis(s)
        east = h00 * e[idx] + h10 * h * ve[idx] + h01 * e[nxt] + h11 * h * ve[nxt]
        north = h00 * n[idx] + h10 * h * vn[idx] + h01 * n[nxt] + h11 * h * vn[nxt]

        def lin(a):
            a = np.asarray(a)
            return a[idx] + s * (a[nxt] - a[idx])

        cells = np.asarray(k.cell)[idx]
        return {"t_s": times_s, "east_m": east, "north_m": north, "cell": cells,
                "system": np.asarray(k.system, dtype=object)[idx], "tau": lin(k.tau), "xhat": lin(k.x),
                "yhat": lin(k.y), "zhat": lin(k.z)}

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

    def _advance_to(self, t_s: float) -> None:
        while self._knots.t[-1] < t_s:
            self._step()
        self._knots.drop_before(t_s - HISTORY_S)

    def _step(self) -> None:
        if self._t_s >= self._cell_end_s:
            self._next_cell()
            return
        if self._t_s >= self._segment_end_s:
            self._next_segment("segment")
            return
        x, y, z = self._state
        k = self._k
        speed = math.hypot(k[0], k[1])
        if speed < 2.0 * self._f_min and self._escape_trap(x, y, z):
            x, y, z = self._state
            k = self._k
            speed = math.hypot(k[0], k[1])
        else:
            self._in_trap = False
        h = min(ARC_STEP_M / max(speed, self._f_min), MAX_DTAU)
        new, mid_speed, k_new = self._system.rk4_step(x, y, z, h, k)
        east, north = self.cell.frame.to_enu(new[0], new[1])
        if self._fence is not None and not self._fence.contains(east, north):
            self._steer_into_fence(east, north)
            return
        end_speed = math.hypot(k_new[0], k_new[1])
        f_min = self._f_min
        dt = h / 6.0 * (max(speed, f_min) + 4.0 * max(mid_speed, f_min) + max(end_speed, f_min)) / self._speed_m_s
        self._t_s += dt
        self._tau += h
        self._arc_m += h / 6.0 * (speed + 4.0 * mid_speed + end_speed)
        self._state, self._k = new, k_new
        self._append_knot(east, north)
        self._watch_dwell(new[0], new[1])
        period_m = self._detector.feed(self._t_s, east, north)
        if period_m is not None:
            self._on_periodic(f"path retraced with a period of {period_m:.1f} m")

    def _set_state(self, x: float, y: float, z: float) -> None:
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
        self._system = AdaptedSystem(self._standard[name], self._cell.frame.mu_m, self._mission.chaos.lateral_scale)
        self._f_min = SLOW_FRACTION * attractor_speeds(self._standard[name]).typical_planar_speed(self._system)

    def _enter_cell(self, cell: Cell) -> None:
        self._cell = cell
        self._cells[cell.index] = cell
        self._cell_end_s = self._t_s + cell.time_s
        self._periodic_hits = 0
        self._reseeds.clear()
        self._use_system(self._order[self._order_index])

    def _next_cell(self) -> None:
        east, north = self.cell.frame.to_enu(self._state[0], self._state[1])
        self._enter_cell(self._schedule.advance())
        x, y = self.cell.frame.to_local(east, north)
        self._set_state(x, y, self._state[2])
        self._append_knot(east, north)
        self._detector.reset()
        self._event("cell", f"{self.cell.label} for {self.cell.time_s:.0f} s")

    def _next_segment(self, kind: str) -> None:
        self._order_index = (self._order_index + 1) % len(self._order)
        self._use_system(self._order[self._order_index])
        self._segment_end_s = self._t_s + self._draw_segment_time()
        self._set_state(*self._state)
        self._append_knot()
        self._event(kind, f"{self._system.name} until t = {self._segment_end_s:.1f} s")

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

    def _watch_dwell(self, x: float, y: float) -> None:
        radius = DWELL_RADIUS_FRACTION * self._system.mu_m
        near = abs(abs(x) - self._system.mu_m) < radius and abs(y) < radius
        if not near:
            self._dwell_since_s = None
        elif self._dwell_since_s is None:
            self._dwell_since_s = self._t_s
        elif self._t_s - self._dwell_since_s > DWELL_LIMIT_S:
            self._dwell_since_s = None
            poi = self.cell.b if x > 0 else self.cell.a
            self._event("trap", f"circling {poi.name} for {DWELL_LIMIT_S:.0f} s in {self._system.name}")
            self._next_segment("segment")

    def _steer_into_fence(self, east_out: float, north_out: float) -> None:
        x, y, _ = self._state
        n_e, n_n = self._fence.inward_normal(east_out, north_out)
        nx, ny = self.cell.frame.rotate_to_local(n_e, n_n)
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
                new_z = float(z[self._rng.choice(good)])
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
        # No system can be turned inside from this point: drive one step straight away from the fence, at
        # the mission speed, and try again from there.
        e, n = self.cell.frame.to_enu(x, y)
        away_e, away_n = self._fence.inward_normal(e, n)
        dx, dy = self.cell.frame.rotate_to_local(away_e, away_n)
        self._set_state(x + ARC_STEP_M * dx, y + ARC_STEP_M * dy, self._state[2])
        self._t_s += ARC_STEP_M / self._speed_m_s
        self._arc_m += ARC_STEP_M
        self._append_knot(velocity=(self._speed_m_s * away_e, self._speed_m_s * away_n))
        self._steer_failures = 0
        self._event("fence_steer", "one step straight back from the fence")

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
        self._periodic_hits += 1
        self._detector.reset()
        self._reseeds.clear()
        if self._periodic_hits == 1:
            self._event("periodic_switch", f"{what}: ending the {self._system.name} segment early")
            self._next_segment("segment")
        else:
            s = self._schedule.insert_detour()
            self._event("periodic_detour", f"{what}, again: synthetic POI {s.name} at "
                                           f"({s.east_m:.1f}, {s.north_m:.1f})")
            self._cell_end_s = self._t_s
            self._next_cell()

    def _event(self, kind: str, detail: str) -> None:
        self._events.append(PlanEvent(self._t_s, kind, detail))


class _Knots:
    """Parallel lists of the path's knots: cheap appends in the hot loop, arrays on demand."""

    FIELDS = ("t", "e", "n", "ve", "vn", "tau", "x", "y", "z", "system", "cell")

    def __init__(self):
        for f in self.FIELDS:
            setattr(self, f, [])

    def append(self, t, e, n, ve, vn, tau, x, y, z, system, cell) -> None:
        # One append a list, spelled out: this runs once per integration step.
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
        if cut > 256:  # amortise: trimming lists costs a copy
            for f in self.FIELDS:
                del getattr(self, f)[:cut]


def _hermite_basis(s):
    """Cubic Hermite basis at s in [0, 1] (a float or an array)."""
    s2, s3 = s * s, s * s * s
    return 2 * s3 - 3 * s2 + 1, s3 - 2 * s2 + s, -2 * s3 + 3 * s2, s3 - s2


def _hermite(k: _Knots, i: int, j: int, s: float, h: float) -> tuple[float, float, float, float]:
    if h <= 0.0:
        return k.e[i], k.n[i], k.ve[i], k.vn[i]
    h00, h10, h01, h11 = _hermite_basis(s)
    s2 = s * s
    east = h00 * k.e[i] + h10 * h * k.ve[i] + h01 * k.e[j] + h11 * h * k.ve[j]
    north = h00 * k.n[i] + h10 * h * k.vn[i] + h01 * k.n[j] + h11 * h * k.vn[j]
    d00, d10, d01, d11 = 6 * s2 - 6 * s, 3 * s2 - 4 * s + 1, -6 * s2 + 6 * s, 3 * s2 - 2 * s
    ve = (d00 * k.e[i] + d01 * k.e[j]) / h + d10 * k.ve[i] + d11 * k.ve[j]
    vn = (d00 * k.n[i] + d01 * k.n[j]) / h + d10 * k.vn[i] + d11 * k.vn[j]
    return east, north, ve, vn
