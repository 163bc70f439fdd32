"""The leaderboard of a sweep: rliable aggregates with stratified-bootstrap CIs, and figures.

Per task and entrant, over the finished seeds: the IQM and mean of J/J* (lower is
better, 1 optimal) and of the normalised score (higher is better, 1 optimal, 0 passive),
each with a 95 % stratified bootstrap CI (rliable's estimator: percentile method, a fixed
random state so that a rebuilt leaderboard is identical; computed for all replications at
once by :mod:`training.sweep.bootstrap`, to the same numbers as
:func:`rliable.library.get_interval_estimates`).
With fewer than two seeds a CI is undefined: the row says so (``ci_note``) and its CIs
are null. Between entrants: the probability of improvement ``P(X > Y)`` of the
normalised score, averaged over the tasks both ran (rliable's definition), with CI.

An entrant is an algorithm as one library trains it, labelled ``ALGO (LIBRARY)``:
``ppo (sb3)``, ``ppo (rejax)``. The library is the one the run's report records
(:func:`training.protocol.trial_files.run_library`; a trial that has not finished: its
sweep's backend's), so a folder may hold an SB3 sweep and a JAX sweep of the same
algorithm side by side, a row each.

Figures (``figures/``): per task the performance profile, the fraction of runs with
``J/J* <= tau`` against ``tau`` with its CI band, the task's analytic reference as a
vertical line; and the probability-of-improvement matrix.

Everything is rebuilt from the sweep folder alone (``sweep.json`` and each trial's
``trial.json``): ``python sweep.py --aggregate DIR``. Ray is not needed for it. ``DIR``
may also hold several sweeps as subfolders (e.g. one per algorithm family, run at
different times): their union is one leaderboard, provided they agree on the shared
tasks' definitions and the budget override, and no task and algorithm pair is in two of
them; each subfolder's own leaderboard is then rebuilt too, with the same bootstrap.
"""

from __future__ import annotations

import json
import math
import shutil
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from training.protocol.trial_files import (
    LIBRARIES,
    SPEC_FILE,
    TRIAL_FILE,
    TRIALS_DIR,
    SweepError,
    SweepSpec,
    read_spec,
    require,
    seed_result,
    trial_name,
)
from training.sweep import bootstrap
from training.sweep.bootstrap import CONFIDENCE

DEFAULT_REPS = 10_000
"""Bootstrap replications of every CI (rliable's own default is 50 000)."""
PROFILE_REPS = 2000
"""At most this many for a performance profile's CI band (rliable's default there)."""
CI_UNDEFINED = "CI undefined with fewer than 2 finished seeds"
FIGURES = "figures"


def label(algo: str, library: str) -> str:
    """An entrant's name on the leaderboard: ``ppo (sb3)``, ``ppo (rejax)``."""
    return f"{algo} ({library})"


def entrants(results: Sequence[Mapping[str, Any]], spec: SweepSpec) -> list[tuple[str, str]]:
    """The (algo, library) pairs of ``results``: in the sweep's algorithm order, each
    algorithm's libraries in :data:`LIBRARIES`' order (SB3 first)."""
    found = {(r["algo"], r["library"]) for r in results}
    libraries = list(LIBRARIES.values())
    order = {algo: i for i, algo in enumerate(spec.algos)}
    return sorted(found, key=lambda e: (order.get(e[0], len(order)), libraries.index(e[1])))


def _labels(results: Sequence[Mapping[str, Any]], spec: SweepSpec) -> list[str]:
    return [label(*entrant) for entrant in entrants(results, spec)]


