"""No function of the library or its scripts is longer than 60 lines (its docstring
included), so that each reads on one screen: a longer one is split into named steps."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SOURCES = ("gym_suspension", "baselines", "training", "benchmarks", "docs/_scripts")
SCRIPTS = ("train.py", "sweep.py", "tune.py")
LIMIT = 60


def sources() -> list[Path]:
    found = [ROOT / s for s in SCRIPTS]
    for folder in SOURCES:
        found += sorted((ROOT / folder).rglob("*.py"))
    return found


def long_functions(path: Path, limit: int = LIMIT) -> list[str]:
    """``line name (n lines)`` of every function of ``path`` longer than ``limit``."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            length = node.end_lineno - node.lineno + 1  # type: ignore[operator]
            if length > limit:
                found.append(f"{node.lineno} {node.name} ({length} lines)")
    return found


def test_the_check_finds_a_long_function(tmp_path: Path) -> None:
    body = "\n".join(f"    x{i} = {i}" for i in range(LIMIT))
    path = tmp_path / "long.py"
    path.write_text(f"def short():\n    return 1\n\n\nasync def too_long():\n{body}\n")
    assert long_functions(path) == [f"5 too_long ({LIMIT + 1} lines)"]


def test_no_function_is_longer_than_60_lines() -> None:
    found = [
        f"{path.relative_to(ROOT)}:{entry}" for path in sources() for entry in long_functions(path)
    ]
    assert not found, "functions over 60 lines:\n" + "\n".join(found)
