"""Tasks x algorithms x seeds as Ray Tune trials, each an ordinary ``train.py`` run.

The sweep folder's layout is :mod:`training.protocol.trial_files`; each trial is one ``train.py``
run supervised by :mod:`training.sweep.trial_process`; the leaderboard is written by
:func:`training.sweep.leaderboard.write_leaderboard` at the end (and by ``--aggregate``).

A trial runs ``python train.py ... --out trials/NAME --run-name run`` as a subprocess,
so ``trial.json``'s command reproduces any trial alone. Each validation point that
``train.py`` prints is reported to Tune (``timesteps``, ``validation_ratio``); the final
result carries the run's scores from its ``report.json``. With ``backend="jax"`` a trial
is a (task, algo): one ``train.py --backend jax --seeds 0-(N-1)`` call that trains every
seed at once into a run folder per seed (its final result: the seeds' means).

Interrupted sweeps (Ctrl-C, a killed driver, ``stop_after``) resume with the same command:
finished trials are kept, unfinished ones start again from scratch (``train.py`` cannot
resume a run; a JAX trial reruns whole). A failing trial is retried ``max_failures``
times, then kept as ``failed`` with its error; on a resumed sweep it is run again only
with ``retry_failed``.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import statistics
import sys
import threading
import time
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from training.protocol.tasks import SUITE, Task, select_tasks
from training.protocol.trial_files import (
    BACKENDS,
    RUN_NAME,
    SPEC_FILE,
    TRIAL_FILE,
    TRIALS_DIR,
    TUNE_NAME,
    SweepError,
    SweepSpec,
    now,
    read_json,
    read_spec,
    require,
    run_library,
    trial_name,
    write_json,
)
from training.sweep.backend_check import check_backend
from training.sweep.leaderboard import write_leaderboard
from training.sweep.trial_process import execute_train_runs

DEFAULT_SEEDS = 5
DEFAULT_MAX_FAILURES = 1


def _differences(stored: Mapping[str, Any], wanted: Mapping[str, Any]) -> list[str]:
    diffs = []
    for key in wanted:
        if key == "tasks":
            a, b = stored.get("tasks", {}), wanted["tasks"]
            if list(a) != list(b):
                diffs.append(f"tasks {list(a)} here, {list(b)} asked for")
            for name in set(a) & set(b):
                if a[name] != b[name]:
                    changed = sorted(k for k in b[name] if a[name].get(k) != b[name].get(k))
                    diffs.append(f"task {name!r} differs in {changed}")
        elif stored.get(key) != wanted[key]:
            name = "--backend" if key == "backend" else key  # the option, as given
            diffs.append(f"{name} {stored.get(key)!r} here, {wanted[key]!r} asked for")
    return diffs


def _check_algos(algos: Sequence[str]) -> list[str]:
    from training.run.presets import TRAINABLE_ALGORITHMS

    algos = list(dict.fromkeys(a.lower() for a in algos))
    if not algos:
        raise SweepError(f"--algos: give at least one of {', '.join(TRAINABLE_ALGORITHMS)}")
    unknown = [a for a in algos if a not in TRAINABLE_ALGORITHMS]
    if unknown:
        raise SweepError(
            f"--algos: unknown algorithm{'s' if len(unknown) > 1 else ''} "
            f"{', '.join(map(repr, unknown))}; train.py offers: {', '.join(TRAINABLE_ALGORITHMS)}"
        )
    return algos


def _check_count(flag: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise SweepError(f"{flag} must be an integer >= 1, got {value!r}")
    return value


def plan_sweep(
    out: Path,
    *,
    tasks: Sequence[str] | None = None,
    algos: Sequence[str] | None = None,
    seeds: int | None = None,
    total_timesteps: int | None = None,
    torch_threads: int | None = None,
    backend: str | None = None,
    resume: bool = False,
    suite: Mapping[str, Task] = SUITE,
) -> tuple[SweepSpec, bool]:
    """Check the request against ``out``; returns the spec and whether it resumes.

    A folder that holds the same sweep is resumed; one that holds a different sweep, or
    anything that is not a sweep, is refused (nothing in it is touched). With ``resume``
    the sweep in ``out`` is continued as stored; options given must agree with it.

    Parameters
    ----------
    out : Path
        The sweep folder (see the module docstring for its layout).
    tasks, algos : sequence of str, optional
        Task names of ``suite`` (default all) and ``train.py`` algorithms (default all).
    seeds, total_timesteps, torch_threads : int, optional
        Seeds per task and algorithm, ``0 .. seeds - 1`` (default 5); the budget of every
        trial instead of each task's; ``train.py --torch-threads`` (default 1).
    backend : str, optional
        ``sb3`` (default: a trial per seed) or ``jax`` (a trial per task and algorithm,
        every seed in one call); a JAX sweep's every (task, algo) is checked to be one
        the JAX backend trains (:func:`training.sweep.backend_check.check_backend`).
    resume : bool
        Continue the sweep stored in ``out`` as it is.
    suite : mapping of str to Task
        Where task names are looked up.

    Raises
    ------
    SweepError
        Naming the option, the value and what is allowed or stored.
    """
    out = Path(out)
    stored = _stored_sweep(out, resume)
    _check_counts(seeds, total_timesteps, torch_threads)
    options = {"tasks": tasks, "algos": algos, "seeds": seeds, "backend": backend,
               "total_timesteps": total_timesteps, "torch_threads": torch_threads}  # fmt: skip
    if resume:
        assert stored is not None
        _check_resumable(stored, out, _given_options(options, suite))
        spec, resuming = stored, True
    else:
        spec = _new_spec(options, suite)
        resuming = _same_sweep(stored, spec, out)
    check_backend(spec)
    return spec, resuming


def _same_sweep(stored: SweepSpec | None, spec: SweepSpec, out: Path) -> bool:
    """Whether ``out`` holds ``spec`` already (it resumes; ``spec`` takes its creation
    time); refuses a folder that holds a different sweep."""
    if stored is None:
        return False
    diffs = _differences(stored.identity(), spec.identity())
    if diffs:
        raise SweepError(
            f"--out {out} holds a different sweep ({'; '.join(diffs)}); choose another "
            f"--out, or pass --resume to continue the sweep stored there"
        )
    spec.created = stored.created
    return True


def _stored_sweep(out: Path, resume: bool) -> SweepSpec | None:
    """The sweep stored in ``out`` (None in an empty or new folder); refuses other folders."""
    stored = read_spec(out) if (out / SPEC_FILE).is_file() else None
    if stored is None and out.exists() and any(out.iterdir()):
        raise SweepError(
            f"--out {out} is not empty and holds no {SPEC_FILE}: not a sweep folder; "
            "choose an empty or new folder"
        )
    if resume and stored is None:
        raise SweepError(f"--resume: {out} holds no sweep to resume ({SPEC_FILE} not found)")
    return stored


def _check_counts(seeds: Any, total_timesteps: Any, torch_threads: Any) -> None:
    """Refuse a count option that is given but not an integer >= 1."""
    if seeds is not None:
        _check_count("--seeds", seeds)
    if total_timesteps is not None:
        _check_count("--total-timesteps", total_timesteps)
    if torch_threads is not None:
        _check_count("--torch-threads", torch_threads)


def _given_options(options: Mapping[str, Any], suite: Mapping[str, Task]) -> dict[str, Any]:
    """The identity fields of a sweep that the options given ask for (the others: any)."""
    wanted: dict[str, Any] = {}
    if options["tasks"] is not None:
        wanted["tasks"] = {t.name: t.to_dict() for t in select_tasks(options["tasks"], suite)}
    if options["algos"] is not None:
        wanted["algos"] = _check_algos(options["algos"])
    if options["seeds"] is not None:
        wanted["seeds"] = list(range(options["seeds"]))
    for key in ("total_timesteps", "torch_threads", "backend"):
        if options[key] is not None:
            wanted[key] = _check_backend(options[key]) if key == "backend" else options[key]
    return wanted


def _check_backend(backend: Any) -> str:
    if backend not in BACKENDS:
        raise SweepError(f"--backend must be one of {', '.join(BACKENDS)}, got {backend!r}")
    return str(backend)


def _check_resumable(stored: SweepSpec, out: Path, wanted: Mapping[str, Any]) -> None:
    """Refuse to resume the sweep stored in ``out`` when the options given ask for another."""
    diffs = _differences(stored.identity(), wanted)
    if diffs:
        raise SweepError(
            f"--resume: the sweep in {out} is not what the options ask for: "
            f"{'; '.join(diffs)}; drop those options to resume it as it is"
        )


def _new_spec(options: Mapping[str, Any], suite: Mapping[str, Task]) -> SweepSpec:
    """The sweep the options ask for, with the defaults for those left out."""
    from training.run.presets import TRAINABLE_ALGORITHMS

    algos, seeds, threads = options["algos"], options["seeds"], options["torch_threads"]
    return SweepSpec(
        tasks={t.name: t for t in select_tasks(options["tasks"], suite)},
        algos=_check_algos(TRAINABLE_ALGORITHMS if algos is None else algos),
        seeds=list(range(DEFAULT_SEEDS if seeds is None else seeds)),
        total_timesteps=options["total_timesteps"],
        torch_threads=1 if threads is None else threads,
        backend=_check_backend("sb3" if options["backend"] is None else options["backend"]),
    )


def run_trial(config: Mapping[str, Any], spec: SweepSpec, out: Path, report: Any) -> dict:
    """One trial: run (or reuse) its ``train.py`` call and return its result row.

    Parameters
    ----------
    config : dict
        ``task``, ``algo``, ``seed``; without a ``seed`` the trial trains every seed of
        the sweep in one call (``--backend jax``), a run folder and result per seed.
    spec : SweepSpec
    out : Path
        The sweep folder.
    report : callable
        Called with each intermediate metrics dict (``ray.tune.report`` in a trial).

    Returns
    -------
    dict
        The row of ``trial.json`` (status ``finished``).

    Raises
    ------
    RuntimeError
        When ``train.py`` fails; ``trial.json`` then holds status ``failed`` and the
        error, and Tune retries the trial up to ``max_failures`` times.
    """
    task, algo = str(config["task"]), str(config["algo"])
    seed = None if config.get("seed") is None else int(config["seed"])
    folder = Path(out) / TRIALS_DIR / trial_name(task, algo, seed)
    command = spec.command(task, algo, seed, out, sys.executable)
    seeding = {"seeds": spec.seeds} if seed is None else {"seed": seed}
    identity = {"task": task, "algo": algo, **seeding}
    runs = _run_names(spec, seed)
    state, documents = execute_train_runs(command, folder, identity, report, list(runs.values()))
    if state.get("status") == "finished":
        return state
    share = state.pop("seconds") / len(runs)  # one call trained every run: each one's share
    results = {
        str(s): _run_result(document, spec.tasks[task], folder / name, out, share)
        for (s, name), document in zip(runs.items(), documents, strict=True)
    }
    state.update(status="finished", finished=now(), error=None)
    if seed is None:
        state["results"] = results
    else:
        state["result"] = results[str(seed)]
    write_json(folder / TRIAL_FILE, state)
    return state


def _run_names(spec: SweepSpec, seed: int | None) -> dict[int, str]:
    """The run folder of each seed of the trial of ``seed`` (None: every seed in one call,
    named as ``train.py --run-name run --seeds ...`` names them)."""
    if seed is not None:
        return {seed: RUN_NAME}
    from training.run.session import seed_run_name

    return {s: seed_run_name(RUN_NAME, s, len(spec.seeds)) for s in spec.seeds}


def _run_result(
    document: Mapping[str, Any], task: Task, run_dir: Path, out: Path, seconds: float
) -> dict[str, Any]:
    """A run's entry of ``trial.json``: its scores, library, steps and times."""
    from training.protocol.tasks import run_scores

    training = document.get("training", {})
    return {
        **run_scores(document, task),
        "library": run_library(document),
        "timesteps_requested": training.get("total_timesteps_requested"),
        "timesteps_trained": training.get("total_timesteps_trained"),
        "train_time_s": training.get("train_time_s"),
        "run_wall_time_s": training.get("wall_time_s"),
        "trial_time_s": seconds,
        "warnings": training.get("warnings", []),
        "run_dir": str(run_dir.relative_to(out)),
    }