def _clean(value: Any) -> Any:
    """JSON-safe: NaN and infinities become None, numpy scalars plain floats."""
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def combined_spec(specs: Sequence[SweepSpec], names: Sequence[str]) -> SweepSpec:
    """The union of several sweeps as one :class:`SweepSpec` (for their leaderboard).

    Their suite versions may differ (the suite grew between them): the tasks they share
    must then be defined the same; the union's ``suite_version`` lists them (``"2+3"``).

    Their backends may differ (a row per library); the union's ``backend`` lists them
    (``"jax+sb3"``).

    Raises
    ------
    SweepError
        When they differ in budget override or torch threads, define a shared task
        differently, or two of them hold the same task and algorithm of one backend.
    """
    first = specs[0]
    for spec, name in zip(specs[1:], names[1:], strict=True):
        for key in ("total_timesteps", "torch_threads"):
            if getattr(spec, key) != getattr(first, key):
                raise SweepError(
                    f"sweep {name} has {key} {getattr(spec, key)!r}, sweep {names[0]} "
                    f"{getattr(first, key)!r}: one leaderboard needs the same"
                )
    tasks: dict[str, Any] = {}
    owner: dict[tuple[str, str, str], str] = {}
    for spec, name in zip(specs, names, strict=True):
        for task_name, task in spec.tasks.items():
            if tasks.setdefault(task_name, task) != task:
                raise SweepError(f"task {task_name!r} is defined differently in sweep {name}")
            for algo in spec.algos:
                key = (task_name, algo, spec.backend)
                if key in owner:
                    raise SweepError(
                        f"task {task_name!r} with algo {algo!r} ({LIBRARIES[spec.backend]}) "
                        f"is in sweeps {owner[key]} and {name}: keep one"
                    )
                owner[key] = name
    from training.run.presets import TRAINABLE_ALGORITHMS

    algos = list(dict.fromkeys(a for spec in specs for a in spec.algos))
    known = list(TRAINABLE_ALGORITHMS)
    algos.sort(key=lambda a: known.index(a) if a in known else len(known))  # ppo, sac, td3
    return SweepSpec(
        tasks=tasks,
        algos=algos,
        seeds=sorted({s for spec in specs for s in spec.seeds}),
        total_timesteps=first.total_timesteps,
        torch_threads=first.torch_threads,
        backend="+".join(sorted({spec.backend for spec in specs})),
        suite_version="+".join(sorted({spec.suite_version for spec in specs})),
        created=min(spec.created for spec in specs),
    )


def read_sweeps(out: str | Path) -> tuple[SweepSpec, list[Path]]:
    """The sweep stored in ``out``, or the union of the sweeps in its subfolders.

    Returns
    -------
    spec : SweepSpec
        The sweep, or :func:`combined_spec` of the subfolders' sweeps.
    parts : list of Path
        ``[out]``, or the subfolders holding a ``sweep.json``, sorted.
    """
    out = Path(out)
    if (out / SPEC_FILE).is_file():
        return read_spec(out), [out]
    parts = sorted(p for p in out.iterdir() if (p / SPEC_FILE).is_file()) if out.is_dir() else []
    if not parts:
        raise SweepError(f"{out} holds no {SPEC_FILE}, nor subfolders with one: not a sweep folder")
    names = [p.name for p in parts]
    return combined_spec([read_spec(p) for p in parts], names), parts


def collect_results(out: Path, spec: SweepSpec | None = None) -> list[dict[str, Any]]:
    """One row per trial of the sweep in ``out``, finished or not.

    ``status`` is ``finished``, ``failed`` (with ``error``), ``unfinished`` (started,
    interrupted) or ``pending`` (never started). A trial that trained every seed in one
    call (``--backend jax``) gives a row per seed, each with its own run's scores.
    """
    out = Path(out)
    spec = read_spec(out) if spec is None else spec
    rows = []
    for task, algo, seed in spec.trials():
        name = trial_name(task, algo, spec.trial_seed(seed))
        path = out / TRIALS_DIR / name / TRIAL_FILE
        try:
            state = json.loads(path.read_text())
        except (FileNotFoundError, json.JSONDecodeError):
            state = {}
        status = state.get("status", "pending")
        row: dict[str, Any] = {
            "trial": name,
            "task": task,
            "algo": algo,
            "library": LIBRARIES[spec.backend],  # the run's own, once it has finished
            "seed": seed,
            "status": "unfinished" if status == "running" else status,
            "attempts": len(state.get("attempts", [])),
            "error": state.get("error"),
            "command": state.get("command_line"),
        }
        if status == "finished":
            row.update(seed_result(state, seed) or {})
        rows.append(row)
    return rows


def _estimates(scores: np.ndarray, reps: int) -> tuple[np.ndarray, np.ndarray | None]:
    """rliable's IQM and mean of ``scores`` (runs x tasks) and their CIs (None below 2 runs)."""
    from rliable import metrics

    points = np.array([metrics.aggregate_iqm(scores), metrics.aggregate_mean(scores)])
    if scores.shape[0] < 2:
        return points, None
    return points, bootstrap.interval([scores], bootstrap.iqm_and_mean, reps)


def _interval(ci: np.ndarray | None, i: int) -> list[float] | None:
    return None if ci is None else [float(ci[0, i]), float(ci[1, i])]


def _mean(values: Sequence[Any]) -> float | None:
    values = [float(v) for v in values if v is not None]
    return float(np.mean(values)) if values else None


