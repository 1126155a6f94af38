"""Pictures people would rather look at than read: radio maps with sites, areas and paths."""

from __future__ import annotations

import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import matplotlib.text

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib import patheffects
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from uavoran.radio.radiomap import RadioMap

AREA_COLORS = {"launch": "tab:green", "target": "tab:purple"}
OUTAGE_CMAP = "RdYlBu_r"
"""Colour map of outage probability, 0 (blue) to 1 (red)."""
NOFLY_SHADE = 0.55
"""How much no-fly cells (buildings above the UAV) are darkened."""


ROUTE_COLORS = "tab10"
"""Colour cycle of :func:`plot_radiomap`'s episode routes: one colour per episode."""


@dataclass(frozen=True)
class EpisodeRoute:
    """One evaluation episode as :func:`plot_radiomap` draws it: the policy's route solid,
    the planner's dashed, both in the episode's colour.

    Attributes:
        label: the episode, as the legend names it (e.g. ``"episode 3"``).
        policy_xy_m: ``(N, 2)`` positions the policy flew [m], the start first.
        optimal_xy_m: ``(K, 2)`` the exact planner's route from the same start [m].
    """

    label: str
    policy_xy_m: np.ndarray
    optimal_xy_m: np.ndarray


SAVE_PAD_INCHES = 0.1
"""Margin around everything drawn in a saved picture [in]."""


def _save(fig: plt.Figure, out: str | Path) -> Path:
    """Write ``fig`` as a PNG (creating the folder) and close it. The picture is cut to what
    is drawn plus :data:`SAVE_PAD_INCHES` (``bbox_inches="tight"``), so nothing drawn, a
    title above an equal-aspect map included, falls outside it."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, bbox_inches="tight", pad_inches=SAVE_PAD_INCHES)
    plt.close(fig)
    return out


def fit_title(ax: plt.Axes, text: str, *, fontsize: float = 11.0) -> None:
    """Set ``ax``'s title to ``text``, wrapped onto as many lines as it needs (up to three,
    then in a smaller font) so that it is no wider than the figure once it is laid out (the
    saved picture keeps it whole vertically: :func:`_save`)."""
    fig = ax.figure
    assert isinstance(fig, Figure)  # not a subfigure: those have no tight layout
    title = ax.set_title(text, fontsize=fontsize)
    for size in (fontsize, fontsize * 0.85, fontsize * 0.7):
        for lines in (1, 2, 3):
            width = max(8, -(-len(text) // lines) + 2)
            title.set_text(textwrap.fill(text, width, break_long_words=True))
            title.set_fontsize(size)
            if title_inside(fig, title):
                return


def title_inside(fig: plt.Figure, title: matplotlib.text.Text) -> bool:
    """Whether ``title`` lies between the left and right edges of ``fig`` after its tight
    layout (in display pixels)."""
    fig.tight_layout()
    canvas = fig.canvas
    assert isinstance(canvas, FigureCanvasAgg)  # matplotlib.use("Agg") above
    box = title.get_window_extent(canvas.get_renderer())
    return box.x0 >= 0 and box.x1 <= fig.bbox.width


def outage_image(radio_map: RadioMap) -> np.ndarray:
    """The outage map as an RGBA image ``(ny, nx, 4)`` of uint8, one pixel per cell, north
    up (row 0 is the map's top edge), coloured as :func:`plot_radiomap` colours it (no-fly
    cells darkened): a background to draw on in map coordinates (``radio_map.extent_m``)."""
    return field_image(radio_map.outage, radio_map.nofly, OUTAGE_CMAP, (0.0, 1.0))


def field_image(
    values: np.ndarray, nofly: np.ndarray, cmap: str, limits: tuple[float, float]
) -> np.ndarray:
    """A per-cell field ``(ny, nx)`` as an RGBA image of uint8 in colour map ``cmap`` over
    ``limits`` (clipped), one pixel per cell, north up, no-fly cells darkened."""
    low, high = limits
    scaled = (np.asarray(values, np.float64) - low) / max(high - low, 1e-12)
    rgba = matplotlib.colormaps[cmap](np.clip(scaled, 0.0, 1.0))
    rgba[nofly, :3] *= 1.0 - NOFLY_SHADE
    return np.round(rgba[::-1] * 255).astype(np.uint8)


def plot_radiomap(
    radio_map: RadioMap,
    out: str | Path,
    *,
    areas: Mapping[str, tuple[float, float, float, float]] | None = None,
    trajectories: Mapping[str, np.ndarray] | None = None,
    points: Mapping[str, Sequence[float] | np.ndarray] | None = None,
    users_xy_m: np.ndarray | None = None,
    routes: Sequence[EpisodeRoute] = (),
    title: str | None = None,
) -> Path:
    """Outage heat map with the O-RU sites, areas, trajectories and marked points, as a PNG.

    Args:
        radio_map: the map to draw (its ``meta["sites_m"]`` are drawn as O-RU sites).
        out: PNG path.
        areas: ``name -> (x_min, x_max, y_min, y_max)`` [m] rectangles (e.g. launch, target).
        trajectories: ``label -> (N, 2)`` paths [m].
        points: ``label -> (x, y)`` [m] markers (e.g. start, target).
        users_xy_m: ``(M, 2)`` user positions [m].
        routes: evaluation episodes, each in its own colour: the policy's route solid and
            the planner's dashed (:class:`EpisodeRoute`).
        title: figure title (wrapped to fit the figure); defaults to the map's name.
    """
    fig, ax = plt.subplots(figsize=(7.5, 6.5), dpi=110)
    img = ax.imshow(
        radio_map.outage,
        origin="lower",
        extent=radio_map.extent_m,
        cmap=OUTAGE_CMAP,
        vmin=0.0,
        vmax=1.0,
        interpolation="nearest",
    )
    fig.colorbar(img, ax=ax, label="outage probability", shrink=0.85)
    if radio_map.nofly.any():
        ax.contourf(
            *radio_map.cell_centers_m(),
            radio_map.nofly.astype(float),
            levels=[0.5, 1.5],
            colors="black",
            alpha=NOFLY_SHADE,
        )
    sites = np.asarray(radio_map.meta.get("sites_m", []), dtype=float).reshape(-1, 3)
    if len(sites):
        ax.scatter(
            sites[:, 0],
            sites[:, 1],
            marker="^",
            s=90,
            c="white",
            edgecolors="black",
            label="O-RU sites",
            zorder=5,
        )
    for name, (x0, x1, y0, y1) in (areas or {}).items():
        ax.add_patch(
            Rectangle(
                (x0, y0),
                x1 - x0,
                y1 - y0,
                fill=False,
                lw=2,
                ls="--",
                ec=AREA_COLORS.get(name, "black"),
                label=f"{name} area",
            )
        )
    if users_xy_m is not None and len(users_xy_m):
        u = np.asarray(users_xy_m)
        ax.scatter(u[:, 0], u[:, 1], s=10, c="black", marker=".", label="users", zorder=6)
    for label, path in (trajectories or {}).items():
        p = np.asarray(path)
        ax.plot(
            p[:, 0],
            p[:, 1],
            lw=2.2,
            label=label,
            zorder=7,
            path_effects=[
                patheffects.Stroke(linewidth=4, foreground="white"),
                patheffects.Normal(),
            ],
        )
    # a qualitative (listed) map: a sequence of RGB colours, which the stubs do not say
    colors = matplotlib.colormaps[ROUTE_COLORS].colors  # type: ignore[attr-defined]
    for i, route in enumerate(routes):
        color = colors[i % len(colors)]
        for path, style, what in (
            (route.policy_xy_m, "-", "policy"),
            (route.optimal_xy_m, "--", "optimal"),
        ):
            p = np.asarray(path)
            ax.plot(
                p[:, 0],
                p[:, 1],
                ls=style,
                lw=2.0,
                color=color,
                label=f"{route.label}: {what} ({len(p) - 1} steps)",
                zorder=7,
                path_effects=[
                    patheffects.Stroke(linewidth=3.6, foreground="white"),
                    patheffects.Normal(),
                ],
            )
    for label, (x, y) in (points or {}).items():
        ax.scatter([x], [y], s=120, marker="*", edgecolors="black", label=label, zorder=8)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="upper left", fontsize=7, framealpha=0.8)
    ax.set_aspect("equal")
    fit_title(ax, title or f"{radio_map.name}: outage at {radio_map.altitude_m:.0f} m")
    return _save(fig, out)


def moving_average(values: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average (shorter windows at the start)."""
    values = np.asarray(values, dtype=float)
    csum = np.cumsum(np.insert(values, 0, 0.0))
    idx = np.arange(1, len(values) + 1)
    lo = np.maximum(0, idx - window)
    return (csum[idx] - csum[lo]) / (idx - lo)


