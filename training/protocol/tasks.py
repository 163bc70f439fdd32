"""The benchmark's task suite, versioned in one place, and the scores of one run.

A task fixes everything a training run is compared on: the env id and its keyword
arguments, the observation mode, the training budget (environment steps, the same for
every algorithm), the fixed test roads of the final comparison, and its references: the
best analytic controller with the same observations (``reference``) and the yardstick
``J*`` (the clairvoyant optimum of each test road).

Scores of a run (from the ``report.json`` of its ``train.py`` run, where the agent, the
passive car, the reference and the clairvoyant optimum are evaluated on the same roads):

- ``optimality_ratio``: the mean over the test roads of ``J / J*`` (1 is optimal);
- ``normalised_score``: ``(J_passive - J) / (J_passive - J*)`` with the mean costs over
  the test roads: 1 at the optimum, 0 for the passive car; it lies in [0, 1] for every
  policy between the two, and is negative for a policy worse than doing nothing (kept
  as it is, not clipped, so that such a run is visible).

Change a task only together with :data:`SUITE_VERSION`: sweeps record the version and the
full definition of every task they ran (``sweep.json``), and refuse to mix versions.
"""

from __future__ import annotations

import copy
import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from gym_suspension import ENV_ID, VEHICLE_ENV_IDS

SUITE_VERSION = "5"
"""Version of :data:`SUITE`; bump it whenever any task of the suite changes (version 5:
version 4's tasks, the state tasks referenced to the state LQG, three scenario tasks and
the semi-active damper under a force demand)."""

QUARTER_CAR = ENV_ID
"""The quarter car's env id."""

HALF_CAR, FULL_CAR, TRACKED = (VEHICLE_ENV_IDS[v] for v in ("half", "full", "tracked"))
"""The vehicle family's env ids (their references come from
:func:`baselines.evaluation.controllers.baseline_controllers`)."""

QUARTER_V1 = VEHICLE_ENV_IDS["quarter"]
"""The quarter car as a vehicle of the family (``QuarterCar-v1``: it takes road scenarios)."""

YARDSTICK = "clairvoyant"
"""The controller whose cost is ``J*``: the exact clairvoyant optimum of each road."""

CONSTRAINED = "constrained"
"""The yardstick of tasks whose force limit binds: ``J*_c``, the constrained clairvoyant
optimum of each road (the report's ``constrained_optimum`` and ``constrained_ratio``)."""

SEMI_ACTIVE = "semi_active_best"
"""The yardstick of semi-active tasks (``actuator="semi_active"``): ``J_sa_best``, the
clairvoyant semi-active best found on each road (the report's ``semi_active_best`` and
``sa_best_ratio``), an **upper** reference of the semi-active optimum (the search is not
convex: an agent may beat it, J/J_sa_best < 1). The active optimum J* beside it is a
**lower** bound (every dissipative force is also an active one); the true semi-active
optimum lies between the two, and the scores report both."""

YARDSTICKS = (YARDSTICK, CONSTRAINED, SEMI_ACTIVE)

PASSIVE = "passive"
"""The controller whose cost is ``J_passive`` (zero force)."""

DEFAULT_TEST_EPISODES = 10
"""Fixed test roads per run: seeds ``EVAL_SEED_BASE`` .. ``+ 9``, as ``train.py``'s default."""


