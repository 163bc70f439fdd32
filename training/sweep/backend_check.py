"""Whether a sweep's backend can train each of its (task, algo) trials, checked at plan time.

A ``--backend jax`` trial is one ``train.py --backend jax --seeds ...`` call; the JAX env
and rejax refuse what they cannot train (road scenarios, bump stops, unilateral tyres,
``param_ranges``, ``damper_command="force"``, algorithms other than theirs) when
``train.py`` plans the run, before any training
(:func:`training.run.session.plan_run`, :mod:`training.run.jax_options`,
:func:`gym_suspension.functional.export.check_ported`). The sweep asks the same planning,
with each trial's own arguments, before Ray starts, so that a sweep the backend cannot run
is refused whole instead of failing trial by trial.
"""

from __future__ import annotations

import importlib.util
import tempfile
from pathlib import Path
from typing import Any

from training.protocol.trial_files import TRAIN_SCRIPT, SweepError, SweepSpec


def _train_script() -> Any:
    """train.py as a module (its parser turns a trial's arguments into train.py's options)."""
    spec = importlib.util.spec_from_file_location("_sweep_train_script", TRAIN_SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    import sys

    sys.modules[spec.name] = module  # its dataclass looks its module up while being built
    spec.loader.exec_module(module)
    return module


def check_backend(spec: SweepSpec) -> None:
    """Refuse a sweep whose backend cannot train one of its (task, algo) pairs.

    SB3 trains every task and algorithm of the suite: only a JAX sweep is checked, by
    planning each trial's ``train.py`` call as ``train.py`` itself would.

    Raises
    ------
    SweepError
        Naming the task, the algorithm and what the backend refuses.
    """
    if spec.backend == "sb3":
        return
    from training.run import session

    train = _train_script()
    with tempfile.TemporaryDirectory() as scratch:
        for task in spec.tasks:
            for algo in spec.algos:
                args = spec.train_args(task, algo, spec.trial_seed(spec.seeds[0]))
                options = train.parse_args([*args, "--out", str(Path(scratch) / "runs")])
                try:
                    session.plan_run(options)  # the first seed: the others plan the same
                except (TypeError, ValueError) as e:
                    flag = f"--backend {spec.backend}"
                    raise SweepError(
                        f"{flag}: task {task!r} with --algos {algo} cannot run on it: "
                        f"{str(e).removeprefix(flag + ': ')}"
                    ) from e
