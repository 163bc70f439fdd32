"""Exact per-step road inputs of a vehicle on a road scenario (bumps, kerbs, measured profiles).

A :class:`~gym_suspension.road.scenarios.Scenario` is a sum of pieces, each zero outside its
interval and ``c0 + c1 u + Re(C e^{i k u})`` inside (``u`` the distance into the piece).
Contact ``c`` reaches distance ``s`` at ``t = (s + offset_c) / speed``, so in time a piece
is ``r(t) = r1 + rdot (t - t1) + Re(C1 e^{i w (t - t1)})`` with ``w = k speed``, and the
step's input ``d_k = int_0^dt e^{A (dt - s)} (E_c p(t_k + s) + Eh_c r(t_k + s)) ds`` splits
into the part of the step the piece covers, ``[s1, s2]``, moved to the step's end:

    d_k += e^{A (dt - s2)} [Phi1(tau) (E_c rdot + Eh_c r1) + Phi2(tau) Eh_c rdot
                            + Re(G_w(tau) (i w E_c + Eh_c) C1)],      tau = s2 - s1,

``Phi1 = int_0^tau e^{A u} du``, ``Phi2 = int_0^tau e^{A u} (tau - u) du`` (Van Loan's block
exponential of ``[[A, I, 0], [0, 0, I], [0, 0, 0]]``) and ``G_w = int_0^tau e^{A (tau - u)}
e^{i w u} du`` (that of ``[[A, I], [0, i w I]]``). A jump of the road by ``dz`` at ``s_j``
(a kerb, a piece's edge) is an impulse of the road velocity: ``e^{A (dt - s_j)} E_c dz``.
Heights and velocities at the step starts are the limits from before (the state ``x_k``
is the state before any jump at ``t_k``). Everything is linear in the road, so a
scenario's inputs add to the harmonic road's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt
import scipy.linalg

from gym_suspension.physics.discrete import VehicleInputs, VehicleModel, vehicle_inputs
from gym_suspension.road.scenarios import Piece, Scenario

FloatArray = npt.NDArray[np.float64]


def linear_blocks(A: FloatArray, tau: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(e^{A tau}, Phi1(tau), Phi2(tau))`` from one block exponential."""
    n = A.shape[0]
    M = np.zeros((3 * n, 3 * n))
    M[:n, :n] = A
    M[:n, n : 2 * n] = np.eye(n)
    M[n : 2 * n, 2 * n :] = np.eye(n)
    F = scipy.linalg.expm(M * tau)
    return F[:n, :n], F[:n, n : 2 * n], F[:n, 2 * n :]


def harmonic_block(A: FloatArray, w: float, tau: float) -> npt.NDArray[np.complex128]:
    """``G_w(tau) = int_0^tau e^{A (tau - u)} e^{i w u} du`` from one block exponential."""
    n = A.shape[0]
    M = np.zeros((2 * n, 2 * n), dtype=complex)
    M[:n, :n] = A
    M[:n, n:] = np.eye(n)
    M[n:, n:] = 1j * w * np.eye(n)
    return scipy.linalg.expm(M * tau)[:n, n:]


class _StepIntegrals:
    """The whole-step blocks (``tau = dt``) and, cached, those of partial steps."""

    def __init__(self, model: VehicleModel) -> None:
        self.A = model.vehicle.A
        self.dt = model.dt
        _, self.phi1, self.phi2 = linear_blocks(self.A, self.dt)
        self._harmonic: dict[float, npt.NDArray[np.complex128]] = {}

    def whole_harmonic(self, w: float) -> npt.NDArray[np.complex128]:
        if w not in self._harmonic:
            self._harmonic[w] = harmonic_block(self.A, w, self.dt)
        return self._harmonic[w]

    def to_step_end(self, s2: float) -> FloatArray:
        """``e^{A (dt - s2)}``."""
        return scipy.linalg.expm(self.A * (self.dt - s2))


def _piece_in_time(piece: Piece, speed: float, offset: float) -> tuple[float, float]:
    """When contact (``offset`` m behind the front) enters and leaves the piece (s)."""
    return (piece.start + offset) / speed, (piece.end + offset) / speed


def _segment(piece: Piece, u1: FloatArray, speed: float, Ec: FloatArray, Ehc: FloatArray,
             blocks: tuple[FloatArray, FloatArray, npt.NDArray[np.complex128] | None],
             ) -> FloatArray:  # fmt: skip
    """(len(u1), n) the integral over segments of length tau that start ``u1`` m into the
    piece, at the segment's end (``blocks`` = Phi1, Phi2, G_w of that tau)."""
    phi1, phi2, g = blocks
    r1 = piece.c0 + piece.c1 * u1
    rdot = piece.c1 * speed
    out = np.outer(r1, phi1 @ Ehc) + (phi1 @ Ec * rdot + phi2 @ Ehc * rdot)[None, :]
    if g is not None and (piece.a or piece.b):
        w = piece.k * speed
        c1 = (piece.a - 1j * piece.b) * np.exp(1j * piece.k * u1)
        out = out + np.real(np.outer(c1, g @ (1j * w * Ec + Ehc)))
    return out


