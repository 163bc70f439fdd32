"""One ``train.py`` run as a trial: started as a subprocess, watched, retried, recorded.

:func:`execute_train_py` runs (or reuses) the run of one trial folder (the layout is
:mod:`training.protocol.trial_files`): it appends the run's output to ``train.log`` /
``train.err``, reports each validation line as it appears, ends a run an interrupted
attempt left behind, and records every attempt and its error in ``trial.json``. The sweep
(:mod:`training.sweep.driver`) and the searches (:mod:`training.sweep.tune`) both run their
trials here.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from gym_suspension.physics.kernel import THREADS_VARIABLE
from training.protocol.trial_files import REPO, RUN_NAME, TRIAL_FILE, now, read_json, write_json

_VALIDATION = re.compile(
    r"^validation at (?P<steps>\d+) steps \((?P<updates>\d+) updates\): "
    r"J/J\* (?P<ratio>[0-9.eE+-]+|nan|inf), mean cost (?P<cost>[0-9.eE+-]+|nan|inf); "
    r"best J/J\* (?P<best>[0-9.eE+-]+|nan|inf)"
)


def _die_with_parent() -> Any:
    """A preexec_fn that makes the child get SIGTERM when its parent thread dies (Linux).

    A trial that Tune stops (or whose worker is killed) must not leave its train.py
    running on the machine's few cores.
    """
    if not sys.platform.startswith("linux"):
        return None
    import ctypes

    libc = ctypes.CDLL("libc.so.6", use_errno=True)
    pr_set_pdeathsig = 1

    def preexec() -> None:
        libc.prctl(pr_set_pdeathsig, signal.SIGTERM)

    return preexec


def _stop_leftover(pid: int | None, folder: Path, timeout: float = 10.0) -> None:
    """End the train.py of an interrupted attempt if it still runs on this machine.

    It would go on writing into the folder that the new attempt starts afresh.
    """
    if pid is None:
        return
    try:
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return  # gone, or not on this machine's /proc
    if str(folder).encode() not in cmdline:
        return  # the pid now belongs to another process
    try:
        os.kill(pid, signal.SIGTERM)
        deadline = time.monotonic() + timeout
        while Path(f"/proc/{pid}").exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        if Path(f"/proc/{pid}").exists():
            os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


def _error_text(stderr_tail: str, returncode: int) -> str:
    lines = [line for line in stderr_tail.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("train.py: error:")]
    detail = errors[-1] if errors else (lines[-1] if lines else "no output on stderr")
    return f"train.py exited with code {returncode}: {detail}"


def same_run(stored: Sequence[str] | None, command: Sequence[str]) -> bool:
    """Whether a stored trial command runs what ``command`` runs.

    The interpreter, the train.py path and the --out folder may differ (the sweep folder
    was moved, or the sweep resumes from another checkout or machine); the train.py
    arguments may not.
    """
    if not stored or len(stored) != len(command):
        return False

    def arguments(cmd: Sequence[str]) -> list[str]:
        args = list(cmd[2:])
        if "--out" in args:
            del args[args.index("--out") + 1]
        return args

    return arguments(stored) == arguments(command)


def validation_metrics(line: str) -> dict[str, Any] | None:
    """The Tune metrics of one ``validation at N steps ...`` line of train.py (else None)."""
    match = _VALIDATION.match(line)
    if not match:
        return None
    return {
        "timesteps": int(match["steps"]),
        "n_updates": int(match["updates"]),
        "validation_ratio": float(match["ratio"]),
        "best_validation_ratio": float(match["best"]),
        "final": False,
    }


def _stream(proc: subprocess.Popen, log_path: Path, offset: int, report: Any) -> int:
    """Report each validation line train.py appends to ``log_path`` until it exits.

    train.py writes its stdout straight into the log file (not into a pipe), so a run that
    outlives this process (stopped by Tune's scheduler: it saves and evaluates what it
    trained) can still write its output.
    """
    pending = ""
    with log_path.open() as log:
        log.seek(offset)
        while True:
            returncode = proc.poll()
            chunk = log.read()
            pending += chunk
            *lines, pending = pending.split("\n")
            for line in lines:
                metrics = validation_metrics(line)
                if metrics is not None:
                    report(metrics)
            if returncode is not None and not chunk:
                return returncode
            if not chunk:
                time.sleep(0.2)


def execute_train_py(
    command: Sequence[str], folder: Path, identity: Mapping[str, Any], report: Any
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Run (or reuse) one train.py run as a trial in ``folder``; its state and report.

    ``folder`` receives ``trial.json`` (``identity``'s fields, status, attempts, the
    command, the error of a failed attempt), ``train.log`` / ``train.err`` (appended per
    attempt) and the run folder ``run/`` (``command`` must write there: ``--out folder
    --run-name run``). A finished run with the same command (see :func:`same_run`) is not
    run again; an interrupted earlier attempt is ended and its run folder removed.

    Parameters
    ----------
    command : sequence of str
        The ``train.py`` command line.
    folder : Path
        The trial folder.
    identity : dict
        Fields of ``trial.json`` that name the trial.
    report : callable
        Called with the metrics of each validation point (:func:`validation_metrics`).

    Returns
    -------
    state : dict
        ``trial.json`` so far (status ``running``, the attempt's ``seconds``); the caller
        adds the result.
    document : dict
        The run's ``report.json``.

    Raises
    ------
    RuntimeError
        When train.py fails or was interrupted; ``trial.json`` then holds status
        ``failed`` and the error.
    """
    state, (document,) = execute_train_runs(command, folder, identity, report, [RUN_NAME])
    return state, document


