"""``train.py --backend jax``: rejax PPO, SAC and TD3 on the JAX env, exported and scored
exactly.

One tiny two-seed PPO run (2 cars x 256 steps, 2 rollouts, a 500-step road, 1 validation
and 1 test road) in a subprocess, shared by the tests that read it, and one tiny SAC and
TD3 run each (400 steps); the option errors run in-process (they raise before anything is
compiled).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

pytest.importorskip("rejax")

REPO = Path(__file__).resolve().parents[2]
QUARTER_ID = "gym_suspension/QuarterCar-v1"
TINY = ["--n-envs", "2", "--total-timesteps", "1024", "--eval-freq", "512",
        "--eval-episodes", "1", "--final-episodes", "1", "--no-progress",
        "--hyperparams", '{"n_steps": 256, "batch_size": 128, "n_epochs": 2}',
        "--env", "road_length=100", "n_harmonics=50"]  # fmt: skip


@pytest.fixture(scope="module")
def two_seeds(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    out = tmp_path_factory.mktemp("jax_runs")
    cmd = [sys.executable, str(REPO / "train.py"), "--backend", "jax", "--seeds", "0-1",
           "--out", str(out), "--run-name", "tiny", *TINY]  # fmt: skip
    done = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-3000:]
    return [out / "tiny__0", out / "tiny__1"]


def _report(run: Path) -> dict[str, Any]:
    return json.loads((run / "report.json").read_text())


def test_each_seed_writes_a_run_with_the_exact_evaluation(two_seeds: list[Path]) -> None:
    for seed, run in enumerate(two_seeds):
        report = _report(run)
        agent = report["controllers"]["agent"]
        assert np.isfinite(agent["optimality_ratio"]["mean"]) and agent["mean_cost"]["mean"] > 0
        assert "lqr" in report["controllers"]  # the same table as an SB3 run's
        training = report["training"]
        assert (training["backend"], training["library"]) == ("jax", "rejax")
        assert training["seed"] == seed
        assert training["total_timesteps_trained"] == 1024 and training["seeds_in_call"] == 2
        assert training["compile_time_s"] > 0 and training["train_time_s"] > 0
        assert len(json.loads((run / "learning_curve.json").read_text())) == 2
        for name in ("model.npz", "final_model.npz", "report.md", "time_history.png"):
            assert (run / name).exists(), name
        config = json.loads((run / "run_config.json").read_text())
        assert config["backend"] == "jax" and config["versions"]["rejax"]
    assert (
        _report(two_seeds[0])["controllers"]["agent"]
        != _report(two_seeds[1])["controllers"]["agent"]
    )


def test_eval_only_reproduces_a_jax_run(two_seeds: list[Path]) -> None:
    run = two_seeds[0]
    cmd = [sys.executable, str(REPO / "train.py"), "--eval-only", str(run), "--no-progress"]
    done = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "reproduced" in done.stdout


def test_exported_policy_equals_the_jax_policy() -> None:
    import jax

    from training.run import jax_backend

    hp = {"n_steps": 16, "batch_size": 32, "n_epochs": 1, "policy_kwargs": {"log_std_init": -2.0}}
    algo = jax_backend.make_algo(QUARTER_ID, {"road_length": 100.0, "n_harmonics": 50}, 2, hp,
                                 norm_obs=True)  # fmt: skip
    ts = algo.train_iteration(algo.init_state(jax.random.PRNGKey(0)))
    ts = ts.replace(obs_rms_state=ts.obs_rms_state.replace(mean=ts.obs_rms_state.mean + 0.1))
    obs = np.random.default_rng(0).normal(size=(50, 4)).astype(np.float32) * 3
    normalised = algo.normalize_obs(ts.obs_rms_state, obs)
    expected = algo.actor.apply(ts.actor_ts.params, normalised, method="mean")
    policy = jax_backend.NumpyPolicy(jax_backend.flatten(jax_backend._policy_snapshot(ts)))
    actions, _ = policy.predict(obs)
    np.testing.assert_allclose(actions, np.asarray(expected), rtol=1e-5, atol=1e-6)
    single, state = policy.predict(obs[0], state="s", deterministic=True)
    assert single.shape == (1,) and state == "s"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--algo", "sac", "--hyperparams", '{"use_sde": true}'], "no rejax equivalent"),
        (["--algo", "sac", "--hyperparams", '{"ent_coef": "auto_x"}'], "ent_coef must be"),
        (["--algo", "td3", "--hyperparams", '{"replay_buffer_kwargs": {}}'], "no rejax equivalent"),
        (["--env", "bump_stops=true"], "bump_stops"),
        (["--env", "tire_contact=unilateral"], "tire_contact"),
        (["--env", 'param_ranges={"m_s": [250, 300]}'], "param_ranges"),
        (["--hyperparams", '{"use_sde": true}'], "no rejax equivalent"),
        (["--hyperparams", '{"batch_size": 100}'], "must divide"),
        (["--seeds", "0-x"], "--seeds"),
    ],
)
def test_unsupported_options_are_clear_errors(
    extra: list[str], message: str, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    sys.path.insert(0, str(REPO))
    import train

    assert train.main(["--backend", "jax", "--out", str(tmp_path), *extra]) == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize("n", [1, 7, 1000, 16384])
def test_fast_permutation_equals_jax_permutation(n: int) -> None:
    import jax

    from training.run.jax_shuffle import permutation

    for seed in range(20):
        key = jax.random.PRNGKey(seed)
        expected = np.asarray(jax.random.permutation(key, n))
        np.testing.assert_array_equal(
            np.asarray(jax.jit(permutation, static_argnums=1)(key, n)), expected
        )


# SAC on the semi-active damper under a force demand (the suite's quarter-semi-active-force
# task), TD3 on the active quarter car.
OFF_POLICY_ENVS = {"sac": ['actuator="semi_active"', 'damper_command="force"'], "td3": []}


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_off_policy_run_writes_the_exact_evaluation(algo: str, tmp_path: Path) -> None:
    hp = '{"learning_starts": 100, "buffer_size": 1000, "batch_size": 32}'
    cmd = [sys.executable, str(REPO / "train.py"), "--backend", "jax", "--algo", algo,
           "--env-id", QUARTER_ID, "--n-envs", "2", "--total-timesteps", "400",
           "--eval-freq", "200", "--eval-episodes", "1", "--final-episodes", "1",
           "--no-progress", "--hyperparams", hp, "--env", "road_length=100", "n_harmonics=50",
           *OFF_POLICY_ENVS[algo], "--out", str(tmp_path), "--run-name", "tiny"]  # fmt: skip
    done = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    run = next(tmp_path.glob("tiny*"))
    report = _report(run)
    assert np.isfinite(report["controllers"]["agent"]["optimality_ratio"]["mean"])
    training = report["training"]
    assert (training["algo"], training["backend"]) == (algo, "jax")
    # 2 cars x train_freq steps per round: whole rounds covering 400 steps.
    freq = {"sac": 4, "td3": 16}[algo]
    assert training["total_timesteps_trained"] == -(-400 // (2 * freq)) * 2 * freq
    assert len(json.loads((run / "learning_curve.json").read_text())) == 2
    assert (run / "model.npz").exists()
    if OFF_POLICY_ENVS[algo]:  # scored against the semi-active laws and references
        agent = report["controllers"]["agent"]
        assert {"skyhook_continuous", "clipped_lqr"} <= set(report["controllers"])
        assert np.isfinite(agent["sa_best_ratio"]["mean"])
        config = json.loads((run / "run_config.json").read_text())
        assert config["env_kwargs"]["damper_command"] == "force"


@pytest.mark.parametrize("algo", ["sac", "td3"])
def test_exported_off_policy_equals_the_jax_policy(algo: str) -> None:
    import jax
    import jax.numpy as jnp

    from training.run import jax_backend

    hp = {"buffer_size": 64, "policy_kwargs": {"net_arch": [16, 8]}}
    made = jax_backend.make_algo(QUARTER_ID, {"road_length": 100.0, "n_harmonics": 50}, 2, hp,
                                 norm_obs=True, algo=algo)  # fmt: skip
    ts = made.init_state(jax.random.PRNGKey(0))
    ts = ts.replace(obs_rms_state=ts.obs_rms_state.replace(mean=ts.obs_rms_state.mean + 0.1))
    obs = np.random.default_rng(0).normal(size=(50, 4)).astype(np.float32) * 3
    normalised = made.normalize_obs(ts.obs_rms_state, obs)
    if algo == "sac":  # the squashed mean: SB3's deterministic action

        def mean(module: Any, x: jax.Array) -> jax.Array:
            return jnp.tanh(module.action_mean(module.features(x)))

        expected = made.actor.apply(ts.actor_ts.params, normalised, method=mean)
    else:
        expected = made.actor.apply(ts.actor_ts.params, normalised)
    snapshot = jax_backend.flatten(jax_backend._policy_snapshot(ts))
    policy = jax_backend.NumpyPolicy(snapshot, "relu", head=jax_backend.HEADS[algo])
    np.testing.assert_allclose(policy.predict(obs)[0], np.asarray(expected), rtol=1e-5, atol=1e-6)


def test_the_eigen_pool_flag_is_added_once_and_never_over_the_users() -> None:
    from training.run.jax_options import EIGEN_FLAG, avoid_cpu_pool_hang

    environ: dict[str, str] = {}
    avoid_cpu_pool_hang(environ)
    assert environ["XLA_FLAGS"] == EIGEN_FLAG
    avoid_cpu_pool_hang(environ)
    assert environ["XLA_FLAGS"] == EIGEN_FLAG  # not twice
    environ = {"XLA_FLAGS": "--xla_force_host_platform_device_count=2"}
    avoid_cpu_pool_hang(environ)
    assert environ["XLA_FLAGS"] == f"--xla_force_host_platform_device_count=2 {EIGEN_FLAG}"
    environ = {"XLA_FLAGS": "--xla_cpu_multi_thread_eigen=true"}  # the user's choice stays
    avoid_cpu_pool_hang(environ)
    assert environ["XLA_FLAGS"] == "--xla_cpu_multi_thread_eigen=true"