def _final_metrics(state: Mapping[str, Any]) -> dict[str, Any]:
    """What a trial reports to Tune at its end (a trial of every seed: their means)."""
    results = list(state["results"].values()) if "results" in state else [state["result"]]

    def mean(value: Any) -> float:
        return statistics.fmean(value(r) for r in results)

    return {
        "final": True,
        "optimality_ratio": mean(lambda r: r["optimality_ratio"]),
        "normalised_score": mean(lambda r: r["normalised_score"]),
        "reference_ratio": mean(lambda r: r["reference"]["optimality_ratio"]),
        "timesteps": mean(lambda r: r["timesteps_trained"]),
        "trial_time_s": sum(r["trial_time_s"] for r in results),
    }


def make_trainable(spec: SweepSpec, out: Path) -> Any:
    """The Tune function trainable of the sweep (one ``train.py`` run per trial)."""
    out = Path(out).resolve()
    spec_data = spec.to_json()

    def train_py_trial(config: dict[str, Any]) -> None:
        from ray import tune

        state = run_trial(config, SweepSpec.from_json(spec_data), out, tune.report)
        tune.report(_final_metrics(state))

    return train_py_trial


def _trial_dirname(trial: Any) -> str:
    c = trial.config
    return trial_name(c["task"], c["algo"], c.get("seed"))


