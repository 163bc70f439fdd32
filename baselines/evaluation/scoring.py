"""Score any policy on any env id against the baselines and the exact optima of its roads.

    from baselines import score

    result = score(my_policy, "gym_suspension/HalfCar-v0", {"road_length": 40.0}, episodes=2)
    print(result.markdown())               # the table python -m baselines.evaluate prints
    result.row("policy")["optimality_ratio"]  # J/J* of the policy, mean over the roads

The evaluation is the command line's (:func:`baselines.evaluation.quarter.run_evaluation`
for the quarter car, :func:`baselines.evaluation.vehicles.run_evaluation` for the others
and for the quarter car with family-only options such as semi-active dampers): the policy
drives the
same seeded test roads as every baseline, and gets the same columns (J, J/J*; J/J*_c where
``max_force`` binds; J/J_sa_best beside J/J* for semi-active dampers).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from baselines.evaluation.common import (
    EVAL_SEED_BASE,
    ControllerSpec,
    env_id_vehicle,
    public,
    resolve_params,
)
from baselines.evaluation.controllers import (
    available_controllers,
    default_controllers,
    uses_family_evaluation,
)
from baselines.evaluation.report import markdown_table, quarter_markdown_table
from baselines.evaluation.user_policy import policy_controller
from gym_suspension import ENV_ID


@dataclass(frozen=True)
class Score:
    """The result of :func:`score`: every controller's metrics on the same roads.

    ``document`` is the evaluation's metrics document (what ``metrics.json`` holds:
    ``config``, ``controllers`` {name: {metric: {mean, std, min, max}}}, the optima);
    ``policy`` the name of the scored policy's row.
    """

    env_id: str
    policy: str
    document: dict[str, Any] = field(repr=False)
    family: bool = field(repr=False, default=False)

    @property
    def controllers(self) -> dict[str, dict[str, dict[str, float]]]:
        """Every row: ``{name: {metric: {"mean", "std", "min", "max"}}}`` over the roads."""
        return self.document["controllers"]

    @property
    def road_seeds(self) -> list[int]:
        return list(self.document["config"]["road_seeds"])

    def row(self, name: str | None = None) -> dict[str, float]:
        """The mean over the roads of every metric of ``name`` (default: the policy)."""
        name = self.policy if name is None else name
        if name not in self.controllers:
            raise KeyError(f"no row {name!r}; rows: {sorted(self.controllers)}")
        return {metric: stats["mean"] for metric, stats in self.controllers[name].items()}

    def table(self) -> dict[str, dict[str, float]]:
        """:meth:`row` of every controller, by name."""
        return {name: self.row(name) for name in self.controllers}

    def markdown(self) -> str:
        """The Markdown table the command line prints for this evaluation."""
        table = markdown_table if self.family else quarter_markdown_table
        return table(self.document)

    def __str__(self) -> str:
        return self.markdown()


def score(
    policy: Any,
    env_id: str = ENV_ID,
    env_kwargs: Mapping[str, Any] | None = None,
    *,
    episodes: int = 10,
    road_seeds: Sequence[int] | None = None,
    baselines: Sequence[str] | None = None,
    obs_mode: str | None = None,
    name: str = "policy",
    progress: bool = False,
) -> Score:
    """Evaluate ``policy`` and the baselines of ``env_id`` on the same test roads.

    Parameters
    ----------
    policy
        An object with SB3's ``predict(obs, state=None, episode_start=None,
        deterministic=True) -> (action, state)``, a function from one observation to one
        action (a number or one value per actuator, in [-1, 1]), or a zero-argument
        factory returning one (:func:`baselines.evaluation.user_policy.resolve_policy`).
    env_id
        Any registered id: ``gym_suspension/QuarterCar-v0``, ``QuarterCar-v1``,
        ``HalfCar-v1``, ``FullCar-v1``, ``TrackedVehicle-v1`` and their v0.
    env_kwargs
        The env's keyword arguments; ``params`` may be a dict of the fields to change
        (``{"params": {"ms": 1200}}``) or the vehicle's params object.
    episodes, road_seeds
        The test roads: ``road_seeds`` if given, else ``episodes`` roads from the
        evaluation seeds (those of ``python -m baselines.evaluate``).
    baselines
        Baseline names to run beside the policy (default: every baseline, as the command
        line; ``()`` for none: the ratios still come from the exact optima).
    obs_mode
        The observation mode the policy reads (default: ``env_kwargs["obs_mode"]``, else
        ``"state"``).
    name
        The policy's row name.
    progress
        Show a progress bar.
    """
    env_id_vehicle(env_id)  # a ValueError listing the env ids for any other
    kwargs = resolve_params(env_id, env_kwargs or {})
    env_mode = kwargs.pop("obs_mode", None)  # the baselines choose their own modes
    controllers, limited = _selection(env_id, kwargs, baselines, name)
    controllers[name] = policy_controller(policy, obs_mode or env_mode or "state", name)
    family = uses_family_evaluation(env_id, kwargs)
    options = {"episodes": episodes, "seed_base": EVAL_SEED_BASE, "road_seeds": road_seeds,
               "progress": progress, "limited": limited}  # fmt: skip
    if family:
        from baselines.evaluation import vehicles

        document = vehicles.run_evaluation(env_id, controllers, kwargs, **options)
    else:
        from baselines.evaluation import quarter

        document = quarter.run_evaluation(controllers, kwargs, **options)
    return Score(env_id=env_id, policy=name, document=public(document), family=family)


def _selection(
    env_id: str, env_kwargs: Mapping[str, Any], baselines: Sequence[str] | None, name: str
) -> tuple[dict[str, ControllerSpec], dict[str, ControllerSpec] | None]:
    """``(controllers, limited)`` to evaluate beside the policy: the command line's
    defaults, or exactly the ``baselines`` named (then none joins when max_force binds)."""
    if baselines is None:
        controllers, limited = default_controllers(env_id, env_kwargs)
        chosen: dict[str, ControllerSpec] = dict(controllers)
        joined: dict[str, ControllerSpec] | None = dict(limited)
    else:
        if isinstance(baselines, str):
            raise TypeError(f"baselines must be a sequence of names, got the str {baselines!r}")
        available = available_controllers(env_id, env_kwargs)
        unknown = sorted(set(baselines) - set(available))
        if unknown:
            raise ValueError(
                f"baselines: unknown name(s) {unknown} for {env_id}; choose from "
                f"{sorted(available)}"
            )
        chosen, joined = {n: available[n] for n in baselines}, None
    if name in chosen or name in (joined or {}):
        raise ValueError(f"name {name!r} is a baseline's row name; choose another")
    return chosen, joined


__all__ = ["Score", "score"]
