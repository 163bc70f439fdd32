"""Write the docs' generated pages: an env card per registered id, and the leaderboard.

Run by ``docs/conf.py`` at every build (and runnable alone: ``python docs/_scripts/gen_pages.py``).
Like Gymnasium's ``docs/_scripts/gen_mds.py``, each card is made from the env class's
docstring (its ``## Description``, ``## Action Space``, ... sections; a section the class
does not have comes from the module docstring of the vehicle family's envs), with the
spaces read from ``gym.make`` of the id and one frame of ``render_mode="rgb_array"``.
The leaderboard page is the suite's task table and ``results/leaderboard/leaderboard.md``,
which ``python sweep.py --aggregate results/leaderboard`` writes.
"""

from __future__ import annotations

import importlib
import inspect
import io
import json
import re
import sys
import warnings
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
ENVS = DOCS / "envs"
LEADERBOARD = ROOT / "results" / "leaderboard"
GENERATED = ("envs/", "leaderboard.md")
"""Pages this script writes (relative to docs/; git ignores them)."""

SECTIONS = ("Description", "Action Space", "Observation Space", "Rewards", "Starting State",
            "Episode End", "Arguments", "Vectorized environment", "Version History")  # fmt: skip
OBS_MODES = ("state", "preview", "full", "sensors")
FAMILY_MODULE = "gym_suspension.envs.env"
JAX_NOTE = """The pure-JAX twin of `{twin}` (the `jax` extra): the same configuration keywords,
observation modes, exact step, cost and reward, written in `jax.numpy` so that a training
loop can `jax.jit` and `jax.vmap` it whole. Observations and rewards are jax arrays. The JAX
envs do not render, and refuse what is not ported (bump stops, `tire_contact="unilateral"`,
`param_ranges`, road scenarios, `cost_weighting`, roads whose length is not a whole number
of steps) with a `ValueError` that says so."""


def write(path: Path, content: str | bytes) -> None:
    """Write ``content`` unless the file holds it already (so Sphinx rereads only changes)."""
    data = content.encode() if isinstance(content, str) else content
    if not path.is_file() or path.read_bytes() != data:
        path.write_bytes(data)


def env_ids() -> list[str]:
    import gymnasium as gym

    import gym_suspension  # noqa: F401  (registers the ids)

    return [i for i in gym.registry if i.startswith("gym_suspension/")]


def slug(env_id: str) -> str:
    return env_id.split("/", 1)[1].lower()


def rst_to_markdown(text: str) -> str:
    """The docstrings' reST bits in Markdown: roles as code, ``::`` blocks as fences."""
    text = re.sub(r":[a-z]+:`~?([^`]+)`", lambda m: f"`{m.group(1).split('.')[-1]}`", text)
    text = text.replace("``", "`")
    lines, out, block = text.splitlines(), [], False
    for line in lines:
        if block and line.strip() and not line.startswith("    "):
            out.append("```")
            block = False
        if line.rstrip().endswith("::") and not block:
            out += [line.rstrip()[:-1], "", "```text"]
            block = True
            continue
        out.append(line[4:] if block else line)
    if block:
        out.append("```")
    return "\n".join(out)


def sections(doc: str | None) -> dict[str, str]:
    """``## Heading`` sections of a docstring, by heading (the text before them: ``""``)."""
    parts = re.split(r"^## (.+)$", inspect.cleandoc(doc or ""), flags=re.MULTILINE)
    found = {"": parts[0].strip()}
    for heading, body in zip(parts[1::2], parts[2::2], strict=True):
        found[heading.strip()] = body.strip()
    return found


def env_class(env_id: str) -> type:
    import gymnasium as gym

    module, name = gym.registry[env_id].entry_point.split(":")
    return getattr(importlib.import_module(module), name)


def numpy_twin(env_id: str) -> str | None:
    """``gym_suspension/HalfCar-v1`` for ``gym_suspension/HalfCarJax-v1``; None for numpy ids."""
    if "Jax-" not in env_id:
        return None
    twin = re.sub(r"Jax-(v\d+)$", r"-\1", env_id)
    return "gym_suspension/QuarterCar-v1" if twin.endswith("QuarterCar-v0") else twin


def image_id(env_id: str) -> str:
    """The numpy id whose frame the card shows: a vehicle's later versions draw as its first."""
    from gym_suspension.vehicles.registry import VEHICLES, vehicle_of_env_id

    numpy_id = numpy_twin(env_id) or env_id
    vehicle = vehicle_of_env_id(numpy_id)
    return VEHICLES[vehicle].env_id if vehicle is not None else numpy_id


