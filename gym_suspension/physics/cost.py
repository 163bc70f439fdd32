"""Weights of every vehicle's stage cost, one per output kind, checked once."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from gym_suspension.validation import real_number

FloatArray = npt.NDArray[np.float64]


WEIGHT_LIMIT = 1e6
"""Largest cost weight taken (in its SI unit): a deflection weighed in mm^-2 is 1e6 m^-2.
With x0 and max_force <= 1e7 and bump stops <= 1e8 N/m, the outputs' squares sum to less
than ~1e27 (the full car with every state at 1e7 pressing its stops), so a stage cost stays
below ~1e33, and a reward (``reward_scale`` <= 1e4) below ~1e37: finite in float32 too."""


@dataclass(frozen=True)
class CostWeights:
    """Weights of the stage cost ``c = y_c' W y_c + r u^2`` with ``W = diag(body_acc, susp, tyre)``.

    Units: ``body_acc`` in (m/s^2)^-2, ``susp_defl`` and ``tire_defl`` in m^-2, ``force``
    in N^-2 (per actuator), ``pitch_acc`` and ``roll_acc`` (the half, full and tracked
    vehicles' body angular accelerations) in (rad/s^2)^-2. Every output of a vehicle takes
    the weight of its kind. All must be finite, >= 0 and <= :data:`WEIGHT_LIMIT` (1e6),
    and ``force`` > 0 (the LQ problem needs R > 0).

    The defaults are the quarter car's, ``W = I`` in SI units and ``r = 1e-6``: body
    acceleration dominates. On the quarter car's default road the optimal controller and
    the LQR then improve all three outputs over the passive car (the docs' environments
    page, "Reward and cost"). They are also the weights of ``HalfCar-v0``, ``FullCar-v0``
    and ``TrackedVehicle-v0``, where the deflections are ~1e-4 of the passive cost and
    the half and full car's optimum and LQR raise some deflections over passive. Their
    v1 ids default to :data:`VEHICLE_COST_WEIGHTS` instead (each output normalised by its
    passive RMS), under which both improve every output.
    """

    body_acc: float = 1.0
    susp_defl: float = 1.0
    tire_defl: float = 1.0
    force: float = 1.0e-6
    pitch_acc: float = 1.0
    roll_acc: float = 1.0

    def __post_init__(self) -> None:
        for name in ("body_acc", "susp_defl", "tire_defl", "force", "pitch_acc", "roll_acc"):
            label = f"cost weight {name!r}"
            value = real_number(label, getattr(self, name), low=0.0, strict=name == "force")
            if value > WEIGHT_LIMIT:
                raise ValueError(
                    f"{label} must be <= 1e6 (the bound keeps the cost finite), got "
                    f"{getattr(self, name)!r}"
                )
            object.__setattr__(self, name, value)

    def of_kind(self, kind: str) -> float:
        """The weight of an output of ``kind`` (``pitch_acc``/``roll_acc`` in (rad/s^2)^-2)."""
        if kind == "force" or not hasattr(self, kind):
            raise ValueError(f"no output weight of kind {kind!r}")
        return float(getattr(self, kind))

    @property
    def output_weights(self) -> FloatArray:
        """Diagonal of ``W`` in the order of ``OUTPUT_NAMES``."""
        return np.array([self.body_acc, self.susp_defl, self.tire_defl])


VEHICLE_COST_WEIGHTS: dict[str, CostWeights] = {
    "half": CostWeights(body_acc=1.8, pitch_acc=1.2, susp_defl=2.6e4, tire_defl=3.3e5,
                        force=2.5e-7),
    "full": CostWeights(body_acc=3.6, pitch_acc=2.4, roll_acc=1.0, susp_defl=3.1e4,
                        tire_defl=3.9e5, force=2.5e-7),
    "tracked": CostWeights(body_acc=3.1, pitch_acc=89.0, susp_defl=5.1e3, tire_defl=2.2e4,
                           force=2.5e-7),
}  # fmt: skip
"""The default weights of ``HalfCar-v1``, ``FullCar-v1`` and ``TrackedVehicle-v1``.

The rule (Bryson's rule, each output's scale its passive RMS): each output kind weighs
``1 / mean(RMS_i^2)`` over its outputs i, the passive vehicle's stationary RMS on the
default road (paper grade D at 20 m/s), and the force ``1 / max_force^2`` (2000 N), each
rounded to 2 significant figures; :func:`gym_suspension.envs.cost_rule.passive_rms_weights`
recomputes them. Every output at its passive RMS costs about 1 per step (the
passive cost is about the number of outputs), as does a force at the default limit. On the
default road the optimum and the LQR improve every output over the passive vehicle (tested).
A kind the vehicle lacks (the half car's and tracked vehicle's roll) keeps its
:class:`CostWeights` default, which weighs nothing."""
