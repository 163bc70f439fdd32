"""Configuration of ``QuarterCar-v0``: the shared options with the quarter car's parameters.

Every keyword argument of ``gym.make("gym_suspension/QuarterCar-v0", ...)`` is a field of
:class:`EnvConfig` (the shared :class:`~gym_suspension.envs.options.SuspensionConfig` with
``params`` a :class:`~gym_suspension.vehicles.quarter_params.QuarterCarParams`); it checks
them once and derives everything an episode needs, the quarter car's
:class:`~gym_suspension.physics.quarter_model.DiscreteModel` among them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np
import numpy.typing as npt

from gym_suspension.envs.options import SuspensionConfig, make_config
from gym_suspension.physics.quarter_model import DiscreteModel
from gym_suspension.vehicles.quarter_params import QuarterCarParams

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class EnvConfig(SuspensionConfig):
    """All options of ``QuarterCar-v0``; defaults reproduce the paper's Section 4.

    See the environment docstring for the meaning and units of each field.
    """

    params: QuarterCarParams = field(default_factory=QuarterCarParams)

    def _check_params(self) -> None:
        if not isinstance(self.params, QuarterCarParams):
            raise TypeError(f"params must be a QuarterCarParams, got {self.params!r}")

    @cached_property
    def model(self) -> DiscreteModel:
        """The discrete model of the nominal parameters."""
        return quarter_model(self)

    @cached_property
    def passive_rms(self) -> FloatArray:
        """Passive car's RMS of ``[x1, x2, x3, x4, body_acc]`` on this road: the obs units."""
        return self.model.passive_rms(self.amplitudes)


def quarter_model(config: SuspensionConfig) -> DiscreteModel:
    """The quarter car's :class:`DiscreteModel` of ``config``'s nominal parameters (a
    ``QuarterCar-v0`` env's model, whose configuration is the family's quarter vehicle)."""
    return DiscreteModel.build(config.params, config.dt, config.cost_weights, config.frequencies)


def make_quarter_config(kwargs: Mapping[str, Any], owner: str = "EnvConfig") -> EnvConfig:
    """An :class:`EnvConfig` of ``kwargs``; unknown keywords worded as Python's own."""
    config = make_config(kwargs, owner, EnvConfig)
    assert isinstance(config, EnvConfig)
    return config