def _add_piece(d: FloatArray, piece: Piece, model: VehicleModel, c: int,
               integrals: _StepIntegrals) -> None:  # fmt: skip
    """Add one piece's inputs through contact ``c`` to ``d`` (T, n)."""
    v, dt, T = model.speed, model.dt, d.shape[0]
    Ec, Ehc = model.vehicle.E[:, c], model.vehicle.Eh[:, c]
    t_s, t_e = _piece_in_time(piece, v, float(model.vehicle.offsets[c]))
    k_first = max(0, math.floor(t_s / dt))
    k_end = T if t_e == math.inf else min(T, math.ceil(t_e / dt))
    if k_first >= k_end:
        _add_jumps(d, piece, t_s, t_e, Ec, integrals)
        return
    steps = np.arange(k_first, k_end)
    t0 = steps * dt
    lo = np.maximum(t0, t_s)
    hi = np.minimum(t0 + dt, t_e)
    keep = hi > lo
    steps, lo, hi = steps[keep], lo[keep], hi[keep]
    whole = np.isclose(hi - lo, dt, rtol=0.0, atol=1e-12 * dt)
    g_whole = integrals.whole_harmonic(piece.k * v) if (piece.a or piece.b) else None
    u1 = (lo - t_s) * v
    if np.any(whole):
        d[steps[whole]] += _segment(piece, u1[whole], v, Ec, Ehc,
                                    (integrals.phi1, integrals.phi2, g_whole))  # fmt: skip
    for i in np.flatnonzero(~whole):
        tau = float(hi[i] - lo[i])
        _, phi1, phi2 = linear_blocks(integrals.A, tau)
        g = harmonic_block(integrals.A, piece.k * v, tau) if (piece.a or piece.b) else None
        seg = _segment(piece, u1[i : i + 1], v, Ec, Ehc, (phi1, phi2, g))[0]
        d[steps[i]] += integrals.to_step_end(float(hi[i] - steps[i] * dt)) @ seg
    _add_jumps(d, piece, t_s, t_e, Ec, integrals)


def _add_jumps(d: FloatArray, piece: Piece, t_s: float, t_e: float, Ec: FloatArray,
               integrals: _StepIntegrals) -> None:  # fmt: skip
    """The road's jumps at the piece's entry (+z(start)) and exit (-z(end)) as impulses."""
    dt, T = integrals.dt, d.shape[0]
    for t_j, dz in ((t_s, piece.start_value), (t_e, -piece.end_value)):
        if dz == 0.0 or not 0.0 <= t_j < T * dt:
            continue
        k = min(int(t_j // dt), T - 1)
        d[k] += integrals.to_step_end(t_j - k * dt) @ (Ec * dz)


def scenario_inputs(model: VehicleModel, tracks: Sequence[Scenario], n_steps: int,
                    preview_offsets: npt.ArrayLike | None = None) -> VehicleInputs:  # fmt: skip
    """The per-step sequences of a vehicle driving ``tracks`` (one scenario per track).

    ``height``, ``velocity`` (T, q) under each contact at the step starts (limits from
    before), ``disturbance`` (T, n) the exact ``d_k``, ``preview`` (T, P, n_tracks) each
    track's height ``preview_offsets`` s ahead of the front contact (None without them).
    """
    v = model.vehicle
    if len(tracks) != v.n_tracks:
        raise ValueError(f"the {v.name} vehicle has {v.n_tracks} track(s), got {len(tracks)}")
    T, q = int(n_steps), v.n_contacts
    t = np.arange(T) * model.dt
    height, velocity = np.zeros((T, q)), np.zeros((T, q))
    d = np.zeros((T, v.n_states))
    integrals = _StepIntegrals(model)
    for c in range(q):
        road = tracks[int(v.tracks[c])]
        s = model.speed * t - float(v.offsets[c])
        height[:, c] = road.height(s, left=True)
        velocity[:, c] = model.speed * road.slope(s, left=True)
        for piece in road.pieces:
            _add_piece(d, piece, model, c, integrals)
    preview = None
    if preview_offsets is not None and np.size(preview_offsets):
        ahead = model.speed * (t[:, None] + np.asarray(preview_offsets, dtype=float)[None, :])
        preview = np.stack([road.height(ahead, left=True) for road in tracks], axis=2)
    return VehicleInputs(height=height, velocity=velocity, disturbance=d, preview=preview)


def road_inputs(model: VehicleModel, amplitudes: FloatArray, phases: FloatArray, n_steps: int,
                preview_offsets: npt.ArrayLike | None, tracks: Sequence[Scenario] | None,
                random_road: bool = True) -> VehicleInputs:  # fmt: skip
    """An episode's sequences: the random road of ``phases`` (if ``random_road``) plus the
    scenario ``tracks`` (if any), added term by term."""
    harmonic = vehicle_inputs(model, amplitudes if random_road else np.zeros_like(amplitudes),
                              phases, n_steps, preview_offsets)  # fmt: skip
    if tracks is None:
        return harmonic
    extra = scenario_inputs(model, tracks, n_steps, preview_offsets)
    preview = None if harmonic.preview is None else harmonic.preview + extra.preview
    return VehicleInputs(height=harmonic.height + extra.height,
                         velocity=harmonic.velocity + extra.velocity,
                         disturbance=harmonic.disturbance + extra.disturbance,
                         preview=preview)  # fmt: skip
