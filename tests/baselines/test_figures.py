"""Figures read at a glance: one style per controller, legends clear of the data, plain logs."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("matplotlib")

from matplotlib.colors import to_rgba  # noqa: E402

from baselines.evaluation import figure_style, paper_figures  # noqa: E402
from baselines.evaluation.common import EVAL_SEED_BASE  # noqa: E402
from baselines.evaluation.controllers import quarter_controllers  # noqa: E402
from baselines.evaluation.paper import PAPER_SET  # noqa: E402
from baselines.evaluation.quarter import quarter_rollouts  # noqa: E402
from training.run import figures as training_figures  # noqa: E402

SHORT_ROAD = {"road_length": 40.0}  # 200 steps: cheap trajectories with the real shapes
TIME_HISTORIES = ("fig3_body_acc", "fig4_susp_defl", "fig5_tire_defl", "fig6_force")


def test_every_controller_has_its_own_colour_and_line_style() -> None:
    names = [*quarter_controllers(), "agent"]
    styles = {name: figure_style.controller_style(name) for name in names}
    colours = {name: to_rgba(style["color"]) for name, style in styles.items()}
    assert len(set(colours.values())) == len(names), colours
    pairs = {(colours[n], styles[n]["linestyle"]) for n in names}
    assert len(pairs) == len(names)
    assert set(figure_style.CONTROLLER_STYLES) == set(quarter_controllers())
    # Stable: the same answer every call, and every agent run drawn as an agent.
    assert figure_style.controller_style("lqr") == figure_style.controller_style("lqr")
    assert figure_style.controller_style("agent:ppo-run") == styles["agent"]
    # The ordinary optimum is no longer a faint dotted line.
    assert styles["optimal_alpha0"]["linestyle"] == "-"


def test_controller_style_names_the_unknown_controller() -> None:
    with pytest.raises(ValueError, match=r"name must be one of .*'lqr'.*got 'warp'"):
        figure_style.controller_style("warp")


@pytest.fixture(scope="module")
def trajectories() -> dict[str, Any]:
    available = quarter_controllers()
    names = (*PAPER_SET, "lqr")
    runs = quarter_rollouts(
        {n: available[n] for n in names}, SHORT_ROAD, [EVAL_SEED_BASE], keep_trajectories=True
    )
    return runs.trajectories


@pytest.fixture(scope="module")
def drawn(
    trajectories: dict[str, Any], tmp_path_factory: pytest.TempPathFactory
) -> tuple[Path, dict[str, dict[str, Any]]]:
    """Every figure drawn once; the geometry of each by file stem, taken before saving."""
    out = tmp_path_factory.mktemp("figures")
    captured: dict[str, dict[str, Any]] = {}
    save = figure_style.save_figure

    def capture(fig: Any, path: Path) -> str:
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        legends = list(fig.legends) + [a.get_legend() for a in fig.axes if a.get_legend()]
        captured[Path(path).stem] = {
            "figure": fig.bbox.frozen(),
            "axes": [a.get_window_extent(renderer).frozen() for a in fig.axes],
            "legends": [leg.get_window_extent(renderer).frozen() for leg in legends],
            "log_labels": [
                t.get_text()
                for a in fig.axes
                if a.get_yscale() == "log"
                for t in a.yaxis.get_majorticklabels() + a.yaxis.get_minorticklabels()
            ],
        }
        return save(fig, path)

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(paper_figures, "save_figure", capture)
        patch.setattr(training_figures, "save_figure", capture)
        _draw_all(trajectories, out)
    return out, captured


def _training_document() -> dict[str, Any]:
    ratios = {"lqr": 1.62, "preview_lq": 1.042, "optimal_alpha0": 1.025, "passive": 5.14}
    return {
        "controllers": {
            name: {"mean_cost": {"mean": 0.063 * r}, "optimality_ratio": {"mean": r}}
            for name, r in ratios.items()
        },
        "training": {"algo": "ppo", "obs_mode": "state"},
        "learning_curve": [
            {"timesteps": 100_000 * k, "optimality_ratio": r}
            for k, r in enumerate((3.5, 2.1, 1.3, 1.1), start=1)
        ],
    }


def _sweep() -> dict[str, Any]:
    costs = {"passive": 0.35, "lqr": 0.10, "preview_lq": 0.066, "optimal_alpha0": 0.065}
    costs.update({"published_alpha1": 0.11, "exact_alpha1": 0.10})
    return {
        "ms_factor": [0.8, 1.0, 1.4],
        "controllers": {
            name: {"mean_cost": [c * 1.1, c, c * 1.2], "ratio": [1.1 * c / 0.063] * 3}
            for name, c in costs.items()
        },
    }


def _draw_all(trajectories: dict[str, Any], out: Path) -> None:
    paper = {name: trajectories[name][0] for name in PAPER_SET}
    paper_figures.paper_figures(paper, out)
    first = {name: runs[0] for name, runs in trajectories.items()}
    paper_figures.psd_figure(first, 0.01, out)
    paper_figures.robustness_figure(_sweep(), out)
    document = _training_document()
    runs = {"passive": trajectories["passive"], "lqr": trajectories["lqr"]}
    runs["agent"] = trajectories["lqr"]  # any trajectory stands in for an agent's
    training_figures.time_history(document, runs, out / "time_history.png")
    training_figures.learning_curve(document, out / "learning_curve.png")


@pytest.mark.parametrize(
    "stem",
    [*TIME_HISTORIES, "time_history", "psd_body_acc", "robustness_ms", "learning_curve"],
)
def test_legends_stay_clear_of_the_data(stem: str, drawn: tuple[Path, dict[str, Any]]) -> None:
    out, geometry = drawn[0], drawn[1][stem]
    assert (out / f"{stem}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert geometry["legends"], f"{stem} has no legend"
    page = geometry["figure"]
    for legend in geometry["legends"]:
        # Inside the saved image, and over no axes (data area) of the figure.
        assert page.x0 - 1 <= legend.x0 and legend.x1 <= page.x1 + 1, (stem, legend, page)
        assert page.y0 - 1 <= legend.y0 and legend.y1 <= page.y1 + 1, (stem, legend, page)
        for axes in geometry["axes"]:
            assert not legend.overlaps(axes), (stem, legend, axes)


@pytest.mark.parametrize("stem", ["learning_curve", "robustness_ms"])
def test_log_axes_have_plain_decimal_tick_labels(
    stem: str, drawn: tuple[Path, dict[str, Any]]
) -> None:
    labels = [text for text in drawn[1][stem]["log_labels"] if text]
    assert len(labels) >= 2, labels
    for text in labels:
        assert "times" not in text and "^" not in text and "$" not in text, labels
        float(text.replace("\N{MINUS SIGN}", "-"))  # a plain decimal number


def test_every_semi_active_law_has_a_figure_style() -> None:
    """The semi-active evaluation's figures draw every law it runs (each needs a style)."""
    from baselines.evaluation.figure_style import style
    from baselines.semi_active import ACTIVE_REFERENCES, semi_active_controllers

    names = [*semi_active_controllers(), *ACTIVE_REFERENCES]
    styles = {name: tuple(sorted(style(name).items())) for name in names}
    assert len(set(styles.values())) == len(names)  # each law its own line