def _stop_after_callback(n: int) -> Any:
    from ray.tune import Callback

    class StopAfter(Callback):
        """Stops the sweep, as Ctrl-C would, after ``n`` trials ended in this process.

        It sends this process SIGUSR1, on which Tune saves its state and returns from
        ``fit`` (its own interruption path). The copy pickled into the experiment (and
        restored with it) does nothing.
        """

        def __init__(self) -> None:
            self.n: int | None = n
            self.pid: int | None = os.getpid()
            self.ended = 0

        def __getstate__(self) -> dict[str, Any]:
            return {"n": None, "pid": None, "ended": 0}

        def __setstate__(self, state: dict[str, Any]) -> None:
            self.__dict__.update(state)

        def _ended(self) -> None:
            self.ended += 1
            if self.n is not None and self.ended >= self.n and os.getpid() == self.pid:
                self.n = None
                if signal.getsignal(signal.SIGUSR1) in (signal.SIG_DFL, signal.SIG_IGN, None):
                    # Tune did not install its handler: the signal would kill the process.
                    print("--stop-after: Tune does not catch SIGUSR1 here; not stopping")
                    return
                os.kill(os.getpid(), signal.SIGUSR1)

        def on_trial_complete(self, iteration: int, trials: list, trial: Any, **info: Any):
            self._ended()

        def on_trial_error(self, iteration: int, trials: list, trial: Any, **info: Any):
            self._ended()

    return StopAfter()


