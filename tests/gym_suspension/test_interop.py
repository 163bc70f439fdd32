"""Outside tools that build or wrap the env by id: what a new user meets first.

Every test runs every vehicle's first id (those of what the registration decides, every
version too), made with Gymnasium's default wrappers (the passive env checker and order
enforcing) as a user's ``gym.make(id)`` gives them.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.wrappers import OrderEnforcing, PassiveEnvChecker, RecordVideo, TimeAwareObservation

import gym_suspension

IDS = [gym_suspension.ENV_ID, *gym_suspension.VEHICLE_ENV_IDS.values()]
VERSIONED_IDS = [*IDS, *(i for i in gym_suspension.FAMILY_ENV_IDS if i not in IDS)]
"""With the vehicles' later versions (the same classes, other registered defaults): in the
tests of what the registration decides (wrappers, spec, remaking, vector modes) only."""
SHORT = {"road_length": 30.0}  # 150 steps


def run_episode(env: gym.Env) -> tuple[int, bool, np.ndarray]:
    """Steps of one episode of zero actions from reset, whether it truncated, the last obs."""
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    steps = 0
    while True:
        obs, _, terminated, truncated, _ = env.step(action)
        steps += 1
        if terminated or truncated:
            return steps, truncated, obs


def wrapper_types(env: gym.Env) -> list[type]:
    """The classes of the wrappers around ``env.unwrapped``, outermost first."""
    types = []
    while isinstance(env, gym.Wrapper):
        types.append(type(env))
        env = env.env
    return types


@pytest.mark.parametrize("env_id", VERSIONED_IDS)
def test_make_applies_gymnasiums_default_wrappers_and_no_time_limit(env_id: str) -> None:
    env = gym.make(env_id, **SHORT)
    assert wrapper_types(env) == [OrderEnforcing, PassiveEnvChecker]
    with pytest.raises(gym.error.ResetNeeded):
        env.step(env.action_space.sample())  # the order-enforcing wrapper's refusal
    steps, truncated, _ = run_episode(env)
    assert steps == 150 and truncated
    # After the end of its road the env itself refuses to step, through the wrappers.
    with pytest.raises(gym.error.ResetNeeded, match="end of the road"):
        env.step(env.action_space.sample())
    env.reset(seed=1)
    env.step(env.action_space.sample())


@pytest.mark.parametrize("env_id", VERSIONED_IDS)
def test_spec_states_the_configured_episode_length_without_a_time_limit(env_id: str) -> None:
    env = gym.make(env_id)
    assert env.spec is not None and env.spec.max_episode_steps == 2000
    assert not isinstance(env, gym.wrappers.TimeLimit)  # the env truncates by itself
    assert env.spec.order_enforce and not env.spec.disable_env_checker
    longer = gym.make(env_id, road_length=800.0)
    assert longer.spec.max_episode_steps == longer.unwrapped.n_episode_steps == 4000
    # The registry's spec adds no TimeLimit that would cut a longer road short.
    assert gym.spec(env_id).max_episode_steps is None


@pytest.mark.parametrize("env_id", IDS)
def test_time_aware_observation_runs_a_whole_longer_episode(env_id: str) -> None:
    env = TimeAwareObservation(gym.make(env_id, road_length=800.0))
    obs, _ = env.reset(seed=0)
    assert obs.shape == (env.unwrapped.observation_space.shape[0] + 1,) and obs[-1] == 0.0
    steps, truncated, obs = run_episode(env)
    assert steps == 4000 and truncated and obs[-1] == 4000.0


@pytest.mark.parametrize("env_id", VERSIONED_IDS)
def test_remaking_from_the_env_spec_gives_the_same_configuration(env_id: str) -> None:
    env = gym.make(env_id, road_length=600.0)
    again = gym.make(env.spec)
    assert again.unwrapped.road_length == 600.0
    assert again.unwrapped.config.cost_weights == env.unwrapped.config.cost_weights
    assert again.spec.max_episode_steps == 3000
    # The spec carries the road's own length, so the remade env gets a TimeLimit that ends
    # with the road (never earlier), over Gymnasium's two default wrappers.
    assert wrapper_types(again) == [gym.wrappers.TimeLimit, OrderEnforcing, PassiveEnvChecker]
    assert again.env.env.env is again.unwrapped


@pytest.mark.parametrize("env_id", VERSIONED_IDS)
def test_unknown_keyword_is_worded_as_python_words_it(env_id: str) -> None:
    # TorchRL and others parse this wording to drop arguments an env does not take.
    with pytest.raises(TypeError, match=r"got an unexpected keyword argument 'frameskip'"):
        gym.make(env_id, frameskip=4)


# One later version (its registered defaults pickled into the async workers): they share
# their first version's classes, and the vector modes cost ~1 s per id.
@pytest.mark.parametrize("env_id", VERSIONED_IDS[: len(IDS) + 1])
@pytest.mark.parametrize("mode", ["sync", "async"])
def test_gymnasium_vector_modes_step_past_an_autoreset(env_id: str, mode: str) -> None:
    # Both modes build each sub-env with gym.make, so with the default wrappers.
    venv = gym.make_vec(env_id, num_envs=2, vectorization_mode=mode, **SHORT)
    try:
        venv.reset(seed=0)
        truncations = 0
        for _ in range(152):  # the 150-step episode, its autoreset step, one more
            *_, truncated, _ = venv.step(venv.action_space.sample())
            truncations += int(truncated.sum())
        assert truncations == 2
    finally:
        venv.close()


@pytest.mark.parametrize("env_id", IDS)
def test_record_video_writes_an_episode(env_id: str, tmp_path: Path) -> None:
    pytest.importorskip("moviepy")
    pytest.importorskip("pygame")
    env = gym.make(env_id, render_mode="rgb_array", road_length=10.0)  # 50 frames
    env = RecordVideo(
        env, str(tmp_path / "videos"), episode_trigger=lambda _: True, disable_logger=True
    )
    run_episode(env)
    env.close()
    assert [p.suffix for p in (tmp_path / "videos").iterdir()] == [".mp4"]


@pytest.mark.parametrize("env_id", IDS)
def test_torchrl_gym_env_builds_and_steps_the_env_by_id(env_id: str) -> None:
    from torchrl.envs.libs.gym import GymEnv
    from torchrl.envs.utils import check_env_specs

    env = GymEnv(env_id)  # passes frameskip, which the env must refuse clearly
    check_env_specs(env)
    rollout = env.rollout(10)
    n_obs = gym.spec(env_id).make().observation_space.shape[0]
    assert rollout["next", "observation"].shape == (10, n_obs)
    assert bool(rollout["next", "reward"].lt(0).all())  # reward = -scale * cost < 0


# ----- skrl -------------------------------------------------------------------------------
def skrl_models(env: object) -> dict[str, object]:
    """A tiny Gaussian policy and value network for skrl's PPO (8 tanh units each)."""
    import torch
    from skrl.models.torch import DeterministicMixin, GaussianMixin, Model
    from torch import nn

    spaces = {"observation_space": env.observation_space, "action_space": env.action_space,
              "device": env.device}  # fmt: skip

    def mlp(n_in: int, n_out: int) -> nn.Module:
        return nn.Sequential(nn.Linear(n_in, 8), nn.Tanh(), nn.Linear(8, n_out))

    class Policy(GaussianMixin, Model):
        def __init__(self) -> None:
            Model.__init__(self, **spaces)
            GaussianMixin.__init__(self, clip_actions=True)
            self.net = mlp(self.num_observations, self.num_actions)
            self.log_std = nn.Parameter(torch.zeros(self.num_actions))

        def compute(self, inputs: dict, role: str = "") -> tuple:
            return self.net(inputs["observations"]), {"log_std": self.log_std}

    class Value(DeterministicMixin, Model):
        def __init__(self) -> None:
            Model.__init__(self, **spaces)
            DeterministicMixin.__init__(self)
            self.net = mlp(self.num_observations, 1)

        def compute(self, inputs: dict, role: str = "") -> tuple:
            return self.net(inputs["observations"]), {}

    return {"policy": Policy(), "value": Value()}