@dataclass(frozen=True)
class Task:
    """One benchmark task: what to train on, for how long, and what to compare with.

    Parameters
    ----------
    name : str
        The task's name in the suite (``quarter-state``, ...).
    env_id : str
        Gymnasium id of the env (``train.py --env-id``): the quarter car or a vehicle of
        the family.
    obs_mode : str
        Observation mode the agent learns from.
    total_timesteps : int
        Training budget in environment steps (``train.py --total-timesteps``) of every
        algorithm not named in ``algo_budgets``.
    reference : str
        The best analytic controller with the same observations: a key of
        :func:`baselines.evaluation.controllers.quarter_controllers` whose obs mode is
        ``obs_mode``.
    env_kwargs : dict
        Env keyword arguments besides ``obs_mode`` (JSON values); empty means the
        defaults (paper grade D, 20 m/s, 400 m roads, 10 ms steps).
    description : str
        One line for the leaderboard.
    test_episodes : int
        Unseen test roads of the final comparison (``--final-episodes``).
    eval_freq, eval_episodes : int
        Validation every ``eval_freq`` steps on ``eval_episodes`` held-out roads
        (``--eval-freq``, ``--eval-episodes``).
    n_envs : int or None
        Parallel cars (``--n-envs``); None keeps the algorithm's preset.
    yardstick : str
        ``"clairvoyant"`` (J*, the default), ``"constrained"`` (J*_c, for tasks whose
        ``max_force`` binds; scores are then J/J*_c and (J_passive - J) /
        (J_passive - J*_c)) or ``"semi_active_best"`` (the labelled references of a
        semi-active task, :data:`SEMI_ACTIVE`: scores J/J_sa_best and
        (J_passive - J) / (J_passive - J_sa_best), with J/J* as the lower bound).
    algo_budgets : dict
        Training steps per algorithm where it differs from ``total_timesteps``. The
        off-policy algorithms (one gradient step per environment step) train about ten
        times fewer steps per second than PPO on the vector env, so their budgets are
        sized to the same wall time (about 10 minutes per run on a 2-core CPU), not to
        the same number of steps; the leaderboard shows both.
    """

    name: str
    env_id: str
    obs_mode: str
    total_timesteps: int
    reference: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    description: str = ""
    test_episodes: int = DEFAULT_TEST_EPISODES
    eval_freq: int = 100_000
    eval_episodes: int = 3
    n_envs: int | None = None
    yardstick: str = YARDSTICK
    algo_budgets: dict[str, int] = field(default_factory=dict)

    def budget(self, algo: str) -> int:
        """Training steps of a run of ``algo`` on this task."""
        return int(self.algo_budgets.get(algo, self.total_timesteps))

    def train_args(
        self,
        algo: str,
        seed: int | list[int],
        *,
        total_timesteps: int | None = None,
        torch_threads: int = 1,
        backend: str = "sb3",
    ) -> list[str]:
        """The ``train.py`` arguments of one run of this task (without ``--out``/``--run-name``).

        Parameters
        ----------
        algo : str
            ``train.py --algo``.
        seed : int or list of int
            ``train.py --seed``; a list is ``--seeds`` (one call of several seeds).
        total_timesteps : int, optional
            Overrides the task's budget.
        torch_threads : int
            ``train.py --torch-threads``.
        backend : str
            ``train.py --backend`` (``sb3``, the default, is not written).

        Returns
        -------
        list of str
        """
        steps = self.budget(algo) if total_timesteps is None else total_timesteps
        seeding = ("--seeds", seeds_text(seed)) if isinstance(seed, list) else ("--seed", str(seed))
        args = [
            *("--env-id", self.env_id, "--algo", algo, "--obs-mode", self.obs_mode),
            *seeding,
            *("--total-timesteps", str(steps), "--torch-threads", str(torch_threads)),
            *("--final-episodes", str(self.test_episodes), "--eval-freq", str(self.eval_freq)),
            *("--eval-episodes", str(self.eval_episodes), "--no-progress"),
        ]
        if self.n_envs is not None:
            args += ["--n-envs", str(self.n_envs)]
        if backend != "sb3":
            args += ["--backend", backend]
        if self.env_kwargs:
            args += ["--env", *(f"{k}={json.dumps(v)}" for k, v in self.env_kwargs.items())]
        return args

    def to_dict(self) -> dict[str, Any]:
        """The task as JSON-ready data (what ``sweep.json`` records)."""
        return copy.deepcopy(asdict(self))

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Task:
        """The inverse of :meth:`to_dict`."""
        return cls(**copy.deepcopy(dict(data)))