def execute_train_runs(
    command: Sequence[str],
    folder: Path,
    identity: Mapping[str, Any],
    report: Any,
    runs: Sequence[str],
) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """:func:`execute_train_py` of a train.py call that writes the run folders ``runs``
    in ``folder`` (``--seeds``: one per seed); its state and each run's report, in order.

    The call is one attempt: an interrupted or failed one leaves no run folder behind, and
    the next attempt trains every seed again.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    command = list(command)
    state = read_json(folder / TRIAL_FILE)
    finished = _finished_reports(folder, state, command, runs)
    if finished is not None:
        return state, finished
    state, attempt = _new_attempt(folder, state, command, identity, runs)
    returncode, err_offset = _run_attempt(command, folder, state, attempt, report)
    error, documents = _outcome(folder, returncode, err_offset, runs)
    if error is not None:
        attempt["error"] = error
        state.update(status="failed", error=error)
        write_json(folder / TRIAL_FILE, state)
        raise RuntimeError(f"trial {folder.name} failed: {error}")
    return state, documents


def _finished_reports(
    folder: Path, state: Mapping[str, Any], command: list[str], runs: Sequence[str]
) -> list[dict[str, Any]] | None:
    """The report.json of each run of a call that finished with this command (None: run it)."""
    paths = [folder / run / "report.json" for run in runs]
    if (
        state.get("status") == "finished"
        and same_run(state.get("command"), command)
        and all(path.is_file() for path in paths)
    ):
        # finished before the sweep was interrupted: not run again
        return [json.loads(path.read_text()) for path in paths]
    return None


def _run_attempt(
    command: list[str],
    folder: Path,
    state: dict[str, Any],
    attempt: dict[str, Any],
    report: Any,
) -> tuple[int, int]:
    """Run and record ``attempt`` until train.py exits; its return code and train.err offset."""
    start = time.perf_counter()
    proc, log_offset, err_offset = _launch(command, folder, attempt)
    attempt["pid"] = proc.pid
    write_json(folder / TRIAL_FILE, state)
    try:
        returncode = _stream(proc, folder / "train.log", log_offset, report)
    except BaseException:
        # The trial is being stopped (Tune ends a stopped trial's thread with an exception,
        # Ctrl-C): train.py stops training on SIGTERM and still saves and reports what it
        # trained, into its log file; it is not waited for.
        if proc.poll() is None:
            proc.terminate()
        raise
    seconds = time.perf_counter() - start
    attempt.update(ended=now(), returncode=returncode, seconds=seconds)
    state["seconds"] = seconds
    return returncode, err_offset


def _new_attempt(
    folder: Path,
    state: Mapping[str, Any],
    command: list[str],
    identity: Mapping[str, Any],
    runs: Sequence[str],
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The trial's state with a new attempt recorded (and written), and that attempt.

    Earlier attempts that never ended were interrupted: their train.py, if it still runs
    here, is stopped, and what they left in the run folder is removed.
    """
    attempts = list(state.get("attempts", []))
    for earlier in attempts:
        if "ended" not in earlier:
            earlier["interrupted"] = True  # the sweep stopped while it ran
            _stop_leftover(earlier.get("pid"), folder)
    for run in runs:
        if (folder / run).exists():
            shutil.rmtree(folder / run)  # what an interrupted or failed attempt left
    attempt: dict[str, Any] = {"attempt": len(attempts) + 1, "started": now(), "pid": None}
    attempts.append(attempt)
    new_state = {
        "trial": folder.name,
        **identity,
        "status": "running",
        "command": command,
        "command_line": shlex.join(command),
        "attempts": attempts,
    }
    write_json(folder / TRIAL_FILE, new_state)
    return new_state, attempt


def _launch(
    command: list[str], folder: Path, attempt: Mapping[str, Any]
) -> tuple[subprocess.Popen, int, int]:
    """Start train.py with its output appended to the trial's logs, after a header line;
    the process and where this attempt's output starts in ``train.log`` and ``train.err``."""
    env = {**os.environ, "MPLBACKEND": "Agg", "PYTHONUNBUFFERED": "1"}
    # Trials share the cores: the compiled step stays on one thread unless told otherwise.
    env.setdefault(THREADS_VARIABLE, "1")
    header = f"=== attempt {attempt['attempt']} at {attempt['started']}: {shlex.join(command)}\n"
    with (folder / "train.log").open("a") as log, (folder / "train.err").open("a") as err:
        for stream in (log, err):
            stream.write(header)
            stream.flush()
        log_offset, err_offset = log.tell(), err.tell()
        proc = subprocess.Popen(
            command,
            cwd=REPO,
            env=env,
            stdout=log,
            stderr=err,
            text=True,
            preexec_fn=_die_with_parent(),
            # Its own process group: Ray's cleanup of a stopped trial's worker must not
            # kill the run while it saves and reports what it trained.
            start_new_session=True,
        )
    return proc, log_offset, err_offset


def _outcome(
    folder: Path, returncode: int, err_offset: int, runs: Sequence[str]
) -> tuple[str | None, list[dict[str, Any]]]:
    """The error of an ended attempt (None if it trained its budget) and its reports."""
    if returncode != 0:
        with (folder / "train.err").open() as f:
            f.seek(err_offset)
            return _error_text(f.read()[-4000:], returncode), []
    documents = []
    for run in runs:
        report_path = folder / run / "report.json"
        if not report_path.is_file():
            return f"train.py exited with code 0 but wrote no {report_path}", documents
        documents.append(json.loads(report_path.read_text()))
        training = documents[-1].get("training", {})
        if training.get("interrupted"):
            # On SIGINT/SIGTERM train.py saves and reports what it trained: not the budget.
            return (
                f"train.py was interrupted after {training.get('total_timesteps_trained')} "
                f"of {training.get('total_timesteps_requested')} steps"
            ), documents
    return None, documents