@pytest.mark.parametrize("env_id", IDS)
def test_skrl_wraps_the_made_env_and_ppo_trains_past_an_episode(
    env_id: str, tmp_path: Path
) -> None:
    pytest.importorskip("skrl")
    import torch
    from skrl.agents.torch.ppo import PPO, PPO_CFG
    from skrl.envs.wrappers.torch import wrap_env
    from skrl.memories.torch import RandomMemory
    from skrl.trainers.torch import SequentialTrainer

    # "auto" picks the wrapper from the classes of the made env (Gymnasium's wrappers).
    env = wrap_env(gym.make(env_id), wrapper="auto", verbose=False)
    assert type(env).__name__ == "GymnasiumWrapper"
    models = skrl_models(env)
    cfg = PPO_CFG(rollouts=64, learning_epochs=2, mini_batches=2)
    cfg.experiment.directory = str(tmp_path)
    cfg.experiment.write_interval = cfg.experiment.checkpoint_interval = 0  # no files
    memory = RandomMemory(memory_size=cfg.rollouts, num_envs=env.num_envs, device=env.device)
    agent = PPO(models=models, memory=memory, observation_space=env.observation_space,
                action_space=env.action_space, device=env.device, cfg=cfg)  # fmt: skip
    before = [p.detach().clone() for p in models["policy"].parameters()]
    steps = env.unwrapped.n_episode_steps + 48  # through the truncation and skrl's reset
    # skrl would otherwise keep the env alive until exit to close it from an atexit hook.
    trainer_cfg = {"timesteps": steps, "headless": True, "disable_progressbar": True,
                   "close_environment_at_exit": False}  # fmt: skip
    SequentialTrainer(env=env, agents=agent, cfg=trainer_cfg).train()
    env.close()
    assert env.unwrapped.step_index == 48  # reset once, at the end of the road
    after = list(models["policy"].parameters())
    assert any(not torch.equal(a, b) for a, b in zip(before, after, strict=True))


