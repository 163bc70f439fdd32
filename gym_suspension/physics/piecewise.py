"""Exact event-driven integration of a vehicle with bump stops and unilateral tyres.

With the elements of :mod:`gym_suspension.vehicles.elements` the dynamics are piecewise
linear: every element has a guard ``g = Gx x + Gr r + Gp p - g0`` (stop i in extension
``s_i - r``, in compression ``-s_i - r``, tyre c in the air ``f_c - L_c``) and is engaged
where its guard is positive. In a mode (the set of engaged elements)

    dx/dt = A_m x + B u + E_m p(t) + Eh_m r(t) + c_m,

and the vector field is continuous across every switch (a stop engages at zero force, a
tyre leaves the road at zero load). Between events the solution is closed form: with the
particular solution of the road, ``x_p(t) = Re(sum_j X_j e^{i w_j t})``,
``X_j = (i w_j I - A_m)^{-1} (E_m + Eh_m / (i w_j)) V_j``, the rest ``z = x - x_p`` obeys
``dz/dt = A_m z + B u + c_m`` and is one matrix exponential of the augmented matrix
``[[A_m, B, c_m], [0, 0, 0]]``, which needs no inverse of ``A_m`` (singular with a wheel in
the air). A harmonic at a resonance of ``A_m`` (as in
:func:`gym_suspension.physics.exact.harmonic_input_gains`) joins the augmented matrix as
two
exosystem states ``e^{+-i w t}`` instead.

Events are located on the exact trajectory: the guards are sampled (spacing at most
``1 / samples_per_radian`` radians of the fastest mode or road harmonic, so a crossing and
its return within one sample are a graze of depth ~1e-1 of that oscillation at most), the
first sign change is bracketed and refined by Brent's method, the mode switches and the
integration continues. Mode matrices are built on first use and cached.

At an event every guard at zero switches at once (guards crossing within
:data:`SAME_INSTANT` of each other: left and right stations on identical tracks, the equal
stations of a symmetric vehicle), each to the side its trajectory leaves zero towards (its
rate's sign, at a graze its curvature's), so the new mode does not send any of them back at
the same instant; a guard that left zero and returns within the first sample is bracketed
after it has left, not at its rounding-sized start value. :class:`EventLog` tells a
chattering contact (many switches, time advancing) from a stall (switches at one instant,
which this rules out; an internal error if it happens).
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.linalg

from gym_suspension.physics.discrete import VehicleModel
from gym_suspension.physics.step import StepResult, stage_cost, vehicle_step
from gym_suspension.road.random_phase import velocity_coefficients
from gym_suspension.vehicles.description import LinearVehicle
from gym_suspension.vehicles.elements import force_columns, suspension_rows, wheel_force_columns

FloatArray = npt.NDArray[np.float64]
ComplexArray = npt.NDArray[np.complex128]
AugmentedArray = npt.NDArray[np.floating | np.complexfloating]
BoolArray = npt.NDArray[np.bool_]
MAX_EVENTS = 200
"""Guard switches per step beyond which the integration gives up (a chattering contact)."""
ROOT_XTOL = 1e-12
"""Brent's method's tolerance on an event time (s)."""
SAME_INSTANT = 4.0 * ROOT_XTOL
"""Guards whose crossings are this close (s) to an event's are at the event: they switch
with it (the event time is known to ``ROOT_XTOL`` only, so their order is rounding)."""
GUARD_ROUNDING = 1e-12
"""Relative rounding of a guard value or rate (of the sum of its terms' sizes). Generous:
the sampled trajectory is a product of up to ~100 step matrices; a guard this close to zero
differs from zero by less than the physics resolves."""

_blas: list[Any] = []  # the cached threadpoolctl controller, once looked up


def one_blas_thread() -> contextlib.AbstractContextManager[Any]:
    """One BLAS thread while events are located, when threadpoolctl is installed.

    The event search calls ``scipy.linalg.expm`` on matrices of ~10 rows; with OpenBLAS's
    threads on cores other processes use, each call waits on its threads (measured 10-20
    times slower under load). Optional: without threadpoolctl this does nothing.
    """
    if not _blas:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:  # not a dependency of the env
            _blas.append(None)
        else:
            _blas.append(ThreadpoolController())
    controller = _blas[0]
    if controller is None:
        return contextlib.nullcontext()
    return controller.limit(limits=1, user_api="blas")


@dataclass(frozen=True, eq=False)
class Mode:
    """One mode's matrices: ``A, E, Eh, c`` of its dynamics and what integrates them.

    ``augmented`` is ``[[A, B, c], [0, 0, 0]]`` ((n + m + 1) square); ``resolvent``
    (h, n, q) is ``(i w I - A)^{-1} (E + Eh / (i w))`` at the regular harmonics
    (``regular`` mask, the rest resonant); ``omega`` the fastest rate (rad/s) of the mode
    or the road, which sets the guards' sampling.
    """

    active: tuple[bool, ...]
    A: FloatArray
    E: FloatArray
    Eh: FloatArray
    c: FloatArray
    augmented: FloatArray
    resolvent: ComplexArray
    regular: npt.NDArray[np.bool_]
    omega: float
    steps: dict[float, FloatArray] = field(default_factory=dict)

    @property
    def linear(self) -> bool:
        return not any(self.active)


@dataclass(frozen=True, eq=False)
class GuardRates:
    """Guard values, rates (1/s) and curvatures (1/s^2) at a point, each with the sum of
    its terms' sizes (``*_scale``), which bounds its rounding."""

    value: FloatArray
    rate: FloatArray
    curvature: FloatArray
    value_scale: FloatArray
    rate_scale: FloatArray
    curvature_scale: FloatArray


@dataclass
class EventLog:
    """The guard switches of one step, which tell a chattering contact from a stall.

    A chatter switches many times with time advancing; a stall (an inconsistent mode
    switch, which the consistent switching of :meth:`PiecewiseVehicle._settle` rules out)
    switches back and forth at one instant. Both end the step with an error saying which.
    """

    k: int
    t_start: float
    names: tuple[str, ...]
    max_at_instant: int
    events: int = 0
    idle: int = 0  # events that switched nothing (a guard found at zero stays)
    instants: int = 0
    instant: float = -math.inf  # the start (s into the step) of the current instant
    at_instant: int = 0
    shortest: float = math.inf  # the shortest time between two instants (s)
    guards: set[int] = field(default_factory=set)

    def switched(self, s: float, guards: npt.ArrayLike) -> None:
        """Record the switch of ``guards`` at ``s`` into the step (none: an event that
        changed no mode, which counts towards a stall)."""
        flips = [int(j) for j in np.atleast_1d(guards)]
        if s - self.instant > SAME_INSTANT:
            if self.instants:
                self.shortest = min(self.shortest, s - self.instant)
            self.instant, self.at_instant = s, 0
            self.instants += 1
        self.at_instant += 1
        self.events += len(flips)
        self.idle += not flips
        self.guards.update(flips)
        t = self.t_start + s
        if self.at_instant > self.max_at_instant:
            raise RuntimeError(
                f"the event search stalled in step {self.k} at t = {t:.12g} s: "
                f"{self.at_instant} mode switches without time advancing (guards "
                f"{self._names()}); an internal error of the event-driven step, please "
                "report it with the configuration and seed"
            )
        if self.events + self.idle > MAX_EVENTS:
            raise RuntimeError(
                f"more than {MAX_EVENTS} events in step {self.k} (t = {self.t_start:.6g} s "
                f"to {t:.6g} s): a chattering contact, guards {self._names()} switching "
                f"at {self.instants} distinct instants, the closest {self.shortest:.3g} s "
                "apart; a smaller dt spreads the switches over more steps"
            )

    def _names(self) -> str:
        return ", ".join(self.names[j] for j in sorted(self.guards))


@dataclass(eq=False)
class ContactRoad:
    """One episode's road under the contacts: ``p_c(t) = Re(sum_j V_jc e^{i w_j t})``.

    ``velocity`` (h, q) complex coefficients, ``height`` ``V / (i w)``; ``particular`` caches
    per mode the particular solution's coefficients ``X`` (h, n) and, for resonant
    harmonics, the mode's augmented matrix with their exosystem.
    """

    velocity: ComplexArray
    height: ComplexArray
    particular: dict[tuple[bool, ...], ComplexArray] = field(default_factory=dict)
    augmented: dict[tuple[bool, ...], npt.NDArray[np.complexfloating]] = field(default_factory=dict)


class PiecewiseVehicle:
    """A vehicle with bump stops and/or unilateral tyres, integrated exactly between events.

    Parameters
    ----------
    vehicle : LinearVehicle
    dt : float
        Step (s); forces are held over a step (zero-order hold).
    frequencies : (h,) ndarray
        Road harmonics (rad/s).
    speed : float
        Driving speed (m/s): contact c's road is the front's delayed by ``offset_c / speed``.
    rattle_space : float
        ``r`` (m): the stops act beyond ``|s_i| > r``.
    bump_stiffness : (m,) ndarray or None
        Stop stiffness per station (N/m); None: no bump stops.
    unilateral : bool
        Whether the tyres can lift off.
    samples_per_radian : float
        Guard samples per radian of the fastest oscillation (see the module docstring).
    resonance_tol : float
        A harmonic within ``resonance_tol * max(1, w)`` of a pole of a mode is resonant.
    """

    def __init__(self, vehicle: LinearVehicle, dt: float, frequencies: FloatArray, speed: float,
                 rattle_space: float, bump_stiffness: FloatArray | None = None,
                 unilateral: bool = False, *, samples_per_radian: float = 2.0,
                 resonance_tol: float = 1e-7) -> None:  # fmt: skip
        v = vehicle
        self.vehicle, self.dt, self.rattle_space = v, float(dt), float(rattle_space)
        self.frequencies = np.asarray(frequencies, dtype=float)
        self.delays = v.offsets / float(speed)
        self.samples_per_radian, self.resonance_tol = samples_per_radian, resonance_tol
        self.unilateral = bool(unilateral)
        self.bump_stiffness = None if bump_stiffness is None else np.asarray(bump_stiffness, float)
        n, q = v.n_states, v.n_contacts
        self.F, self.DF = force_columns(v)
        rows_x, rows_r, rows_p, offsets = [], [], [], []
        if self.bump_stiffness is not None:
            self.S = suspension_rows(v)
            for sign in (1.0, -1.0):
                rows_x.append(sign * self.S)
                rows_r.append(np.zeros((v.n_inputs, q)))
                rows_p.append(np.zeros((v.n_inputs, q)))
                offsets.append(np.full(v.n_inputs, self.rattle_space))
        if self.unilateral:
            self.G = wheel_force_columns(v)
            t = v.tire
            rows_x.append(t.Tx), rows_r.append(t.Th), rows_p.append(t.Tv)
            offsets.append(t.static_load)
        if not rows_x:
            raise ValueError("PiecewiseVehicle needs bump stops, unilateral tyres or both")
        self.Gx, self.Gr, self.Gp = (np.vstack(a) for a in (rows_x, rows_r, rows_p))
        self.g0 = np.concatenate(offsets)
        self.n_guards = self.g0.size
        self._abs_guard_rows = (np.abs(self.Gx), np.abs(self.Gr), np.abs(self.Gp))
        self._modes: dict[tuple[bool, ...], Mode] = {}
        self._n = n

    @property
    def modes(self) -> tuple[tuple[bool, ...], ...]:
        """The modes built so far (the guards engaged in each), in order of first use."""
        return tuple(self._modes)

    @property
    def guard_names(self) -> tuple[str, ...]:
        """What each guard (each entry of a mode) engages."""
        v, names = self.vehicle, []
        if self.bump_stiffness is not None:
            names += [f"bump_stop_extension_{a}" for a in v.inputs]
            names += [f"bump_stop_compression_{a}" for a in v.inputs]
        if self.unilateral:
            names += [f"liftoff_{c.name}" for c in v.contacts]
        return tuple(names)

    def bump_forces(self, x: FloatArray) -> FloatArray:
        """(m, B) bump-stop force along each suspension for states ``x`` (n, B) (N)."""
        if self.bump_stiffness is None:
            return np.zeros((self.vehicle.n_inputs, x.shape[1]))
        s, r = self.S @ x, self.rattle_space
        return -self.bump_stiffness[:, None] * (np.maximum(s - r, 0.0) - np.maximum(-s - r, 0.0))

    # ----- roads and modes -----------------------------------------------------------------
    def road(self, amplitudes: FloatArray, phases: FloatArray) -> ContactRoad:
        """The road under the contacts for track phases ``phases`` (n_tracks, h) (rad)."""
        w = self.frequencies
        vel = velocity_coefficients(amplitudes, w, np.asarray(phases, dtype=float).T).T
        contact = vel[self.vehicle.tracks].T * np.exp(-1j * np.multiply.outer(w, self.delays))
        return ContactRoad(contact, contact / (1j * w[:, None]))

    def mode(self, active: tuple[bool, ...]) -> Mode:
        """The matrices of the mode with guards ``active`` engaged (cached)."""
        cached = self._modes.get(active)
        if cached is not None:
            return cached
        v, n, m = self.vehicle, self._n, self.vehicle.n_inputs
        A, E, Eh, c = v.A.copy(), v.E.copy(), v.Eh.copy(), np.zeros(n)
        flags = np.asarray(active, dtype=bool)
        if self.bump_stiffness is not None:
            k, r = self.bump_stiffness, self.rattle_space
            for sign, block in ((1.0, flags[:m]), (-1.0, flags[m : 2 * m])):
                for i in np.flatnonzero(block):
                    A -= k[i] * np.outer(self.F[:, i], self.S[i])
                    c += sign * k[i] * r * self.F[:, i]
            flags = flags[2 * m :]
        if self.unilateral:
            t = v.tire
            for j in np.flatnonzero(flags):
                A += np.outer(self.G[:, j], t.Tx[j])
                E += np.outer(self.G[:, j], t.Tv[j])
                Eh += np.outer(self.G[:, j], t.Th[j])
                c -= self.G[:, j] * t.static_load[j]
        aug = np.zeros((n + m + 1, n + m + 1))
        aug[:n, :n], aug[:n, n : n + m], aug[:n, n + m] = A, v.B, c
        w = self.frequencies
        poles = np.linalg.eigvals(A)
        gap = np.min(np.abs(1j * w[:, None] - poles[None, :]), axis=1)
        regular = gap >= self.resonance_tol * np.maximum(1.0, w)
        inputs = E[None] + Eh[None] / (1j * w[:, None, None])  # (h, n, q)
        resolvent = np.zeros((w.size, n, v.n_contacts), dtype=complex)
        lhs = 1j * w[regular, None, None] * np.eye(n) - A
        resolvent[regular] = np.linalg.solve(lhs, inputs[regular])
        omega = float(max(np.max(np.abs(poles)), np.max(w)))
        mode = Mode(active, A, E, Eh, c, aug, resolvent, regular, omega)
        self._modes[active] = mode
        return mode

    def _particular(self, mode: Mode, road: ContactRoad) -> ComplexArray:
        """(h, n + 2q) ``[X, height, velocity]``: one product gives ``x_p``, ``r`` and ``p``."""
        combined = road.particular.get(mode.active)
        if combined is None:
            X = np.einsum("hnq,hq->hn", mode.resolvent, road.velocity)
            X[~mode.regular] = 0.0
            combined = np.hstack([X, road.height, road.velocity])
            road.particular[mode.active] = combined
        return combined

    def _augmented(self, mode: Mode, road: ContactRoad) -> AugmentedArray:
        """The mode's augmented matrix, with the exosystem of its resonant harmonics if any."""
        if mode.regular.all():
            return mode.augmented
        cached = road.augmented.get(mode.active)
        if cached is None:
            n, size = self._n, mode.augmented.shape[0]
            res = np.flatnonzero(~mode.regular)
            w = self.frequencies[res]
            b = np.einsum("hnq,hq->hn", mode.E[None] + mode.Eh[None] / (1j * w[:, None, None]),
                          road.velocity[res])  # fmt: skip
            k = res.size
            cached = np.zeros((size + 2 * k, size + 2 * k), dtype=complex)
            cached[:size, :size] = mode.augmented
            cached[:n, size : size + k] = b.T / 2
            cached[:n, size + k :] = b.conj().T / 2
            cached[size:, size:] = np.diag(np.concatenate([1j * w, -1j * w]))
            road.augmented[mode.active] = cached
        return cached

    # ----- the exact trajectory ------------------------------------------------------------
    def _road_at(self, road: ContactRoad, times: FloatArray) -> tuple[FloatArray, FloatArray]:
        phase = np.exp(1j * np.multiply.outer(times, self.frequencies))  # (T, h)
        return (phase @ road.height).real, (phase @ road.velocity).real

    def guards(self, road: ContactRoad, times: FloatArray, x: FloatArray) -> FloatArray:
        """(T, n_guards) guard values at absolute ``times`` (T,) and states ``x`` (T, n)."""
        r, p = self._road_at(road, times)
        return x @ self.Gx.T + r @ self.Gr.T + p @ self.Gp.T - self.g0

    def _start(self, mode: Mode, road: ContactRoad, t0: float, x0: FloatArray,
               u: FloatArray) -> tuple[AugmentedArray, ComplexArray]:  # fmt: skip
        """Initial augmented vector of a segment from ``(t0, x0)`` and its matrix."""
        X = self._particular(mode, road)[:, : self._n]
        xp0 = (np.exp(1j * self.frequencies * t0) @ X).real
        w0: list[npt.ArrayLike] = [x0 - xp0, u, [1.0]]
        aug = self._augmented(mode, road)
        if aug.shape[0] > mode.augmented.shape[0]:
            wr = self.frequencies[~mode.regular]
            w0 += [np.exp(1j * wr * t0), np.exp(-1j * wr * t0)]
        return np.concatenate(w0), X

    def trajectory(self, mode: Mode, road: ContactRoad, t0: float, x0: FloatArray,
                   u: FloatArray, s: FloatArray) -> FloatArray:  # fmt: skip
        """(T, n) states at ``t0 + s`` (s (T,) >= 0) of the segment from ``x0`` in ``mode``."""
        w0, X = self._start(mode, road, t0, x0, u)
        aug = self._augmented(mode, road)
        s = np.atleast_1d(np.asarray(s, dtype=float))
        homogeneous = np.stack([(scipy.linalg.expm(aug * si) @ w0)[: self._n] for si in s])
        phase = np.exp(1j * np.multiply.outer(t0 + s, self.frequencies))
        return homogeneous.real + (phase @ X).real

    def _samples(self, mode: Mode, road: ContactRoad, t0: float, x0: FloatArray, u: FloatArray,
                 span: float) -> tuple[FloatArray, FloatArray, FloatArray]:  # fmt: skip
        """Sample times (K + 1,) in [0, span], the states (K + 1, n) and guards there."""
        K = max(1, math.ceil(span * mode.omega * self.samples_per_radian))
        h = span / K
        s = h * np.arange(K + 1)
        s[-1] = span
        n, q = self._n, self.vehicle.n_contacts
        phase = np.exp(1j * np.multiply.outer(t0 + s, self.frequencies))
        P = (phase @ self._particular(mode, road)).real  # x_p, r, p at the samples
        xp, r, p = P[:, :n], P[:, n : n + q], P[:, n + q :]
        w0 = np.concatenate([x0 - xp[0], u, [1.0]])
        aug = self._augmented(mode, road)
        if aug.shape[0] > w0.size:
            wr = self.frequencies[~mode.regular]
            w0 = np.concatenate([w0, np.exp(1j * wr * t0), np.exp(-1j * wr * t0)])
        step = mode.steps.get(h) if aug is mode.augmented else None
        if step is None:
            step = scipy.linalg.expm(aug * h)
            if aug is mode.augmented and span == self.dt:
                mode.steps[h] = step
        states = [w0]
        for _ in range(K):
            states.append(step @ states[-1])
        x = np.stack(states)[:, :n].real + xp
        return s, x, x @ self.Gx.T + r @ self.Gr.T + p @ self.Gp.T - self.g0

    def _guard_along(self, s: float, mode: Mode, road: ContactRoad, t0: float, x0: FloatArray,
                     u: FloatArray, j: int) -> float:  # fmt: skip
        """Guard ``j`` at ``t0 + s`` on the segment from ``(t0, x0)`` in ``mode``."""
        xs = self.trajectory(mode, road, t0, x0, u, np.array([s]))
        return float(self.guards(road, np.array([t0 + s]), xs)[0, j])

    # ----- one step ------------------------------------------------------------------------
    def active_at(self, road: ContactRoad, t: float, x: FloatArray) -> tuple[bool, ...]:
        """The elements engaged at ``(t, x)``: guards > 0."""
        return tuple(bool(g > 0.0) for g in self.guards(road, np.array([t]), x[None])[0])

    def guard_rates(self, mode: Mode, road: ContactRoad, t: float, x: FloatArray,
                    u: FloatArray) -> GuardRates:  # fmt: skip
        """The guards at ``(t, x)``, their first two time derivatives on ``mode``'s field and
        the rounding bound of each (from the sizes of the terms summed). The road's
        derivatives are its harmonics' (``r' = p``)."""
        w, vel = self.frequencies, road.velocity
        phase = np.exp(1j * w * t)[:, None] * vel  # (h, q): the harmonics' velocities at t
        aw = np.abs(vel)
        r, p = (phase / (1j * w[:, None])).sum(0).real, phase.sum(0).real
        a, jerk = (1j * w[:, None] * phase).sum(0).real, (-(w**2)[:, None] * phase).sum(0).real
        r_s, p_s = (aw / w[:, None]).sum(0), aw.sum(0)
        a_s, j_s = (w[:, None] * aw).sum(0), ((w**2)[:, None] * aw).sum(0)
        A, E, Eh, B = mode.A, mode.E, mode.Eh, self.vehicle.B
        aA, aE, aEh = np.abs(A), np.abs(E), np.abs(Eh)
        aGx, aGr, aGp = self._abs_guard_rows
        dx = A @ x + B @ u + E @ p + Eh @ r + mode.c
        dx_s = aA @ np.abs(x) + np.abs(B) @ np.abs(u) + aE @ p_s + aEh @ r_s + np.abs(mode.c)
        ddx, ddx_s = A @ dx + E @ a + Eh @ p, aA @ dx_s + aE @ a_s + aEh @ p_s
        return GuardRates(
            self.Gx @ x + self.Gr @ r + self.Gp @ p - self.g0,
            self.Gx @ dx + self.Gr @ p + self.Gp @ a,
            self.Gx @ ddx + self.Gr @ a + self.Gp @ jerk,
            aGx @ np.abs(x) + aGr @ r_s + aGp @ p_s + np.abs(self.g0),
            aGx @ dx_s + aGr @ p_s + aGp @ a_s,
            aGx @ ddx_s + aGr @ a_s + aGp @ j_s,
        )

    def _settle(self, mode: Mode, road: ContactRoad, t: float, x: FloatArray, u: FloatArray,
                active: list[bool], crossed: int = -1,
                forced: bool = False) -> tuple[list[bool], BoolArray]:  # fmt: skip
        """The consistent mode at an event ``(t, x)`` reached in ``mode``, and which guards
        sit at zero there (exempt from the next segment's start check).

        Every guard at zero (its crossing within :data:`SAME_INSTANT` of ``t``, or its value
        within rounding) takes the side its trajectory leaves zero towards, all at once: the
        sign of its rate, else of its curvature, else (flat to rounding: both sides give
        the same motion) its side as it is. The rates are any mode's, to rounding, since the
        field is continuous across the switches; the curvatures are the mode's after the
        rate-decided switches (the field's derivative jumps by an element's column times its
        guard's rate). ``crossed`` (the guard whose root brought the segment here) switches
        by its value if that is beyond rounding; ``forced``: it switches regardless (its
        trajectory in ``mode`` leaves zero on its wrong side: its rates were rounding).
        """
        g = self.guard_rates(mode, road, t, x, u)
        at_zero = np.abs(g.value) <= np.abs(g.rate) * SAME_INSTANT + GUARD_ROUNDING * g.value_scale
        new = list(active)
        flat = []
        for j in np.flatnonzero(at_zero):
            if abs(g.rate[j]) > GUARD_ROUNDING * g.rate_scale[j]:
                new[j] = bool(g.rate[j] > 0.0)
            else:
                flat.append(j)
        if flat:
            if new != active:
                g = self.guard_rates(self.mode(tuple(new)), road, t, x, u)
            for j in flat:
                if abs(g.curvature[j]) > GUARD_ROUNDING * g.curvature_scale[j]:
                    new[j] = bool(g.curvature[j] > 0.0)
        if crossed >= 0:
            if forced:
                new[crossed] = not active[crossed]
            elif not at_zero[crossed]:
                new[crossed] = bool(g.value[crossed] > 0.0)
            at_zero[crossed] = True
        return new, at_zero

    def step(self, road: ContactRoad, x: FloatArray, u: FloatArray, k: int,
             linear_next: FloatArray | None = None, r: FloatArray | None = None,
             p: FloatArray | None = None) -> tuple[FloatArray, int]:  # fmt: skip
        """The state after step ``k`` (from ``t = k dt``) with forces ``u`` held, and the
        number of events (guard switches) in it. ``linear_next`` (the linear model's step)
        is returned as is when no element engages during the step; ``r``, ``p`` (q,), the
        road under the contacts at the step start, save computing it."""
        t_start = k * self.dt
        if r is None or p is None:
            g = self.guards(road, np.array([t_start]), x[None])[0]
        else:
            g = self.Gx @ x + self.Gr @ r + self.Gp @ p - self.g0
        active = [bool(gj > 0.0) for gj in g]
        at_zero = np.zeros(self.n_guards, dtype=bool)
        # A guard at zero at the step start (a step that ended on an event) takes its side by
        # its rate, as at an event. The screen keeps this off the common path: |g| beyond
        # 1e-7 of its terms is far beyond rounding and any crossing within SAME_INSTANT.
        if np.any(np.abs(g) <= 1e-7 * (self._abs_guard_rows[0] @ np.abs(x) + np.abs(self.g0))):
            active, at_zero = self._settle(self.mode(tuple(active)), road, t_start, x, u, active)
        with contextlib.ExitStack() as stack:
            return self._integrate(road, x, u, k, linear_next, active, at_zero, stack)

    def _integrate(self, road: ContactRoad, x: FloatArray, u: FloatArray, k: int,
                   linear_next: FloatArray | None, active: list[bool], at_zero: BoolArray,
                   stack: contextlib.ExitStack) -> tuple[FloatArray, int]:  # fmt: skip
        """The event loop of :meth:`step` (one BLAS thread from the first event on)."""
        t_start, dt = k * self.dt, self.dt
        s0, limited = 0.0, False
        log = EventLog(k, t_start, self.guard_names, 4 * self.n_guards + 4)
        while True:
            mode = self.mode(tuple(active))
            t0 = t_start + s0
            s, X, guards = self._samples(mode, road, t0, x, u, dt - s0)
            sign = np.where(active, -1.0, 1.0)  # inactive guards must stay <= 0
            bad = sign * guards > 0.0
            bad[0, at_zero] = False  # guards at zero: their side is set by their rates
            if bad[0].any():  # started on the wrong side beyond rounding: switch it
                flips = np.flatnonzero(bad[0])
                for j in flips:
                    active[j] = not active[j]
                at_zero = at_zero | bad[0]
                log.switched(s0, flips)
                continue
            rows = np.flatnonzero(bad.any(axis=1))
            if rows.size == 0:
                if mode.linear and log.events == 0 and linear_next is not None:
                    return linear_next, 0
                return X[-1], log.events
            if not limited:
                stack.enter_context(one_blas_thread())
                limited = True
            i = rows[0]
            best, which, forced = math.inf, -1, False
            for j in np.flatnonzero(bad[i]):
                args = (mode, road, t0, x, u, int(j))
                root, immediate = self._crossing(
                    s[i - 1], s[i], sign[j], bool(at_zero[j] and i == 1), args
                )
                if root < best:
                    best, which, forced = root, int(j), immediate
            x = self.trajectory(mode, road, t0, x, u, np.array([best]))[0]
            s0 += best
            new, at_zero = self._settle(mode, road, t_start + s0, x, u, active, which, forced)
            log.switched(s0, [j for j in range(self.n_guards) if new[j] != active[j]])
            active = new
            if s0 >= dt:
                return x, log.events

    def _crossing(self, a: float, b: float, sign: float, from_zero: bool,
                  args: tuple[Any, ...]) -> tuple[float, bool]:  # fmt: skip
        """The first time in ``[a, b]`` where guard ``args[-1]`` goes to its wrong side
        (``sign * g > 0``, wrong at ``b``), and whether that is immediate (a guard at zero
        at ``a = 0`` whose trajectory leaves zero on its wrong side)."""

        def wrong(s: float) -> bool:
            return bool(sign * self._guard_along(s, *args) > 0.0)

        if from_zero:
            # The guard sits at zero at the segment start, on the side its rate points to:
            # its value there is rounding, no bracket end. Find where it is on its right side
            # (halving towards the start) and bracket its return after that.
            m = b / 2
            while wrong(m):
                if m <= SAME_INSTANT:
                    return a, True
                b, m = m, m / 2
            a = m
        elif wrong(a):
            return a, False
        if not wrong(b):
            return b, False  # a violation of rounding size only: switch at the sample
        # the field is continuous: a time error dt gives a state error ~dt^2
        from scipy.optimize import brentq  # imported where used (a fifth of a second)

        return brentq(self._guard_along, a, b, args=args, xtol=ROOT_XTOL), False


def piecewise_vehicle_step(piecewise: PiecewiseVehicle, model: VehicleModel,
                           roads: list[ContactRoad], x: FloatArray, u: FloatArray,
                           d: FloatArray, r: FloatArray, p: FloatArray,
                           steps: npt.NDArray[np.integer], rattle_space: float,
                           ) -> StepResult:  # fmt: skip
    """:func:`~gym_suspension.physics.step.vehicle_step` with the nonlinear elements.

    The outputs (and so the cost) include the bump-stop forces at the step start (they act
    like actuator forces on the body accelerations); the next state is
    :meth:`PiecewiseVehicle.step` of each car ``b`` on ``roads[b]`` from step ``steps[b]``.
    The flags are the linear step's: some ``|s_i| > r``, some tyre unloaded beyond its
    static load (in the air), at the step start.
    """
    res = vehicle_step(model, x, u, d, r, p, rattle_space)
    y, cost = res.outputs, res.cost
    if piecewise.bump_stiffness is not None:
        y = y + piecewise.DF @ piecewise.bump_forces(x)
        cost = stage_cost(model, y, u)
    x_next = np.empty_like(res.x_next)
    for b in range(x.shape[1]):
        x_next[:, b] = piecewise.step(roads[b], x[:, b], u[:, b], int(steps[b]),
                                      res.x_next[:, b], r[:, b], p[:, b])[0]  # fmt: skip
    return StepResult(x_next, y, cost, res.bump_stop, res.tire_liftoff)