def _check_reachable(address: str, timeout: float = 5.0) -> None:
    """Fail fast when ``host:port`` (or ``ray://host:port``) does not answer."""
    if address == "auto" or address.startswith("local"):
        return
    target = address.split("://", 1)[-1]
    host, sep, port = target.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise SweepError(f"--address must be 'auto', HOST:PORT or ray://HOST:PORT, got {address!r}")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            pass
    except OSError as e:
        raise SweepError(
            f"--address {address}: no Ray cluster answers there ({e}); start one with "
            "`ray start --head` or leave out --address for a local instance"
        ) from e


def connect_ray(address: str | None, *, verbose: bool = True) -> bool:
    """Join the cluster at ``address`` or start a local instance; True if this call started it.

    An already initialised Ray (e.g. a test's) is used as it is.
    """
    import ray

    if address is not None:
        _check_reachable(address)
    if ray.is_initialized():
        return False
    if address is not None:
        try:
            ray.init(address=address, log_to_driver=verbose)
        except (ConnectionError, RuntimeError, TimeoutError) as e:
            raise SweepError(f"--address {address}: cannot join the Ray cluster: {e}") from e
    else:
        ray.init(include_dashboard=False, log_to_driver=verbose)
    return True


@contextlib.contextmanager
def ray_session(address: str | None, *, verbose: bool = True) -> Iterator[bool]:
    """:func:`connect_ray` around a ``with`` block (it yields whether it started Ray); a Ray
    instance it started is shut down after the block, however the block ends."""
    owned = connect_ray(address, verbose=verbose)
    try:
        yield owned
    finally:
        if owned:
            import ray

            ray.shutdown()