@pytest.mark.parametrize("env_id", IDS)
def test_tianshou_collects_whole_episodes_and_ppo_updates(env_id: str) -> None:
    """Tianshou 2's DummyVectorEnv, Collector and PPO on two made envs: four whole
    episodes of 50 steps, two updates that change the actor."""
    pytest.importorskip("tianshou")
    import torch
    from tianshou.algorithm import PPO
    from tianshou.algorithm.modelfree.reinforce import ProbabilisticActorPolicy
    from tianshou.algorithm.optim import AdamOptimizerFactory
    from tianshou.data import Collector, VectorReplayBuffer
    from tianshou.env import DummyVectorEnv
    from tianshou.trainer import OnPolicyTrainerParams
    from tianshou.utils.net.common import Net
    from tianshou.utils.net.continuous import ContinuousActorProbabilistic, ContinuousCritic
    from torch.distributions import Independent, Normal

    def make() -> gym.Env:
        return gym.make(env_id, road_length=10.0)  # 50 steps

    envs = DummyVectorEnv([make, make])
    env = make()
    obs_shape, act_shape = env.observation_space.shape, env.action_space.shape
    torch.manual_seed(0)
    actor = ContinuousActorProbabilistic(
        preprocess_net=Net(state_shape=obs_shape, hidden_sizes=(16,)), action_shape=act_shape,
        unbounded=True,
    )  # fmt: skip
    critic = ContinuousCritic(preprocess_net=Net(state_shape=obs_shape, hidden_sizes=(16,)))
    policy = ProbabilisticActorPolicy(
        actor=actor, dist_fn=lambda loc_scale: Independent(Normal(*loc_scale), 1),
        action_space=env.action_space, action_scaling=False,  # the env clips to [-1, 1]
    )  # fmt: skip
    algorithm = PPO(policy=policy, critic=critic, optim=AdamOptimizerFactory(lr=1e-3))
    collector = Collector(algorithm, envs, VectorReplayBuffer(200, 2))
    before = [p.detach().clone() for p in actor.parameters()]
    stats = algorithm.run_training(OnPolicyTrainerParams(
        training_collector=collector, max_epochs=1, epoch_num_steps=200,
        collection_step_num_env_steps=100, batch_size=50, show_progress=False, verbose=False,
    ))  # fmt: skip
    envs.close()
    assert stats.train_step == 200 and stats.train_episode == 4 and stats.update_step == 2
    assert any(not torch.equal(a, b) for a, b in zip(before, actor.parameters(), strict=True))