def jax_version_history(env_id: str, twin: str) -> str:
    """A JAX card's version history: v0, then each later version's defaults as its twin's."""
    lines = ["* v0: initial release."]
    if not env_id.endswith("-v0"):
        version = env_id.rsplit("-", 1)[1]
        lines.insert(0, f"* {version}: the default keywords of `{twin}`.")
    return "\n".join(lines)


def registered_defaults(env_id: str) -> list[str]:
    """The card's line of the keywords an id's registration sets, if any."""
    import gymnasium as gym

    kwargs = gym.registry[env_id].kwargs
    if not kwargs:
        return []
    cells = ", ".join(f"`{k}={v!r}`" for k, v in kwargs.items())
    return [f"Registered defaults (what this version changes): {cells}.", ""]


def card_sections(env_id: str) -> dict[str, str]:
    """The card's sections: the class's, then the module's where the class has none."""
    twin = numpy_twin(env_id)
    cls = env_class(twin or env_id)
    found = sections(cls.__doc__)
    module = sections(sys.modules[cls.__module__].__doc__)
    family = sections(importlib.import_module(FAMILY_MODULE).__doc__)
    merged = {h: found.get(h) or module.get(h) or family.get(h, "") for h in SECTIONS}
    if twin is not None:
        merged["Description"] = JAX_NOTE.format(twin=twin) + "\n\n" + merged["Description"]
        merged["Vectorized environment"] = (
            f'`gym.make_vec("{env_id}", num_envs=n, vectorization_mode="vector_entry_point")` '
            "gives Gymnasium's `FunctionalJaxVectorEnv` (next-step autoreset)."
        )
        merged["Version History"] = jax_version_history(env_id, twin)
    return {h: rst_to_markdown(b) for h, b in merged.items() if b}


def make_env(env_id: str, **kwargs: Any) -> Any:
    import gymnasium as gym

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # QuarterCar-v0 tells that v1 exists
        return gym.make(env_id, **kwargs)


def space_rows(env_id: str) -> list[tuple[str, tuple[int, ...], tuple[int, ...]]]:
    """(obs_mode, observation shape, action shape) of the id (20 harmonics)."""
    rows = []
    for mode in OBS_MODES:
        env = make_env(env_id, obs_mode=mode, road_length=40.0, n_harmonics=20)
        rows.append((mode, env.observation_space.shape, env.action_space.shape))
        env.close()
    return rows


def write_frame(env_id: str, path: Path) -> None:
    """One ``rgb_array`` frame, 60 steps into a passive drive over a 40 m road."""
    import numpy as np
    from PIL import Image

    env = make_env(env_id, render_mode="rgb_array", road_length=40.0)
    env.reset(seed=0)
    for _ in range(60):
        env.step(np.zeros(env.action_space.shape, np.float32))
    buffer = io.BytesIO()
    Image.fromarray(env.render()).save(buffer, format="png", optimize=True)
    write(path, buffer.getvalue())
    env.close()


def vehicle_names(env_id: str) -> list[str]:
    vehicle = make_env(numpy_twin(env_id) or env_id).unwrapped.vehicle
    return [
        f"- **states** ({len(vehicle.states)}): {', '.join(f'`{s}`' for s in vehicle.states)}",
        f"- **actuators** ({len(vehicle.inputs)}): {', '.join(f'`{s}`' for s in vehicle.inputs)}",
        f"- **outputs** (the cost and `info` keys): {', '.join(f'`{s}`' for s in vehicle.outputs)}",
    ]


def env_card(env_id: str, rows: list[tuple[str, Any, Any]], image: str) -> str:
    found = card_sections(env_id)
    twin = numpy_twin(env_id)
    caption = f"drawn by its numpy twin `{twin}`" if twin else '`render_mode="rgb_array"`'
    lines = [f"# {env_id.split('/', 1)[1]}", "", f'`gym.make("{env_id}")`', ""]
    lines += [
        f"![{env_id}]({image})",
        "",
        f"*One frame, {caption}, 0.6 s into a passive drive.*",
        "",
    ]
    lines += ["| obs_mode | observation space | action space |", "|---|---|---|"]
    lines += [f"| `{m}` | float32, shape `{o}` | float32 in [-1, 1], shape `{a}` |"
              for m, o, a in rows]  # fmt: skip
    lines += ["", "Spaces at the defaults but `n_harmonics=20`; `preview` grows with",
              "`preview_points`, `full` by two entries per harmonic and track.", ""]  # fmt: skip
    lines += [*vehicle_names(env_id), ""]
    lines += registered_defaults(env_id)
    for heading, body in found.items():
        lines += [f"## {heading}", "", body, ""]
    return "\n".join(lines)