def leaderboard_rows(
    results: Sequence[Mapping[str, Any]], spec: SweepSpec, reps: int = DEFAULT_REPS
) -> list[dict[str, Any]]:
    """Per task and entrant: IQM, mean and CIs of J/J* and of the normalised score."""
    rows = []
    for task in spec.tasks:
        for entrant in entrants(results, spec):
            cell = [r for r in results if (r["task"], (r["algo"], r["library"])) == (task, entrant)]
            if cell:  # else a pair that none of the combined sweeps ran
                rows.append(_row(cell, spec, task, entrant, reps))
    return rows


def _row(
    cell: Sequence[Mapping[str, Any]],
    spec: SweepSpec,
    task: str,
    entrant: tuple[str, str],
    reps: int,
) -> dict[str, Any]:
    """The leaderboard row of one (task, (algo, library)) from its trials' results."""
    done = [r for r in cell if r["status"] == "finished"]
    algo, library = entrant
    row: dict[str, Any] = {
        "task": task,
        "algo": algo,
        "library": library,
        "label": label(algo, library),
        "seeds": len(done),
        "seed_list": [r["seed"] for r in done],
        "failed": sum(r["status"] == "failed" for r in cell),
        "unfinished": sum(r["status"] in ("unfinished", "pending") for r in cell),
        "budget": spec.budget(task, algo),
        **dict.fromkeys(
            (
                "iqm",
                "ci",
                "mean",
                "mean_ci",
                "normalised_iqm",
                "normalised_ci",
                "normalised_mean",
                "normalised_mean_ci",
                "ci_note",
            )
        ),  # fmt: skip
        "reference": {
            "name": spec.tasks[task].reference,
            "optimality_ratio": None,
            "normalised_score": None,
        },
        "yardstick": spec.tasks[task].yardstick,
        "wall_time_s": _mean([r.get("trial_time_s") for r in done]),
        "train_time_s": _mean([r.get("train_time_s") for r in done]),
        "timesteps_trained": _mean([r.get("timesteps_trained") for r in done]),
    }
    if not done:
        row["ci_note"] = "no finished run"
        return row
    row.update(_aggregates(done, reps))
    row["reference"] = {
        "name": spec.tasks[task].reference,
        "optimality_ratio": _mean([r["reference"]["optimality_ratio"] for r in done]),
        "normalised_score": _mean([r["reference"]["normalised_score"] for r in done]),
    }
    bounds = [r["lower_bound"] for r in done if r.get("lower_bound")]
    if bounds:  # semi-active tasks: J over the active optimum beside the upper ref.
        row["lower_bound"] = {
            "name": bounds[0]["name"],
            "mean": _mean([b["optimality_ratio"] for b in bounds]),
            "reference": _mean([b["reference_ratio"] for b in bounds]),
        }
    return row


def _aggregates(done: Sequence[Mapping[str, Any]], reps: int) -> dict[str, Any]:
    """IQM, mean and their bootstrap CIs of J/J* and of the normalised score."""
    ratios = np.array([[r["optimality_ratio"]] for r in done], dtype=float)
    normalised = np.array([[r["normalised_score"]] for r in done], dtype=float)
    points, ci = _estimates(ratios, reps)
    n_points, n_ci = _estimates(normalised, reps)
    return {
        "iqm": float(points[0]),
        "ci": _interval(ci, 0),
        "mean": float(points[1]),
        "mean_ci": _interval(ci, 1),
        "normalised_iqm": float(n_points[0]),
        "normalised_ci": _interval(n_ci, 0),
        "normalised_mean": float(n_points[1]),
        "normalised_mean_ci": _interval(n_ci, 1),
        "ci_note": CI_UNDEFINED if ci is None else None,
    }


def _scores_by_entrant(
    results: Sequence[Mapping[str, Any]], spec: SweepSpec, key: str
) -> dict[str, dict[str, list[float]]]:
    """``{label: {task: [score of each finished seed]}}``, entrants in order."""
    table: dict[str, dict[str, list[float]]] = {e: {} for e in _labels(results, spec)}
    for r in results:
        if r["status"] == "finished" and r.get(key) is not None:
            table[label(r["algo"], r["library"])].setdefault(r["task"], []).append(float(r[key]))
    return table