def seeds_text(seeds: list[int]) -> str:
    """``train.py --seeds`` of ``seeds``: ``0-4`` when they are consecutive, else ``0,3,7``."""
    if seeds == list(range(seeds[0], seeds[0] + len(seeds))):
        return f"{seeds[0]}-{seeds[-1]}"
    return ",".join(map(str, seeds))


OFF_POLICY_STEPS = 300_000
"""SAC's and TD3's budget in every task of the suite (about PPO's wall time)."""


def _off_policy_budgets() -> dict[str, int]:
    """A task's ``algo_budgets``: SAC and TD3 at :data:`OFF_POLICY_STEPS` (a fresh dict)."""
    return {"sac": OFF_POLICY_STEPS, "td3": OFF_POLICY_STEPS}


SUITE: dict[str, Task] = {
    task.name: task
    for task in (
        Task(
            name="quarter-state",
            env_id=QUARTER_CAR,
            obs_mode="state",
            total_timesteps=1_000_000,
            reference="state_lqg",
            description="quarter car, full state x (state LQG: the road estimated from the state)",
            algo_budgets=_off_policy_budgets(),
        ),
        Task(
            name="quarter-preview",
            env_id=QUARTER_CAR,
            obs_mode="preview",
            total_timesteps=1_500_000,
            reference="preview_lq",
            description="quarter car, state + 1 s of road preview (discrete LQ preview)",
            algo_budgets=_off_policy_budgets(),
        ),
        Task(
            name="quarter-sensors",
            env_id=QUARTER_CAR,
            obs_mode="sensors",
            total_timesteps=1_500_000,
            reference="sensor_lqg",
            description="quarter car, body acceleration + suspension deflection (sensor LQG)",
            algo_budgets=_off_policy_budgets(),
        ),
        Task(
            name="quarter-preview-f150",
            env_id=QUARTER_CAR,
            obs_mode="preview",
            total_timesteps=5_000_000,
            reference="mpc_preview",
            env_kwargs={"max_force": 150.0},
            yardstick=CONSTRAINED,
            description="quarter car limited to 150 N, state + 1 s of road preview (MPC "
            "with the preview; yardstick J*_c)",
            algo_budgets=_off_policy_budgets(),
        ),
        Task(
            name="quarter-semi-active",
            env_id=QUARTER_CAR,
            obs_mode="state",
            total_timesteps=1_000_000,
            reference="clipped_lqr",
            env_kwargs={"actuator": "semi_active"},
            yardstick=SEMI_ACTIVE,
            description="quarter car with a semi-active damper (c in [300, 5000] N s/m) in "
            "place of its passive one, state (clipped LQR; yardstick: the clairvoyant "
            "semi-active best found, an upper reference; J* beside it, the lower bound)",
            algo_budgets=_off_policy_budgets(),
        ),
        # Version 5: the same damper commanded by a force demand (damper_command="force",
        # QuarterCar-v1; docs/semi_active.md): action 0 is the passive damper, and a policy
        # linear in the state is a linear force law, which the damper's clip makes switch.
        Task(
            name="quarter-semi-active-force",
            env_id=QUARTER_V1,
            obs_mode="state",
            total_timesteps=1_000_000,
            reference="clipped_lqr",
            env_kwargs={"actuator": "semi_active", "damper_command": "force"},
            yardstick=SEMI_ACTIVE,
            description="quarter car with a semi-active damper (c in [300, 5000] N s/m) "
            "commanded by a force demand over the passive damper's, state (clipped LQR; "
            "yardstick: the clairvoyant semi-active best found, J* beside it)",
            algo_budgets=_off_policy_budgets(),
        ),
        # The vehicle family: budgets of the ppo-VEHICLE-state presets (about 12 minutes of
        # PPO each on a 2-core CPU); SAC and TD3 at the quarter car's wall time.
        Task(
            name="half-state",
            env_id=HALF_CAR,
            obs_mode="state",
            total_timesteps=5_000_000,
            reference="state_lqg",
            description="half car (heave, pitch, 2 wheels), state + road under the wheels "
            "(state LQG)",
            algo_budgets=_off_policy_budgets(),
        ),
        Task(
            name="full-state",
            env_id=FULL_CAR,
            obs_mode="state",
            total_timesteps=4_000_000,
            reference="state_lqg",
            description="full car (7 DOF, 2 tracks), state + road under the wheels (state LQG)",
            algo_budgets=_off_policy_budgets(),
        ),
        Task(
            name="tracked-state",
            env_id=TRACKED,
            obs_mode="state",
            total_timesteps=4_000_000,
            reference="state_lqg",
            description="tracked vehicle (hull heave, pitch, 6 stations), state + road "
            "under the road wheels (state LQG)",
            algo_budgets=_off_policy_budgets(),
        ),
        # Version 5: road scenarios (baselines.evaluation.scenario_tasks.SCENARIOS, the same
        # env kwargs): the event alone, so every test road is the same road and one test
        # episode scores a run.
        Task(
            name="quarter-speed-bump",
            env_id=QUARTER_V1,
            obs_mode="state",
            total_timesteps=1_000_000,
            reference="state_lqg",
            env_kwargs={"road": "speed_bump(at=10)", "speed": 10.0, "road_length": 150.0},
            description="quarter car over a 75 mm, 3.7 m speed bump at 10 m/s, state (state LQG)",
            test_episodes=1,
            eval_episodes=1,
            algo_budgets=_off_policy_budgets(),
        ),
        Task(
            name="half-speed-bump",
            env_id=HALF_CAR,
            obs_mode="state",
            total_timesteps=2_000_000,
            reference="lqr_x",
            env_kwargs={"road": "speed_bump(at=10)", "speed": 10.0, "road_length": 150.0},
            description="half car over a 75 mm, 3.7 m speed bump at 10 m/s, state + road "
            "under the wheels (discrete LQR on the vehicle's state alone)",
            test_episodes=1,
            eval_episodes=1,
            algo_budgets=_off_policy_budgets(),
        ),
        Task(
            name="full-pothole",
            env_id=FULL_CAR,
            obs_mode="state",
            total_timesteps=2_000_000,
            reference="mpc_state",
            env_kwargs={
                "road": "pothole(depth=0.05,length=0.6,at=10)",
                "speed": 10.0,
                "road_length": 150.0,
            },
            yardstick=CONSTRAINED,
            description="full car through a 50 mm deep, 0.6 m long pothole under both tracks "
            "at 10 m/s, state + road under the wheels (MPC on the state within the 2000 N; "
            "yardstick J*_c: J* needs more than the actuators' force)",
            test_episodes=1,
            eval_episodes=1,
            algo_budgets=_off_policy_budgets(),
        ),
    )
}
"""The task suite, version :data:`SUITE_VERSION`. ``total_timesteps`` are the PPO presets'
budgets; SAC and TD3 get 300 k steps (about the same wall time)."""


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    return value