def env_pages() -> None:
    """docs/envs/: one card per id and an index with every id's spaces."""
    ENVS.mkdir(exist_ok=True)
    head = " | ".join(f"obs (`{mode}`)" for mode in OBS_MODES)
    table = [f"| id | {head} | action |", "|---|---|---|---|---|---|"]
    for env_id in env_ids():
        rows = space_rows(env_id)
        name = slug(env_id)
        image = f"{slug(image_id(env_id))}.png"
        if image_id(env_id) == env_id:
            write_frame(env_id, ENVS / image)
        write(ENVS / f"{name}.md", env_card(env_id, rows, image))
        shapes = " | ".join(f"{o}" for _, o, _ in rows)
        table.append(f"| [`{env_id}`]({name}.md) | {shapes} | {rows[0][2]} |")
    toc = "\n".join(slug(i) for i in env_ids())
    index = ENV_INDEX.format(table="\n".join(table), toc=toc)
    write(ENVS / "index.md", index)


ENV_INDEX = """# Environment cards

Every id registered by `import gym_suspension`, each with its card. The observation
shapes (float32) are at the defaults but `n_harmonics=20`: the `full` observation holds
two entries per harmonic and track, so at the default 200 harmonics it has 360 more per
track. Every action is a float32 `Box(-1, 1)` with one entry per actuator, scaled by
`max_force`.

{table}

What every env shares (observation modes, reward, `info`, the read-only configuration, the
vector envs) is described in [the environments guide](../environments.md).

```{{toctree}}
:hidden:

{toc}
```
"""


def task_table() -> list[str]:
    from training.protocol.tasks import SUITE, SUITE_VERSION

    lines = [f"Task suite version {SUITE_VERSION} (`python sweep.py --list-tasks`):", "",
             "| task | env id | obs mode | PPO steps | SAC/TD3 steps | budgets equal in | "
             "reference | yardstick |",
             "|---|---|---|---:|---:|---|---|---|"]  # fmt: skip
    for task in SUITE.values():
        same = task.budget("ppo") == task.budget("sac") == task.budget("td3")
        lines.append(
            f"| `{task.name}` | `{task.env_id.split('/')[1]}` | `{task.obs_mode}` | "
            f"{task.budget('ppo'):,} | {task.budget('sac'):,} | "
            f"{'steps' if same else 'wall time (SB3)'} | `{task.reference}` | {task.yardstick} |"
        )
    lines += ["", BUDGET_RULE, ""]
    lines += [f"- `{task.name}`: {task.description}" for task in SUITE.values()]
    return lines


def trial_versions() -> list[str]:
    """The library versions the leaderboard's trials recorded, each set with its count."""
    counts: dict[str, int] = {}
    for path in sorted(LEADERBOARD.glob("*/trials/*/run/run_config.json")):
        versions = json.loads(path.read_text()).get("versions", {})
        key = ", ".join(f"{k} {v}" for k, v in sorted(versions.items()))
        counts[key] = counts.get(key, 0) + 1
    return [f"- {n} runs: {key}" for key, n in counts.items()]


def leaderboard_page() -> None:
    """docs/leaderboard.md from results/leaderboard/ (figures copied beside it)."""
    board = (LEADERBOARD / "leaderboard.md").read_text()
    figures = DOCS / "_leaderboard_figures"
    figures.mkdir(exist_ok=True)
    for figure in sorted((LEADERBOARD / "figures").glob("*.png")):
        write(figures / figure.name, figure.read_bytes())
    board = board.replace("](figures/", "](_leaderboard_figures/")
    board = re.sub(r"^# Leaderboard\n", "## The table\n", board, flags=re.MULTILINE)
    page = ["# Leaderboard", "", LEADERBOARD_INTRO, "", board.strip(), "", "## The tasks", "",
            *task_table(), "", "## What produced these numbers", "", LEADERBOARD_MACHINE,
            "", *trial_versions(), ""]  # fmt: skip
    write(DOCS / "leaderboard.md", "\n".join(page))


LEADERBOARD_INTRO = """Generated at every docs build from `results/leaderboard/`, which
`python sweep.py --aggregate results/leaderboard` writes from the committed trials. How the
tasks, the scores and the statistics are defined is on [the task suite page](suite.md)."""

BUDGET_RULE = """Budgets equal in wall time give each algorithm about the same minutes of SB3
training on a 2-core CPU: SAC and TD3 take one gradient step per environment step and
train about ten times fewer steps per second than PPO, so they get 300 k steps where PPO
gets millions. A JAX-backend row trains the same number of steps as the SB3 row of its
algorithm, in less time."""

LEADERBOARD_MACHINE = """Each run is an ordinary `train.py` run of the task's budget, on a
2-core x86-64 CPU with one torch thread per run (the trials do not record the CPU model);
the wall-time column is the trial's own. The library versions each run recorded in its
`run_config.json`:"""


def main() -> None:
    sys.path.insert(0, str(ROOT))
    env_pages()
    leaderboard_page()


if __name__ == "__main__":
    main()
