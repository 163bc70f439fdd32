"""Tests for gym_suspension.envs.quarter_render (pygame side view of the quarter car)."""

from __future__ import annotations

import os
import sys

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import gymnasium as gym
import numpy as np
import pytest

import gym_suspension  # noqa: F401  (registers the env)
from gym_suspension.envs.canvas import HEIGHT, WIDTH

pytest.importorskip("pygame")

ENV_ID = "gym_suspension/QuarterCar-v0"


def make(render_mode: str | None = "rgb_array", **kwargs: object) -> gym.Env:
    return gym.make(ENV_ID, render_mode=render_mode, **kwargs)


def test_rgb_array_frame_shape_and_content() -> None:
    env = make()
    env.reset(seed=0)
    frame = env.render()
    assert isinstance(frame, np.ndarray)
    assert frame.dtype == np.uint8
    assert frame.shape == (HEIGHT, WIDTH, 3) == (400, 600, 3)
    assert frame.min() != frame.max()
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 5
    env.close()


def test_frames_change_with_steps_and_force() -> None:
    env = make()
    env.reset(seed=0)
    first = env.render()
    for _ in range(10):
        env.step(np.array([0.8], dtype=np.float32))
    second = env.render()
    assert not np.array_equal(first, second)
    env.step(np.array([-0.8], dtype=np.float32))
    third = env.render()
    assert not np.array_equal(second, third)
    env.close()


def test_body_moves_with_state() -> None:
    env = make()
    env.reset(seed=1, options={"road_seed": 3})
    rest = env.render()
    env.reset(seed=1, options={"road_seed": 3, "x0": [0.05, 0.0, 0.0, 0.0]})
    raised = env.render()
    assert rest.shape == raised.shape
    assert not np.array_equal(rest, raised)
    # Only the car differs: the road (left part of the frame) is the same.
    assert np.array_equal(rest[:, :60], raised[:, :60])
    env.close()


@pytest.mark.parametrize("obs_mode", ["state", "preview", "full", "sensors"])
def test_all_obs_modes_render(obs_mode: str) -> None:
    env = make(obs_mode=obs_mode)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frame = env.render()
    assert frame.shape == (400, 600, 3)
    env.close()


def test_preview_marks_differ_from_state_mode() -> None:
    frames = []
    for mode in ("state", "preview"):
        env = make(obs_mode=mode)
        env.reset(seed=0, options={"road_seed": 5})
        frames.append(env.render())
        env.close()
    assert not np.array_equal(frames[0], frames[1])


def test_human_mode_runs_and_close_twice() -> None:
    env = make("human")
    assert env.reset(seed=0)[0] is not None  # reset renders in human mode
    for _ in range(3):
        env.step(np.array([0.5], dtype=np.float32))
        assert env.render() is None
    env.close()
    env.close()


def test_rgb_array_close_twice_and_render_again() -> None:
    env = make()
    env.reset(seed=0)
    env.render()
    env.close()
    env.close()
    assert env.render().shape == (400, 600, 3)  # the renderer is rebuilt on demand
    env.close()


def test_render_before_reset_raises() -> None:
    env = make()
    with pytest.raises(gym.error.ResetNeeded):
        env.render()
    env.close()


def test_render_without_mode_warns_and_returns_none() -> None:
    env = make(None)
    env.reset(seed=0)
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None
    env.close()


def test_missing_pygame_raises_dependency_not_installed(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from gym_suspension.envs.quarter_render import SuspensionRenderer

    env = make()
    monkeypatch.setitem(sys.modules, "pygame", None)
    with pytest.raises(gym.error.DependencyNotInstalled, match="gym-suspension\\[render\\]"):
        SuspensionRenderer(env.unwrapped.config, "rgb_array")
    env.close()


def test_extreme_state_is_drawable() -> None:
    env = make()
    env.reset(seed=0, options={"x0": [5.0, -3.0, 0.0, 0.0]})
    frame = env.render()
    assert frame.shape == (400, 600, 3)
    env.close()