def probability_of_improvement(
    results: Sequence[Mapping[str, Any]], spec: SweepSpec, reps: int = DEFAULT_REPS
) -> dict[str, Any]:
    """``P(X > Y)`` of the normalised score for every ordered pair of entrants (labels).

    Over the tasks both entrants have finished runs of; when an entrant has more
    runs of one task than of another, each task keeps its first ``k`` runs (the fewest of
    them), since the bootstrap needs a (runs x tasks) matrix.
    """
    from rliable import metrics

    scores = _scores_by_entrant(results, spec, "normalised_score")
    pairs = []
    for x in scores:
        for y in scores:
            if x == y:
                continue
            tasks = [t for t in spec.tasks if scores[x].get(t) and scores[y].get(t)]
            entry: dict[str, Any] = {"x": x, "y": y, "tasks": tasks, "p": None, "ci": None}
            if tasks:
                kx = min(len(scores[x][t]) for t in tasks)
                ky = min(len(scores[y][t]) for t in tasks)
                sx = np.array([scores[x][t][:kx] for t in tasks]).T
                sy = np.array([scores[y][t][:ky] for t in tasks]).T
                entry["runs"] = [kx, ky]
                entry["p"] = float(metrics.probability_of_improvement(sx, sy))
                if kx >= 2 and ky >= 2:
                    ci = bootstrap.interval([sx, sy], bootstrap.probability_of_improvement, reps)
                    low, high = np.ravel(ci)  # shape (2, 1)
                    entry["ci"] = [float(low), float(high)]
                else:
                    entry["ci_note"] = CI_UNDEFINED
            pairs.append(entry)
    return {"metric": "normalised_score", "pairs": pairs}


def _pyplot() -> Any:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no cover - depends on the install
        raise ImportError('leaderboard figures need matplotlib: pip install -e ".[sweep]"') from e
    return plt


def performance_profile(
    results: Sequence[Mapping[str, Any]],
    spec: SweepSpec,
    task: str,
    path: Path,
    reps: int = DEFAULT_REPS,
    drawn: dict[tuple, Path] | None = None,
) -> str | None:
    """Fraction of runs with ``J/J* <= tau`` per entrant (rliable), with CI bands.

    ``drawn`` remembers the figures drawn so far by what they show: a figure identical to
    one of them (a sweep's own task in a folder of sweeps) is copied, not drawn again.
    """
    ratios = _scores_by_entrant(results, spec, "optimality_ratio")
    runs = {a: np.array(ratios[a].get(task, []))[:, None] for a in ratios}
    runs = {a: r for a, r in runs.items() if r.size}
    if not runs:
        return None
    references = [
        r["reference"]["optimality_ratio"]
        for r in results
        if r["task"] == task and r["status"] == "finished"
    ]
    reference = float(np.mean(references))
    name = spec.tasks[task].reference
    key = (task, name, reference, reps, tuple((a, r.tobytes()) for a, r in runs.items()))
    if drawn is not None and key in drawn:
        shutil.copyfile(drawn[key], path)  # the same inputs draw the same bytes
    else:
        _draw_profile(task, runs, name, reference, path, reps)
    if drawn is not None:
        drawn.setdefault(key, path)
    return str(path)


def _draw_profile(
    task: str, runs: Mapping[str, np.ndarray], name: str, reference: float, path: Path, reps: int
) -> None:
    """Draw the performance profile of ``runs`` (``{label: (runs, 1) J/J*}``) into ``path``."""
    every = np.concatenate([r.ravel() for r in runs.values()] + [[reference, 1.0]])
    hi = float(every.max())
    taus = np.linspace(1.0, hi + 0.05 * (hi - 1.0) + 1e-3, 201)
    profile = bootstrap.run_profile(taus)
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    for entrant, scores in runs.items():
        legend = f"{entrant}, {scores.shape[0]} runs"
        (line,) = ax.step(taus, profile(scores[None])[0], where="post", lw=1.8, label=legend)
        if scores.shape[0] >= 2:  # a band needs runs to resample
            ci = bootstrap.interval([scores], profile, min(reps, PROFILE_REPS))
            ax.fill_between(taus, ci[0], ci[1], step="post", alpha=0.2, color=line.get_color())
    ax.axvline(reference, color="k", ls="--", lw=1, label=f"{name} (J/J* {reference:.3f})")
    ax.set_xlabel("τ (J/J*)")
    ax.set_ylabel("fraction of runs with J/J* ≤ τ")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(f"{task}: performance profile (95 % CI bands)")
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def improvement_matrix(poi: Mapping[str, Any], algos: Sequence[str], path: Path) -> str | None:
    """Heat map of ``P(row > column)`` (normalised score) of the entrants ``algos`` (labels);
    None with fewer than 2."""
    if len(algos) < 2:
        return None
    matrix = np.full((len(algos), len(algos)), np.nan)
    for pair in poi["pairs"]:
        if pair["p"] is not None:
            matrix[algos.index(pair["x"]), algos.index(pair["y"])] = pair["p"]
    plt = _pyplot()
    fig, ax = plt.subplots(
        figsize=(1.6 + 1.1 * len(algos), 1.2 + 1.0 * len(algos)), layout="constrained"
    )
    image = ax.imshow(matrix, vmin=0, vmax=1, cmap="RdBu")
    for i in range(len(algos)):
        for j in range(len(algos)):
            if not np.isnan(matrix[i, j]):
                color = "white" if abs(matrix[i, j] - 0.5) > 0.3 else "black"
                ax.text(j, i, f"{matrix[i, j]:.2f}", ha="center", va="center", color=color)
    ax.set_xticks(range(len(algos)), algos)
    ax.set_yticks(range(len(algos)), algos)
    ax.set_xlabel("Y")
    ax.set_ylabel("X")
    ax.set_title("P(X > Y), normalised score", fontsize=10)
    fig.colorbar(image, ax=ax, shrink=0.8)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return str(path)