def can_restore(experiment: Path, resuming: bool) -> bool:
    """Whether to restore Tune's ``experiment`` folder: when resuming and Tune saved a state
    there. Otherwise a folder Tune created but never saved a state in is removed."""
    from ray import tune

    if resuming and tune.Tuner.can_restore(str(experiment)):
        return True
    if experiment.exists():
        shutil.rmtree(experiment)  # created, but Tune never saved a state
    return False


@dataclass
class SweepOutcome:
    """What :func:`run_sweep` did."""

    out: Path
    spec: SweepSpec
    resumed: bool
    rows: list[dict[str, Any]]
    leaderboard: dict[str, Any]
    seconds: float

    def count(self, status: str) -> int:
        return sum(r["status"] == status for r in self.rows)


def run_sweep(
    out: str | Path,
    *,
    tasks: Sequence[str] | None = None,
    algos: Sequence[str] | None = None,
    seeds: int | None = None,
    total_timesteps: int | None = None,
    torch_threads: int | None = None,
    backend: str | None = None,
    address: str | None = None,
    max_concurrent: int | None = None,
    cpus_per_trial: float = 1.0,
    max_failures: int = DEFAULT_MAX_FAILURES,
    retry_failed: bool = False,
    resume: bool = False,
    stop_after: int | None = None,
    bootstrap_reps: int | None = None,
    verbose: int = 1,
    suite: Mapping[str, Task] = SUITE,
) -> SweepOutcome:
    """Run (or resume) a sweep into ``out`` and write its leaderboard (what it did: a
    :class:`SweepOutcome`).

    Parameters
    ----------
    out, tasks, algos, seeds, total_timesteps, torch_threads, backend, resume, suite
        The sweep and its folder, as in :func:`plan_sweep`.
    address : str, optional
        Ray cluster to join (``auto``, ``HOST:PORT``, ``ray://HOST:PORT``); default a
        local instance with every CPU of the machine.
    max_concurrent : int, optional
        At most this many trials at once; default as many as the CPUs allow.
    cpus_per_trial : float
        CPUs Tune reserves for each trial.
    max_failures : int
        Retries of a failing trial before it is reported as failed.
    retry_failed : bool
        On a resumed sweep, run the trials that failed again.
    stop_after : int, optional
        Stop (as Ctrl-C would) after this many trials ended in this call.
    bootstrap_reps : int, optional
        Bootstrap replications of the leaderboard's CIs.
    verbose : int
        Tune's verbosity (0 silent, 1 a status table, 2 every result).
    """
    start = time.perf_counter()
    out = Path(out).resolve()
    _check_run_options(max_failures, max_concurrent, stop_after, cpus_per_trial)
    spec, resuming = plan_sweep(
        out, tasks=tasks, algos=algos, seeds=seeds, total_timesteps=total_timesteps,
        torch_threads=torch_threads, backend=backend, resume=resume, suite=suite,
    )  # fmt: skip
    _run_trials(spec, out, resuming, address=address, cpus_per_trial=cpus_per_trial,
                max_concurrent=max_concurrent, max_failures=max_failures,
                retry_failed=retry_failed, stop_after=stop_after, verbose=verbose)  # fmt: skip
    board = write_leaderboard(out, **({} if bootstrap_reps is None else {"reps": bootstrap_reps}))
    return SweepOutcome(out=out, spec=spec, resumed=resuming, rows=board["results"],
                        leaderboard=board, seconds=time.perf_counter() - start)  # fmt: skip


def _run_trials(
    spec: SweepSpec,
    out: Path,
    resuming: bool,
    *,
    address: str | None,
    cpus_per_trial: float,
    max_concurrent: int | None,
    max_failures: int,
    retry_failed: bool,
    stop_after: int | None,
    verbose: int,
) -> None:
    """Run the sweep's trials on Ray Tune (``sweep.json`` first), recording Tune's errors."""
    require("ray.tune", "rliable")
    from ray import tune

    with ray_session(address, verbose=verbose > 0):
        out.mkdir(parents=True, exist_ok=True)
        if not resuming:
            write_json(out / SPEC_FILE, spec.to_json())
        trainable = tune.with_resources(make_trainable(spec, out), {"cpu": cpus_per_trial})
        tuner = _tuner(trainable, spec, out, resuming, max_concurrent=max_concurrent,
                       max_failures=max_failures, retry_failed=retry_failed,
                       stop_after=stop_after, verbose=verbose)  # fmt: skip
        grid = tuner.fit()
        _record_errors(grid, out)


