"""Tests for gym_suspension.envs.render (pygame side view of the vehicle family)."""

from __future__ import annotations

import os
import pickle
import sys
from types import SimpleNamespace

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.utils.passive_env_checker import env_render_passive_checker
from gymnasium.wrappers.common import PassiveEnvChecker

import gym_suspension
from gym_suspension.envs.canvas import BODY, HEIGHT, PULL_DOWN, PUSH_UP, V_SCALE, WIDTH
from gym_suspension.envs.env import FullCarEnv, HalfCarEnv, TrackedVehicleEnv
from gym_suspension.envs.render import PANEL_X, VehicleGeometry

pytest.importorskip("pygame")

IDS = list(gym_suspension.VEHICLE_ENV_IDS.values())
SHORT = {"road_length": 30.0}


def make(env_id: str, render_mode: str | None = "rgb_array", **kwargs: object) -> gym.Env:
    return gym.make(env_id, render_mode=render_mode, **{**SHORT, **kwargs})


def side_width(env: gym.Env) -> int:
    """Columns of the side view (the full car's axle panels are right of it)."""
    return PANEL_X if env.unwrapped.vehicle.n_tracks > 1 else WIDTH


def mask(frame: np.ndarray, colour: tuple[int, int, int]) -> np.ndarray:
    return np.all(frame == np.array(colour, dtype=np.uint8), axis=-1)


@pytest.mark.parametrize("env_id", IDS)
def test_rgb_array_frame_shape_and_content(env_id: str) -> None:
    env = make(env_id)
    env.reset(seed=0)
    frame = env.render()
    assert isinstance(frame, np.ndarray)
    assert frame.dtype == np.uint8
    assert frame.shape == (HEIGHT, WIDTH, 3) == (400, 600, 3)
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 5
    assert mask(frame, BODY).sum() > 1000  # the body is drawn
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_frames_change_as_the_vehicle_moves(env_id: str) -> None:
    env = make(env_id)
    env.reset(seed=0)
    m = env.unwrapped.vehicle.n_inputs
    first = env.render()
    for _ in range(5):
        env.step(np.zeros(m, np.float32))
    second = env.render()
    assert not np.array_equal(first, second)  # the road moves, the body follows
    env.step(np.full(m, 0.7, np.float32))
    third = env.render()
    assert not np.array_equal(second, third)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_force_arrows_green_up_red_down_at_their_station(env_id: str) -> None:
    env = make(env_id)
    env.reset(seed=0)
    env.render()
    renderer = env.unwrapped._renderer
    m = env.unwrapped.vehicle.n_inputs
    w = side_width(env)
    # Without force there is no arrow anywhere.
    env.step(np.zeros(m, np.float32))
    frame = env.render()
    assert not mask(frame, PUSH_UP).any() and not mask(frame, PULL_DOWN).any()
    for j in renderer.side:
        tops = {}
        for sign, colour, other in ((1.0, PUSH_UP, PULL_DOWN), (-1.0, PULL_DOWN, PUSH_UP)):
            env.reset(seed=0)
            action = np.zeros(m, np.float32)
            action[j] = sign
            env.step(action)
            frame = env.render()[:, :w]
            x = int(round(renderer.station_x[j]))
            strip = mask(frame[:, x - 2 : x + 3], colour)
            assert strip.sum() > 100, (j, sign)  # the arrow's shaft at the station
            assert mask(frame, colour).sum() == mask(frame[:, x - 12 : x + 13], colour).sum()
            assert not mask(frame, other).any()
            rows = np.flatnonzero(strip.any(axis=1))
            tops[sign] = (rows.min(), rows.max())
        # Up: the green arrow reaches well above where the red one starts (the body's middle).
        assert tops[1.0][0] < tops[-1.0][0] - 40
        assert tops[1.0][1] < tops[-1.0][1] - 40
    env.close()


def test_full_car_axle_panels_show_the_right_wheels_forces() -> None:
    env = make("gym_suspension/FullCar-v0")
    env.reset(seed=0)
    names = env.unwrapped.vehicle.inputs
    panels = slice(PANEL_X, WIDTH)
    for name in ("front_right", "rear_right"):
        action = np.zeros(4, np.float32)
        action[names.index(name)] = 1.0
        env.reset(seed=0)
        env.step(action)
        frame = env.render()
        assert mask(frame[:, panels], PUSH_UP).sum() > 30
        assert not mask(frame[:, :PANEL_X], PUSH_UP).any()  # not a left wheel: no side arrow
        env.step(-action)
        frame = env.render()
        assert mask(frame[:, panels], PULL_DOWN).sum() > 30
        assert not mask(frame, PUSH_UP).any()
    env.close()


