"""The project's build configuration: what `make install` and pip read."""

from __future__ import annotations

import ast
import shutil
import warnings
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_reading_the_build_configuration_warns_nothing() -> None:
    # setuptools' [tool.setuptools.ext-modules] table is experimental and warned at every
    # build (three times per `make install`); the extension now lives in setup.py.
    from setuptools.config.pyprojecttoml import read_configuration

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        config = read_configuration(ROOT / "pyproject.toml")
    assert [str(w.message) for w in caught] == []
    assert "ext-modules" not in config["tool"]["setuptools"]


def test_the_compiled_steps_are_optional_extensions() -> None:
    tree = ast.parse((ROOT / "setup.py").read_text())
    calls = [n for n in ast.walk(tree) if isinstance(n, ast.Call)]
    ext = [c for c in calls if getattr(c.func, "id", None) == "Extension"]
    names = [ast.literal_eval(c.args[0]) for c in ext]
    assert names == ["gym_suspension.physics._kernel"]
    for call in ext:
        keywords = {k.arg: k.value for k in call.keywords}
        assert ast.literal_eval(keywords["optional"]) is True
        (source,) = ast.literal_eval(keywords["sources"])
        assert (ROOT / source).is_file()


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler: the Python steps run")
def test_with_a_compiler_both_compiled_steps_are_built() -> None:
    # Otherwise the kernel tests would skip and the envs run their slower numpy steps.
    from gym_suspension.physics import kernel as vehicle_kernel

    assert vehicle_kernel.compiled is not None


def test_the_layers_import_only_downwards() -> None:
    """gym_suspension imports neither baselines nor training; baselines never training."""
    root = Path(__file__).resolve().parents[1]
    forbidden = {"gym_suspension": ("baselines", "training"), "baselines": ("training",)}
    offenders = []
    for package, banned in forbidden.items():
        for path in sorted((root / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                names = []
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                offenders += [f"{path.relative_to(root)}: {n}" for n in names
                              if n.split(".")[0] in banned]  # fmt: skip
    assert offenders == []
