"""The styles and helpers every figure shares: one colour and line style per controller,
legends under the axes, plain decimal log ticks, and matplotlib imported lazily
(``pip install "gym-suspension[plot]"``) with the Agg backend, so figures are written
without a display.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

CONTROLLER_STYLES: dict[str, dict[str, str]] = {
    "passive": {"color": "0.45", "linestyle": "--"},
    "skyhook": {"color": "tab:purple", "linestyle": "-."},
    "lqr": {"color": "tab:orange", "linestyle": "-"},
    "lqr_alpha1": {"color": "tab:olive", "linestyle": "-."},
    "sensor_lqg": {"color": "tab:brown", "linestyle": "--"},
    "state_lqg": {"color": "teal", "linestyle": "-"},
    "preview_lq": {"color": "tab:cyan", "linestyle": "-"},
    "optimal_alpha0": {"color": "tab:blue", "linestyle": "-"},
    "published_alpha1": {"color": "tab:red", "linestyle": "-"},
    "exact_alpha1": {"color": "tab:green", "linestyle": "-"},
    "full_information_discrete": {"color": "tab:pink", "linestyle": "--"},
    "clairvoyant": {"color": "black", "linestyle": "--"},
}
"""Colour and line style of every baseline, the same in every figure."""
AGENT_STYLE = {"color": "magenta", "linestyle": "-"}
"""Style of a trained agent (``"agent"`` or ``"agent:<run>"``)."""


def controller_style(name: str) -> dict[str, str]:
    """Matplotlib ``color`` and ``linestyle`` of the controller ``name``.

    Parameters
    ----------
    name : str
        A key of :data:`CONTROLLER_STYLES` (the baselines of
        :func:`baselines.evaluation.controllers.quarter_controllers`), or ``"agent"`` /
        ``"agent:<run>"`` for a trained agent.

    Returns
    -------
    dict
        A fresh ``{"color": ..., "linestyle": ...}`` to pass to ``Axes.plot``.
    """
    if name in CONTROLLER_STYLES:
        return dict(CONTROLLER_STYLES[name])
    if isinstance(name, str) and (name == "agent" or name.startswith("agent:")):
        return dict(AGENT_STYLE)
    raise ValueError(
        f"name must be one of {sorted(CONTROLLER_STYLES)} or 'agent[:<run>]', got {name!r}"
    )


EXTRA_STYLES = {
    "lqr_x": {"color": "darkgoldenrod", "linestyle": ":"},
    # The semi-active evaluation's laws (baselines.semi_active).
    "skyhook_on_off": {"color": "tab:purple", "linestyle": ":"},
    "skyhook_continuous": {"color": "tab:purple", "linestyle": "-"},
    "groundhook": {"color": "tab:gray", "linestyle": "-."},
    "clipped_lqr": {"color": "tab:orange", "linestyle": "--"},
    "clipped_full_information": {"color": "tab:pink", "linestyle": ":"},
    "semi_active_best": {"color": "black", "linestyle": ":"},
    "active_lqr": {"color": "tab:orange", "linestyle": "-"},
}
"""Styles of the baselines that the ``QuarterCar-v0`` table does not have (the other
vehicles' ``lqr_x`` and the semi-active laws)."""


def style(name: str) -> dict[str, str]:
    """:func:`controller_style`, and :data:`EXTRA_STYLES`."""
    return dict(EXTRA_STYLES[name]) if name in EXTRA_STYLES else controller_style(name)


def pyplot():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no cover - depends on the install
        raise ImportError('figures need matplotlib: pip install "gym-suspension[plot]"') from e
    return plt


def plain_log_axis(axis: Any) -> None:
    """Decimal tick labels ("0.05", "1", "3") on a log ``axis``, no ``2×10^0`` mathtext.

    Major ticks are always labelled; minor ticks at 2, 3 and 5 times a power of ten when
    the view spans at most 1.5 decades, every minor tick when it spans less than half a
    decade, none beyond.
    """
    from matplotlib.ticker import FuncFormatter

    def minor(value: float, _pos: Any = None) -> str:
        low, high = sorted(axis.get_view_interval())
        if value <= 0 or low <= 0 or high / low > 10**1.5:
            return ""
        mantissa = value / 10 ** np.floor(np.log10(value) + 1e-9)
        if high / low < 10**0.5 or any(abs(mantissa - m) < 1e-6 for m in (2, 3, 5)):
            return _decimal(value)
        return ""

    axis.set_major_formatter(FuncFormatter(_decimal))
    axis.set_minor_formatter(FuncFormatter(minor))


def _decimal(value: float, _pos: Any = None) -> str:
    return f"{value:.6g}" if value > 0 else ""


def legend_below(fig: Any, handles: Sequence[Any], ncol: int) -> Any:
    """One legend under the axes of a constrained-layout ``fig``, clear of the data."""
    return fig.legend(
        handles=list(handles), loc="outside lower center", ncol=max(1, ncol), fontsize=8
    )


def save_figure(fig: Any, path: Path) -> str:
    if fig.get_layout_engine() is None:
        fig.tight_layout()
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)
    return str(path)
