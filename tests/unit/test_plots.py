"""The pictures: an evaluation's routes paired by colour per episode (the policy's solid, the
planner's dashed), and titles that lie inside the saved figure."""

from __future__ import annotations

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import to_rgba

from uavoran import plots
from uavoran.plots import EpisodeRoute, fit_title, plot_radiomap, title_inside
from uavoran.radio.radiomap import RadioMap

LONG_TITLE = (
    "base-4f0c9a1e2b3d4c5e6f708192a3b4c5d6 in san_francisco: greedy policy vs the planner, "
    "200 held-out episodes"
)


def small_map() -> RadioMap:
    outage = np.linspace(0.0, 1.0, 30 * 40).reshape(30, 40)
    return RadioMap(sinr_db=-outage, outage=outage, cell_size_m=10.0, name="strip")


def routes(n: int) -> list[EpisodeRoute]:
    out = []
    for i in range(n):
        policy = np.array([[10.0, 10.0 + i], [100.0, 50.0 + i], [300.0, 250.0]])
        optimal = np.array([[10.0, 10.0 + i], [200.0, 20.0 + i], [300.0, 250.0]])
        out.append(EpisodeRoute(f"episode {i}", policy, optimal))
    return out


@pytest.fixture
def drawn(monkeypatch):
    """The figures plot_radiomap drew and saved, kept open for inspection."""
    kept: list[plt.Figure] = []
    close = plt.close
    monkeypatch.setattr(plots.plt, "close", kept.append)
    yield kept
    for fig in list(kept):
        close(fig)


def test_each_episode_has_one_colour_its_policy_solid_and_its_optimum_dashed(
    tmp_path, drawn
) -> None:
    plot_radiomap(small_map(), tmp_path / "routes.png", routes=routes(3), title="routes")
    assert (tmp_path / "routes.png").stat().st_size > 0
    ax = drawn[0].axes[0]
    lines = {line.get_label(): line for line in ax.get_lines()}
    colors = matplotlib.colormaps[plots.ROUTE_COLORS].colors
    for i in range(3):
        policy = lines[f"episode {i}: policy (2 steps)"]
        optimal = lines[f"episode {i}: optimal (2 steps)"]
        assert policy.get_linestyle() == "-" and optimal.get_linestyle() == "--"
        assert to_rgba(policy.get_color()) == to_rgba(optimal.get_color()) == to_rgba(colors[i])
    policy_colors = {to_rgba(lines[f"episode {i}: policy (2 steps)"].get_color()) for i in range(3)}
    assert len(policy_colors) == 3


@pytest.mark.parametrize("title", ["short", LONG_TITLE, "x" * 150])
def test_the_title_lies_inside_the_saved_figure(tmp_path, drawn, title) -> None:
    plot_radiomap(small_map(), tmp_path / "routes.png", routes=routes(2), title=title)
    fig = drawn[0]
    shown = fig.axes[0].title
    assert title in (shown.get_text().replace("\n", " "), shown.get_text().replace("\n", ""))
    renderer = fig.canvas.get_renderer()
    box = shown.get_window_extent(renderer)
    assert box.x0 >= 0 and box.x1 <= fig.bbox.width  # wrapped to the figure's width
    # the saved picture is what is drawn (its tight bounding box) plus the pad: the title is in
    tight = fig.get_tightbbox(renderer)  # inches
    title_in = box.transformed(fig.dpi_scale_trans.inverted())
    assert tight.x0 <= title_in.x0 and title_in.x1 <= tight.x1
    assert tight.y0 <= title_in.y0 and title_in.y1 <= tight.y1
    height, width = plt.imread(tmp_path / "routes.png").shape[:2]
    pad = 2 * plots.SAVE_PAD_INCHES
    assert abs(width - (tight.width + pad) * fig.dpi) <= 2
    assert abs(height - (tight.height + pad) * fig.dpi) <= 2


def test_a_long_title_that_would_be_cut_is_wrapped() -> None:
    fig, ax = plt.subplots(figsize=(6.0, 6.5), dpi=110)
    try:
        ax.set_title(LONG_TITLE)
        assert not title_inside(fig, ax.title)  # as it was drawn before
        fit_title(ax, LONG_TITLE)
        assert title_inside(fig, ax.title) and "\n" in ax.title.get_text()
        assert " ".join(ax.title.get_text().split()) == LONG_TITLE
    finally:
        plt.close(fig)
