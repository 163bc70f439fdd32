"""Command lines declared as dataclasses: one field per ``--flag`` (train.py, sweep.py).

A script's options class is a dataclass whose fields are made by :func:`option`;
:func:`dataclass_parser` turns it into an ``argparse`` parser whose ``--help`` states
each default once.
"""

from __future__ import annotations

import argparse
import dataclasses
from typing import Any


def option(default: Any, help: str, *, default_help: str | None = None, **extra: Any) -> Any:
    """A field of an options dataclass: its ``--help`` text and argparse extras (nargs,
    choices, type, metavar).

    ``default_help`` is what ``--help`` shows as the default instead of the value; fields
    that default to None need it (None stands for "decided later", e.g. by the preset).
    """
    return dataclasses.field(
        default=default, metadata={"help": help, "default_help": default_help, **extra}
    )


def _help(owner: str, f: dataclasses.Field[Any], flag: str, negatable: bool) -> str:
    """The field's help with its default stated once, as the user would type or read it."""
    shown = f.metadata["default_help"]
    if shown is None:
        if f.default is None:
            raise TypeError(f"{owner}.{f.name} defaults to None and needs a default_help")
        if isinstance(f.default, bool) and negatable:
            shown = flag if f.default else "--no-" + flag[2:]
        elif f.default is False:
            shown = "off"
        else:
            shown = str(f.default)
    # argparse %-formats help strings.
    return f"{f.metadata['help']} (default: {shown})".replace("%", "%%")


def dataclass_parser(
    options: type, *, prog: str, description: str, negatable: bool
) -> argparse.ArgumentParser:
    """The command-line parser of ``options``: one ``--flag`` per field (``_`` as ``-``).

    Boolean fields are ``--flag/--no-flag`` with ``negatable``, else ``store_true`` flags;
    ``int`` and ``float`` fields are parsed as such; the fields' argparse extras apply.
    """
    parser = argparse.ArgumentParser(prog=prog, description=description)
    for f in dataclasses.fields(options):
        flag = "--" + f.name.replace("_", "-")
        kwargs: dict[str, Any] = {"default": f.default}
        if f.type in ("bool", "bool | None"):
            kwargs["action"] = argparse.BooleanOptionalAction if negatable else "store_true"
        elif f.type in ("int", "int | None"):
            kwargs["type"] = int
        elif f.type == "float":
            kwargs["type"] = float
        for extra in ("nargs", "choices", "type", "metavar"):
            if extra in f.metadata:
                kwargs[extra] = f.metadata[extra]
        action = parser.add_argument(flag, **kwargs)
        # Set afterwards: BooleanOptionalAction appends its own "(default: ...)" on
        # Python < 3.12, which would state the default twice.
        action.help = _help(options.__name__, f, flag, negatable)
    return parser


__all__ = ["dataclass_parser", "option"]