def _fmt(value: float | None, digits: int = 3) -> str:
    return "n/a" if value is None else f"{value:.{digits}f}"


def _fmt_ci(ci: Sequence[float] | None, digits: int = 3) -> str:
    return "" if ci is None else f" [{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]"


def _yardstick_note(row: Mapping[str, Any]) -> list[str]:
    """What a row's J/J* is over when it is not the clairvoyant J*."""
    if row.get("yardstick") == "constrained":
        return ["J/J*_c: over the constrained optimum"]
    if row.get("yardstick") == "semi_active_best":
        note = "J/J_sa_best: over the clairvoyant semi-active best found (upper reference)"
        bound = row.get("lower_bound")
        if bound:
            note += (
                f"; over the active optimum {bound['name']} (lower bound): mean "
                f"{_fmt(bound['mean'])}, reference {_fmt(bound['reference'])}"
            )
        return [note]
    return []


def markdown(board: Mapping[str, Any]) -> str:
    """``leaderboard.md``: the table, the failed trials, probability of improvement."""
    sweep = board["sweep"]
    lines = [
        "# Leaderboard",
        "",
        f"Suite version {sweep['suite_version']}; algorithms {', '.join(sweep['algos'])}; "
        f"seeds {sweep['seeds']}; budget "
        + (
            f"{sweep['total_timesteps']} steps (override)"
            if sweep["total_timesteps"]
            else "each task's and algorithm's (steps column)"
        )
        + f". J/J*: mean over the fixed test roads (1 = clairvoyant optimum J*); normalised "
        "score (J_passive - J) / (J_passive - J*) (1 = optimum, 0 = passive). IQM and mean "
        f"over seeds with {int(CONFIDENCE * 100)} % stratified bootstrap CIs "
        f"({board['bootstrap_reps']} replications, rliable).",
        "",
        "| task | algo | seeds | steps | J/J* IQM [95 % CI] | J/J* mean "
        "| normalised IQM [95 % CI] | reference (J/J*, normalised) | wall time / run | note |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in board["rows"]:
        ref = r["reference"]
        note = [r["ci_note"]] if r["ci_note"] else []
        note += _yardstick_note(r)
        if r["failed"]:
            note.append(f"{r['failed']} failed")
        if r["unfinished"]:
            note.append(f"{r['unfinished']} not finished")
        wall = "n/a" if r["wall_time_s"] is None else f"{r['wall_time_s']:.0f} s"
        lines.append(
            f"| {r['task']} | {r['label']} | {r['seeds']} | {r['budget']} "
            f"| {_fmt(r['iqm'])}{_fmt_ci(r['ci'])} "
            f"| {_fmt(r['mean'])} | {_fmt(r['normalised_iqm'])}{_fmt_ci(r['normalised_ci'])} "
            f"| {ref['name']} ({_fmt(ref['optimality_ratio'])}, "
            f"{_fmt(ref['normalised_score'])}) | {wall} | {'; '.join(note)} |"
        )
    failed = [r for r in board["results"] if r["status"] == "failed"]
    if failed:
        lines += ["", "## Failed trials", ""]
        lines += [f"- `{r['trial']}` ({r['attempts']} attempts): {r['error']}" for r in failed]
    pairs = [p for p in board["probability_of_improvement"]["pairs"] if p["p"] is not None]
    if pairs:
        lines += ["", "## Probability of improvement (normalised score)", ""]
        lines += ["| X | Y | P(X > Y) [95 % CI] | tasks |", "|---|---|---|---|"]
        lines += [
            f"| {p['x']} | {p['y']} | {p['p']:.3f}{_fmt_ci(p['ci'])} | {', '.join(p['tasks'])} |"
            for p in pairs
        ]
    if board["figures"]:
        lines += ["", "## Figures", ""]
        lines += [f"![{Path(f).stem}]({f})" for f in board["figures"]]
    return "\n".join(lines) + "\n"


def write_leaderboard(out: str | Path, *, reps: int = DEFAULT_REPS) -> dict[str, Any]:
    """Rebuild ``results.json``, ``leaderboard.json``, ``leaderboard.md`` and the figures.

    Parameters
    ----------
    out : str or Path
        A sweep folder (``sweep.json`` and ``trials/``); finished trials count, failed
        and unfinished ones are listed. Or a folder of sweep folders: their union's
        leaderboard is written in ``out`` and each sweep's own in its folder, all with the
        same seeded bootstrap, so that a (task, algo) row reads the same in both.
    reps : int
        Bootstrap replications of every CI.

    Returns
    -------
    dict
        The leaderboard document of ``out`` (as in ``leaderboard.json``), plus ``results``.
    """
    if isinstance(reps, bool) or not isinstance(reps, int) or reps < 1:
        raise ValueError(f"--bootstrap-reps must be an integer >= 1, got {reps!r}")
    require("rliable")
    out = Path(out)
    spec, parts = read_sweeps(out)
    drawn: dict[tuple, Path] = {}  # a figure the same in two leaderboards is drawn once
    if parts != [out]:
        for part in parts:
            _write_board(part, read_spec(part), [part], reps, drawn)
    return _write_board(out, spec, parts, reps, drawn)


def _write_board(
    out: Path, spec: SweepSpec, parts: Sequence[Path], reps: int, drawn: dict[tuple, Path]
) -> dict[str, Any]:
    """Write the leaderboard files in ``out`` of the sweeps in ``parts`` (``spec`` their union)."""
    results = _sweep_results(out, parts)
    rows = leaderboard_rows(results, spec, reps)
    poi = probability_of_improvement(results, spec, reps)
    figures = _draw_figures(out, results, spec, poi, reps, drawn)
    counts = {
        s: sum(r["status"] == s for r in results)
        for s in ("finished", "failed", "unfinished", "pending")
    }
    board = _clean(
        {
            "sweep": spec.to_json(),
            "sweeps": [str(p.relative_to(out)) for p in parts],
            "trials": counts,
            "bootstrap_reps": reps,
            "confidence": CONFIDENCE,
            "rows": rows,
            "probability_of_improvement": poi,
            "figures": figures,
        }
    )
    (out / "results.json").write_text(json.dumps(_clean(results), indent=2))
    (out / "leaderboard.json").write_text(json.dumps(board, indent=2))
    (out / "leaderboard.md").write_text(markdown({**board, "results": _clean(results)}))
    return {**board, "results": _clean(results)}


def _sweep_results(out: Path, parts: Sequence[Path]) -> list[dict[str, Any]]:
    """Every trial's row of the sweeps in ``parts``, run folders relative to ``out``."""
    results = []
    for part in parts:
        for row in collect_results(part):
            if part != out:
                row["sweep"] = part.name
                if row.get("run_dir"):
                    row["run_dir"] = f"{part.name}/{row['run_dir']}"
            results.append(row)
    return results


def _draw_figures(
    out: Path,
    results: Sequence[Mapping[str, Any]],
    spec: SweepSpec,
    poi: Mapping[str, Any],
    reps: int,
    drawn: dict[tuple, Path] | None = None,
) -> list[str]:
    """Draw the performance profiles and the improvement matrix; their paths within ``out``."""
    figures_dir = out / FIGURES
    figures_dir.mkdir(exist_ok=True)
    figures = []
    for task in spec.tasks:
        path = figures_dir / f"performance_profile_{task}.png"
        made = performance_profile(results, spec, task, path, reps, drawn)
        if made:
            figures.append(str(Path(made).relative_to(out)))
    labels = _labels(results, spec)
    made = improvement_matrix(poi, labels, figures_dir / "probability_of_improvement.png")
    if made:
        figures.append(str(Path(made).relative_to(out)))
    return figures