def body_edge_tops(frame: np.ndarray, width: int) -> tuple[int, int]:
    """Top row of the body at its rear (left) and front (right) end in the side view."""
    body = mask(frame[:, :width], BODY)
    cols = np.flatnonzero(body.any(axis=0))
    left, right = cols.min() + 5, cols.max() - 5
    return int(np.flatnonzero(body[:, left]).min()), int(np.flatnonzero(body[:, right]).min())


PITCHED = [i for i in IDS if i != gym_suspension.VEHICLE_ENV_IDS["quarter"]]


@pytest.mark.parametrize("env_id", PITCHED)
def test_body_is_drawn_pitched(env_id: str) -> None:
    env = make(env_id)
    env.reset(seed=0)
    v = env.unwrapped.vehicle
    w = side_width(env)
    tops = {}
    for pitch in (0.0, 0.01, -0.01):
        x0 = np.zeros(v.n_states)
        x0[v.states.index("pitch")] = pitch  # nose up for pitch > 0
        env.reset(seed=0, options={"x0": x0})
        tops[pitch] = body_edge_tops(env.render(), w)
    rear, front = tops[0.0]
    assert abs(rear - front) <= 2  # level
    rear, front = tops[0.01]
    assert front < rear - 20  # nose up: the front (right) end is higher on screen
    rear, front = tops[-0.01]
    assert front > rear + 20
    env.close()


def test_full_car_roll_tilts_the_axle_panels() -> None:
    env = make("gym_suspension/FullCar-v0")
    env.reset(seed=0)
    v = env.unwrapped.vehicle
    frames = {}
    for roll in (0.0, 0.04):
        x0 = np.zeros(v.n_states)
        x0[v.states.index("roll")] = roll  # left side up
        env.reset(seed=0, options={"x0": x0})
        frames[roll] = env.render()
    # The panel bodies tilt: left end (screen left, vehicle left) higher than the right one.
    for roll, frame in frames.items():
        body = mask(frame[:, PANEL_X:], BODY)
        cols = np.flatnonzero(body.any(axis=0))
        left, right = cols.min() + 5, cols.max() - 5
        top_left = np.flatnonzero(body[:, left]).min()
        top_right = np.flatnonzero(body[:, right]).min()
        if roll == 0.0:
            assert abs(top_left - top_right) <= 2
        else:
            assert top_left < top_right - 15
    # The side view shows the left track: roll raises the whole left side.
    assert body_edge_tops(frames[0.04], PANEL_X)[0] < body_edge_tops(frames[0.0], PANEL_X)[0]
    env.close()


@pytest.mark.parametrize("cls", [HalfCarEnv, FullCarEnv, TrackedVehicleEnv])
def test_bad_render_mode_raises_listing_the_modes(cls: type) -> None:
    with pytest.raises(ValueError, match=r"render_mode must be None or one of \['rgb_array'"):
        cls(render_mode="ascii")


@pytest.mark.parametrize("env_id", IDS)
def test_both_env_checkers_pass_with_rgb_array(env_id: str) -> None:
    env = make(env_id)
    check_env(env.unwrapped)  # with its render check
    env_render_passive_checker(env.unwrapped)
    # The ids register with the checker off (speed): wrap it by hand, as gym.make would.
    checked = PassiveEnvChecker(make(env_id).unwrapped)
    checked.reset(seed=0)
    checked.step(checked.action_space.sample())
    assert checked.render().shape == (400, 600, 3)  # the first render runs the render check
    checked.close()
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_human_mode_draws_after_reset_and_step_and_closes(env_id: str) -> None:
    env = make(env_id, "human")
    env.reset(seed=0)
    renderer = env.unwrapped._renderer
    assert renderer is not None and renderer.window is not None  # reset drew
    assert "step" not in env.unwrapped.__dict__  # the drawing step method, not the kernel
    for _ in range(3):
        env.step(env.action_space.sample())
        assert env.render() is None
    env.close()
    assert env.unwrapped._renderer is None
    env.close()