def _check_run_options(
    max_failures: Any, max_concurrent: Any, stop_after: Any, cpus_per_trial: Any
) -> None:
    """Refuse the driver's options that no sweep could run with, naming the flag."""
    if isinstance(max_failures, bool) or not isinstance(max_failures, int) or max_failures < 0:
        raise SweepError(f"--max-failures must be an integer >= 0, got {max_failures!r}")
    if max_concurrent is not None:
        _check_count("--max-concurrent", max_concurrent)
    if stop_after is not None:
        _check_count("--stop-after", stop_after)
        if threading.current_thread() is not threading.main_thread() or os.environ.get(
            "TUNE_DISABLE_SIGINT_HANDLER", "0"
        ) not in ("", "0"):
            raise SweepError(
                "--stop-after needs Tune's signal handlers: the main thread, and "
                "TUNE_DISABLE_SIGINT_HANDLER unset"
            )
        if not hasattr(signal, "SIGUSR1"):
            raise SweepError("--stop-after needs SIGUSR1, which this platform lacks")
    if not cpus_per_trial > 0:
        raise SweepError(f"--cpus-per-trial must be > 0, got {cpus_per_trial!r}")


def _tuner(
    trainable: Any,
    spec: SweepSpec,
    out: Path,
    resuming: bool,
    *,
    max_concurrent: int | None,
    max_failures: int,
    retry_failed: bool,
    stop_after: int | None,
    verbose: int,
) -> Any:
    """The Tune experiment of the sweep: restored from ``out/tune`` when it resumes one that
    Tune saved, else a new grid of every (task, algo, seed)."""
    from ray import tune

    experiment = out / TUNE_NAME
    if can_restore(experiment, resuming):
        if verbose:
            print(
                f"resuming the sweep in {out} (with the --max-concurrent and "
                "--max-failures it was started with: Tune restores them)",
                flush=True,
            )
        tuner = tune.Tuner.restore(
            str(experiment),
            trainable,
            resume_unfinished=True,
            resume_errored=False,
            restart_errored=retry_failed,
        )
    else:
        callbacks = [] if stop_after is None else [_stop_after_callback(stop_after)]
        tuner = tune.Tuner(
            trainable,
            param_space=_grid(spec),
            tune_config=tune.TuneConfig(
                max_concurrent_trials=max_concurrent,
                trial_name_creator=_trial_dirname,
                trial_dirname_creator=_trial_dirname,
            ),
            run_config=tune.RunConfig(
                name=TUNE_NAME,
                storage_path=str(out),
                failure_config=tune.FailureConfig(max_failures=max_failures),
                verbose=verbose,
                callbacks=callbacks,
            ),
        )
    return tuner


def _grid(spec: SweepSpec) -> dict[str, Any]:
    """Tune's grid: a trial per (task, algo, seed); per (task, algo) with ``--backend jax``,
    whose one ``train.py`` call trains every seed."""
    from ray import tune

    grid = {"task": tune.grid_search(list(spec.tasks)), "algo": tune.grid_search(spec.algos)}
    if spec.trial_seed(spec.seeds[0]) is not None:
        grid["seed"] = tune.grid_search(spec.seeds)
    return grid


def _record_errors(grid: Any, out: Path) -> None:
    """Trials Tune reports as errored whose ``trial.json`` does not say so (e.g. a dead worker)."""
    for result in grid:
        if result.error is None:
            continue
        config = result.config or {}
        if not {"task", "algo"} <= set(config):
            continue
        folder = out / TRIALS_DIR / trial_name(config["task"], config["algo"], config.get("seed"))
        state = read_json(folder / TRIAL_FILE)
        if state.get("status") != "failed":
            folder.mkdir(parents=True, exist_ok=True)
            lines = [s for s in str(result.error).strip().splitlines() if s.strip()]
            state.update(
                trial=folder.name,
                **{k: config[k] for k in ("task", "algo", "seed") if k in config},
                status="failed",
                error=lines[-1] if lines else repr(result.error),
            )
            write_json(folder / TRIAL_FILE, state)