def reference_controllers(
    env_id: str, env_kwargs: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The analytic controllers a run on ``env_id`` with ``env_kwargs`` is compared with, by
    name (with semi-active dampers: the semi-active laws and references)."""
    from baselines.evaluation import controllers

    if controllers.is_semi_active(env_kwargs):
        return controllers.semi_active_evaluation_controllers()
    if env_id == QUARTER_CAR:
        return {**controllers.quarter_controllers(), **controllers.quarter_limited_controllers()}
    return {**controllers.baseline_controllers(), **controllers.limited_controllers()}


def check_task(task: Task) -> Task:
    """Check a task's structure: env id, obs mode, reference, budget, roads.

    The env keyword arguments are checked by ``train.py`` itself, before it trains (a
    task with a bad one gives failed trials with ``train.py``'s error message).

    Parameters
    ----------
    task : Task

    Returns
    -------
    Task
        ``task``, unchanged.

    Raises
    ------
    ValueError
        Naming the task, the field, the value and what is allowed.
    """
    where = f"task {task.name!r}:"
    _check_env_and_reference(task, where)
    for name in ("total_timesteps", "test_episodes", "eval_episodes"):
        _positive_int(f"{where} {name}", getattr(task, name))
    if task.n_envs is not None:
        _positive_int(f"{where} n_envs", task.n_envs)
    _check_yardstick(task, where)
    for algo, steps in task.algo_budgets.items():
        _positive_int(f"{where} algo_budgets[{algo!r}]", steps)
    freq = task.eval_freq
    if isinstance(freq, bool) or not isinstance(freq, int) or freq < 0:
        raise ValueError(f"{where} eval_freq must be an integer >= 0, got {task.eval_freq!r}")
    json.dumps(task.env_kwargs)  # JSON values only: they travel on train.py's command line
    return task


def _check_env_and_reference(task: Task, where: str) -> None:
    """Refuse an env id or obs mode train.py cannot train, or a reference of another obs mode."""
    from training.run.presets import TRAINABLE_ENV_IDS, TRAINABLE_OBS_MODES

    if task.env_id not in TRAINABLE_ENV_IDS:
        raise ValueError(
            f"{where} env_id must be one of {TRAINABLE_ENV_IDS} (envs with analytic "
            f"references and J*), got {task.env_id!r}"
        )
    if task.obs_mode not in TRAINABLE_OBS_MODES:
        raise ValueError(
            f"{where} obs_mode must be one of {TRAINABLE_OBS_MODES}, got {task.obs_mode!r}"
        )
    if "obs_mode" in task.env_kwargs:
        raise ValueError(f"{where} give the observation mode as obs_mode, not in env_kwargs")
    controllers = reference_controllers(task.env_id, task.env_kwargs)
    same_obs = sorted(n for n, c in controllers.items() if c.obs_mode == task.obs_mode)
    if task.reference not in same_obs:
        raise ValueError(
            f"{where} reference must be an analytic controller with obs mode "
            f"{task.obs_mode!r}, one of {same_obs}; got {task.reference!r}"
        )


def _check_yardstick(task: Task, where: str) -> None:
    """Refuse an unknown yardstick, and one that does not fit the actuator (semi-active)."""
    if task.yardstick not in YARDSTICKS:
        raise ValueError(f"{where} yardstick must be one of {YARDSTICKS}, got {task.yardstick!r}")
    semi = task.env_kwargs.get("actuator") == "semi_active"
    if semi != (task.yardstick == SEMI_ACTIVE):
        raise ValueError(
            f"{where} yardstick {SEMI_ACTIVE!r} goes with env_kwargs actuator='semi_active' "
            f"and only with it (a semi-active report has no clairvoyant force plan); got "
            f"yardstick {task.yardstick!r} with actuator {task.env_kwargs.get('actuator')!r}"
        )


def select_tasks(names: Iterable[str] | None, suite: Mapping[str, Task] = SUITE) -> list[Task]:
    """The named tasks of ``suite`` in the order given (all of them for None), checked.

    Raises
    ------
    ValueError
        For an unknown name (listing the suite's tasks) or an empty selection.
    """
    if names is None:
        names = list(suite)
    names = list(dict.fromkeys(names))
    if not names:
        raise ValueError(f"--tasks: give at least one task; the suite has: {', '.join(suite)}")
    unknown = [n for n in names if n not in suite]
    if unknown:
        raise ValueError(
            f"--tasks: unknown task{'s' if len(unknown) > 1 else ''} "
            f"{', '.join(map(repr, unknown))}; the suite (version {SUITE_VERSION}) has: "
            f"{', '.join(suite)}"
        )
    return [check_task(suite[n]) for n in names]


def run_scores(report: Mapping[str, Any], task: Task) -> dict[str, Any]:
    """The scores of one run from its ``report.json`` document.

    Parameters
    ----------
    report : dict
        A ``train.py`` report: ``controllers`` holds ``agent``, :data:`PASSIVE`,
        :data:`YARDSTICK` and ``task.reference`` on the same test roads.
    task : Task
        The task the run belongs to.

    Returns
    -------
    dict
        ``optimality_ratio`` (mean J/J* over the test roads, J/J*_c for a task with the
        constrained yardstick, J/J_sa_best for a semi-active one, which also gets
        ``lower_bound``: the agent's and the reference's J/J*), ``normalised_score``, the
        agent's, passive car's and yardstick's mean costs, and ``reference``: the
        reference controller's name, J/J* and normalised score on the same roads.
    """
    controllers = report["controllers"]
    ratio_key = _ratio_key(report, task)

    def cost(name: str) -> float:
        return float(controllers[name]["mean_cost"]["mean"])

    def ratio(name: str) -> float:
        return float(controllers[name][ratio_key]["mean"])

    j_passive = cost(PASSIVE)
    if task.yardstick == CONSTRAINED:
        j_star = float(np.mean(list(report["constrained_optimum"]["mean_cost"].values())))
    else:
        j_star = cost(SEMI_ACTIVE if task.yardstick == SEMI_ACTIVE else YARDSTICK)

    def normalised(j: float) -> float:
        gap = j_passive - j_star
        return (j_passive - j) / gap if gap > 0 else math.nan

    agent = cost("agent")
    scores: dict[str, Any] = {}
    if task.yardstick == SEMI_ACTIVE:
        scores["lower_bound"] = _lower_bound(controllers, task)
    return {
        **scores,
        "optimality_ratio": ratio("agent"),
        "normalised_score": normalised(agent),
        "mean_cost": agent,
        "passive_cost": j_passive,
        "yardstick": task.yardstick,
        "yardstick_cost": j_star,
        "reference": {
            "name": task.reference,
            "optimality_ratio": ratio(task.reference),
            "normalised_score": normalised(cost(task.reference)),
            "mean_cost": cost(task.reference),
        },
        "test_roads": list(report.get("config", {}).get("road_seeds", [])),
    }


def _ratio_key(report: Mapping[str, Any], task: Task) -> str:
    """The report's ratio that scores ``task`` (J/J*, J/J*_c or J/J_sa_best), after checking
    that the report holds everything the task's yardstick needs."""
    controllers = report["controllers"]
    semi = task.yardstick == SEMI_ACTIVE
    needed = ("agent", PASSIVE, SEMI_ACTIVE if semi else YARDSTICK, task.reference)
    missing = [n for n in needed if n not in controllers]
    if missing:
        raise ValueError(f"report.json has no controller(s) {missing} (not a train.py report?)")
    if semi and "sa_best_ratio" not in controllers["agent"]:
        raise ValueError(
            f"task {task.name!r} is scored against the semi-active best found, but "
            "report.json has no sa_best_ratio (was it a semi-active run with references?)"
        )
    if task.yardstick == CONSTRAINED and (
        "constrained_optimum" not in report or "constrained_ratio" not in controllers["agent"]
    ):
        raise ValueError(
            f"task {task.name!r} is scored against J*_c, but report.json has no "
            "constrained optimum (does max_force bind in its env kwargs?)"
        )
    if semi:
        return "sa_best_ratio"
    return "constrained_ratio" if task.yardstick == CONSTRAINED else "optimality_ratio"


def _lower_bound(controllers: Mapping[str, Any], task: Task) -> dict[str, Any]:
    """A semi-active task's lower bound beside its upper reference: the agent's and the
    reference's J over the active optimum (J*_c where the report has it, else J*)."""
    bound = "constrained_ratio" if "constrained_ratio" in controllers["agent"] else None
    bound = bound or "optimality_ratio"
    return {
        "name": "J*_c" if bound == "constrained_ratio" else "J*",
        "optimality_ratio": float(controllers["agent"][bound]["mean"]),
        "reference_ratio": float(controllers[task.reference][bound]["mean"]),
    }