def test_semi_active_human_mode_steps_and_draws() -> None:
    env = make("gym_suspension/HalfCar-v0", "human", actuator="semi_active")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.ones(2, np.float32))
    assert "damping" in info
    env.close()


def test_no_render_mode_keeps_the_fast_step_and_warns() -> None:
    env = make("gym_suspension/HalfCar-v0", None)
    env.reset(seed=0)
    unwrapped = env.unwrapped
    assert unwrapped.__dict__["step"] is unwrapped._kernel  # nothing added to step()
    with pytest.warns(UserWarning, match="render_mode"):
        assert env.render() is None
    assert unwrapped._renderer is None
    env.close()


def test_render_before_reset_raises() -> None:
    env = make("gym_suspension/TrackedVehicle-v0")
    with pytest.raises(gym.error.ResetNeeded):
        env.render()
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_pickle_drops_the_renderer_and_renders_the_same(env_id: str) -> None:
    env = make(env_id)
    env.reset(seed=2)
    for _ in range(4):
        env.step(env.action_space.sample())
    frame = env.render()
    assert env.unwrapped._renderer is not None
    clone = pickle.loads(pickle.dumps(env.unwrapped))
    assert clone._renderer is None
    np.testing.assert_array_equal(clone.render(), frame)
    clone.close()
    env.close()


def test_close_twice_and_render_again() -> None:
    env = make("gym_suspension/FullCar-v0")
    env.reset(seed=0)
    env.render()
    env.close()
    env.close()
    assert env.render().shape == (400, 600, 3)  # the renderer is rebuilt on demand
    env.close()


@pytest.mark.parametrize("obs_mode", ["state", "preview", "full", "sensors"])
@pytest.mark.parametrize("actuator", ["ideal", "lag", "semi_active"])
def test_every_obs_mode_and_actuator_renders(obs_mode: str, actuator: str) -> None:
    env = make("gym_suspension/FullCar-v0", obs_mode=obs_mode, actuator=actuator)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    assert env.render().shape == (400, 600, 3)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_extreme_state_is_drawable(env_id: str) -> None:
    env = make(env_id)
    env.reset(seed=0)
    x0 = np.full(env.unwrapped.vehicle.n_states, 5.0)
    x0[1::2] = -3.0
    env.reset(seed=0, options={"x0": x0})
    assert env.render().shape == (400, 600, 3)
    env.close()


def test_the_quarter_cars_deflections_place_its_body_and_wheel() -> None:
    """QuarterCar-v1's states are deflections: a suspension deflection lifts the body alone,
    a tyre deflection the wheel and the body, each by V_SCALE px per metre."""
    env = make(gym_suspension.VEHICLE_ENV_IDS["quarter"])
    env.reset(seed=0)
    w = side_width(env)
    tops = {}
    for name, x0 in (
        ("rest", [0.0, 0, 0, 0]),
        ("susp", [0.01, 0, 0, 0]),
        ("tire", [0, 0.01, 0, 0]),
    ):
        env.reset(seed=0, options={"x0": np.array(x0)})
        frame = env.render()
        renderer = env.unwrapped._renderer
        tops[name] = body_edge_tops(frame, w)
        wheel = renderer.wheel_heights(
            env.unwrapped.state, renderer.road_under(env.unwrapped.road, 0.0)
        )
        assert wheel[0] == pytest.approx(x0[1] + env.unwrapped.road.height(0.0, 0))
    lift = 0.01 * V_SCALE
    for name in ("susp", "tire"):
        for rest, moved in zip(tops["rest"], tops[name], strict=True):
            assert rest - moved == pytest.approx(lift, abs=2)  # up on screen: smaller rows
    env.close()


def test_a_vehicle_it_cannot_place_is_refused_clearly() -> None:
    stub = SimpleNamespace(name="stub", states=("a", "a_vel"), n_inputs=2)
    with pytest.raises(ValueError, match="cannot place it"):
        VehicleGeometry(stub)  # type: ignore[arg-type]


def test_missing_pygame_raises_dependency_not_installed(monkeypatch: pytest.MonkeyPatch) -> None:
    env = make("gym_suspension/HalfCar-v0")
    env.reset(seed=0)
    monkeypatch.setitem(sys.modules, "pygame", None)
    with pytest.raises(gym.error.DependencyNotInstalled, match="gym-suspension\\[render\\]"):
        env.render()
    env.close()
