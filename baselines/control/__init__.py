"""The discrete control laws of every vehicle from one code (MIMO, delayed contacts).

One module per law, every public name importable from here:

    exosystem.py         the road exosystem of all tracks (VehicleExosystem)
    lqr.py               the discrete LQR, and with the road held at the contact heights
    clairvoyant.py       the clairvoyant optimum J* of an episode
    full_information.py  the stationary discrete full-information law; Theorem 1
    preview.py           LQ preview (wheelbase preview)
    frequency.py         exact frequency-domain analysis of linear laws
    dynamic.py           the same for laws with a state of their own (estimator laws)
    skyhook.py           skyhook with one damping from the exact stationary cost
    common.py            the array and feedforward types, the model check

Everything here works on a :class:`~gym_suspension.physics.discrete.VehicleModel`, the
exact discrete model ``x_{k+1} = Ad x_k + Bd u_k + d_k`` of a
:class:`~gym_suspension.vehicles.description.LinearVehicle` (n states, m actuators, q road
contacts on ``n_tracks`` tracks), with the stage cost at the start of step k

    c_k = x'Qx + 2x'Nu + u'Ru + 2x'Sxr r_k + 2u'Sur r_k + r_k'Srr r_k,

``r_k`` (q,) the road heights under the contacts (m). The vehicles in absolute coordinates
(half, full, tracked) have ``Sxr != 0``: their tyre deflections ``z_u - r`` are outputs.
The quarter car (deflection coordinates) is the special case ``Sxr = Sur = Srr = 0``; on it
the continuous laws reproduce the paper's Theorem 1 of :mod:`baselines.lq` (tested).

Road exosystem
--------------
Track t's front road is ``sum_j a_j sin(w_j t + theta_tj)``. Its exosystem state is
``xi_tj = a_j sin(w_j t + theta_tj)``, ``dxi_tj = a_j w_j cos(w_j t + theta_tj)``; all
tracks are stacked track-major within each half: ``w = [xi_(t, j) ..., dxi_(t, j) ...]``
with index ``t h + j`` in each half (``M = h n_tracks`` harmonics, ``2M`` entries), so
``Phi = e^{G dt}`` has diagonal quadrants (2 x 2 blocks per harmonic, as the quarter car's).
Contact c rides track t(c) ``tau_c = offset_c / speed`` seconds behind the front:

    r_c(t)  = sum_j xi_(t(c), j)(t - tau_c)
            = sum_j cos(w_j tau_c) xi_j(t) - sin(w_j tau_c) / w_j dxi_j(t)        (H w)
    p_c(t)  = sum_j w_j sin(w_j tau_c) xi_j(t) + cos(w_j tau_c) dxi_j(t)          (Hv w)

and the exact per-step disturbance is ``d_k = Gamma w_k`` with, per harmonic (t, j),
columns ``-w_j Im(g_jt)`` (on ``xi``) and ``Re(g_jt)`` (on ``dxi``), ``g = model.gains``
(the delays are inside ``g``). So the road-height cost terms are terms in ``w``:
``2x'Sxr H w + 2u'Sur H w + w'H'Srr H w``.

Laws
----
- :func:`vehicle_lqr`: discrete LQR on ``(Ad, Bd, Q, R, N)``
  (:func:`baselines.riccati.discrete_lqr`, MIMO).
- :func:`clairvoyant_optimum`: exact finite-horizon minimum ``J*`` with the known
  ``d_k`` and ``r_k`` (backward Riccati recursion with affine terms).
- :func:`discrete_full_information`: the stationary law ``u = -K x - Kw w``.
- :func:`theorem1`: the continuous full-information law of the paper's Theorem 1 with
  decay rate alpha, exact (corrected) or as published, with the multi-contact exosystem.
- :func:`preview_design`: LQ preview from the ``preview`` observation (wheelbase preview:
  per track, heights from behind the rearmost contact to ``preview_distance`` ahead).
- :func:`skyhook_gain`: ``u_i = -c body_velocity_i x``, one ``c`` minimising the exact
  stationary cost.

and the exact frequency-domain analysis of any law that is linear in ``x`` and the road
(:func:`closed_loop_response`, :func:`stationary_cost`, :func:`transmissibility`,
:func:`heave_acc_psd`), and of a law with its own state, a Kalman filter and the law on its
estimate (:mod:`baselines.control.dynamic`: :func:`gauss_markov_cost`).

Elsewhere: the policies of these laws (:mod:`baselines.policies`), the LQG from the
``sensors`` observation (:mod:`baselines.observer`), the force-constrained ``J*_c``
(:func:`baselines.constrained.vehicle_constrained_optimum`) and MPC under the force
limits (:mod:`baselines.mpc`); ``J*`` here is
unconstrained, a lower bound on every clipped policy.
"""

from __future__ import annotations

from baselines.control.clairvoyant import (
    VehicleClairvoyant,
    clairvoyant_optimum,
    stage_costs,
)
from baselines.control.common import ComplexArray, Feedforward, FloatArray
from baselines.control.dynamic import (
    DynamicLaw,
    estimator_law,
    gauss_markov_cost,
)
from baselines.control.exosystem import (
    VehicleExosystem,
    decode_exosystem_features,
    exosystem_state,
    vehicle_exosystem,
)
from baselines.control.frequency import (
    HarmonicResponse,
    closed_loop_response,
    exosystem_feedforward,
    heave_acc_psd,
    preview_feedforward,
    response_cost,
    road_gains,
    stationary_cost,
    stationary_rms,
    transmissibility,
    without_pitch,
)
from baselines.control.full_information import (
    THEOREM1_FORMS,
    VehicleFullInformation,
    VehicleTheorem1,
    discrete_full_information,
    theorem1,
)
from baselines.control.lqr import (
    VehicleRoadLQR,
    height_feedforward,
    riccati_residual,
    road_lqr,
    vehicle_lqr,
)
from baselines.control.preview import (
    VehiclePreview,
    linear_height_step,
    preview_blocks,
    preview_design,
)
from baselines.control.skyhook import (
    skyhook_gain,
)

__all__ = [
    "ComplexArray",
    "DynamicLaw",
    "Feedforward",
    "FloatArray",
    "HarmonicResponse",
    "THEOREM1_FORMS",
    "VehicleClairvoyant",
    "VehicleExosystem",
    "VehicleFullInformation",
    "VehiclePreview",
    "VehicleRoadLQR",
    "VehicleTheorem1",
    "clairvoyant_optimum",
    "closed_loop_response",
    "decode_exosystem_features",
    "discrete_full_information",
    "estimator_law",
    "exosystem_feedforward",
    "exosystem_state",
    "gauss_markov_cost",
    "heave_acc_psd",
    "height_feedforward",
    "linear_height_step",
    "preview_blocks",
    "preview_design",
    "preview_feedforward",
    "response_cost",
    "riccati_residual",
    "road_gains",
    "road_lqr",
    "skyhook_gain",
    "stage_costs",
    "stationary_cost",
    "stationary_rms",
    "theorem1",
    "transmissibility",
    "vehicle_exosystem",
    "vehicle_lqr",
    "without_pitch",
]