def plot_reward_curve(
    curves: Mapping[str, np.ndarray], out: str | Path, *, window: int = 50, title: str = ""
) -> Path:
    """Per-episode returns (raw, faint) and their moving average, one line per label."""
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    for label, returns in curves.items():
        x = np.arange(1, len(returns) + 1)
        (line,) = ax.plot(
            x, moving_average(returns, window), lw=2, label=f"{label} (moving average, {window})"
        )
        ax.plot(x, returns, lw=0.5, alpha=0.25, color=line.get_color())
    ax.set_xlabel("training episode")
    ax.set_ylabel("episode return")
    ax.set_title(title)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return _save(fig, out)


def plot_reward_bands(
    curves: Mapping[str, Sequence[np.ndarray]], out: str | Path, *, window: int = 50
) -> Path:
    """Moving-average returns over seeds: the mean and a min-max band, one line per label."""
    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=110)
    for label, runs in curves.items():
        n = min(len(r) for r in runs)
        if n == 0:
            continue
        smooth = np.stack([moving_average(r[:n], window) for r in runs])
        x = np.arange(1, n + 1)
        (line,) = ax.plot(x, smooth.mean(axis=0), lw=2, label=f"{label} ({len(runs)} seeds)")
        ax.fill_between(
            x, smooth.min(axis=0), smooth.max(axis=0), alpha=0.2, color=line.get_color()
        )
    ax.set_xlabel("training episode")
    ax.set_ylabel(f"episode return (moving average, {window})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return _save(fig, out)


def plot_energy_bars(
    energy_wh: Mapping[str, Mapping[str, float | None]], out: str | Path, *, method: str = ""
) -> Path:
    """Grouped bars of training energy per scenario: from scratch vs transfer."""
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    names = list(energy_wh)
    x = np.arange(len(names))
    for i, kind in enumerate(("scratch", "transfer")):
        vals = [energy_wh[n].get(kind) or 0.0 for n in names]
        ax.bar(x + (i - 0.5) * 0.38, vals, 0.38, label=kind)
    ax.set_xticks(x, names)
    ax.set_ylabel("training energy per 1000 x 1000 m [Wh]")
    ax.set_title(
        ("estimated" if "estimate" in method else "measured") + " training energy", fontsize=10
    )
    ax.legend()
    ax.grid(axis="y", alpha=0.3)
    return _save(fig, out)
