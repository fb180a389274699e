"""Pictures of a run: final positions with tethers (paper Figs. 14-15), errors, animation.

All functions take a :class:`~tetherswarm.experiments.single_run.RunResult` and draw on a
matplotlib ``Axes`` (a new headless figure when none is given); nothing here uses pyplot.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon as PolygonPatch
from numpy.typing import NDArray

from tetherswarm.world import World

if TYPE_CHECKING:
    from tetherswarm.experiments.single_run import RunResult

FloatArray = NDArray[np.float64]

STRATEGY_COLOURS = {"tether": "tab:red", "static": "tab:purple", "open-loop": "tab:green"}


def _new_axes(figsize: tuple[float, float] = (10.0, 6.0)) -> Axes:
    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig.subplots()


def draw_world(world: World, ax: Axes) -> None:
    """Obstacles (unknown ones hatched), landmarks and the home base, each in the legend."""
    labelled: set[bool] = set()
    for obs in world.obstacles:
        label = None
        if obs.known not in labelled:
            labelled.add(obs.known)
            label = "obstacle (known)" if obs.known else "obstacle (unknown to the planner)"
        ax.add_patch(
            PolygonPatch(np.asarray(obs.vertices), closed=True,
                         facecolor="0.6" if obs.known else "none", edgecolor="0.3",
                         hatch=None if obs.known else "//", linewidth=0.8, label=label)
        )  # fmt: skip
    ax.plot([0.0], [0.0], marker="s", color="k", markersize=8, linestyle="none",
            label="L0 (home base)")  # fmt: skip
    if world.landmarks:
        p = world.p_GL
        ax.plot(p[:, 0], p[:, 1], marker="^", color="tab:orange", markersize=8,
                linestyle="none", label="landmarks")  # fmt: skip
        for lm in world.landmarks:
            ax.annotate(lm.id, (float(lm.p_GL[0]), float(lm.p_GL[1])), textcoords="offset points",
                        xytext=(4, 4), fontsize=8)  # fmt: skip


def _chain_points(world: World, cp: str | None, p_chain: FloatArray) -> FloatArray:
    if cp is None or len(p_chain) == 0:
        return np.zeros((0, 2))
    return np.vstack([world.connectivity_points[cp][None], p_chain])


def plot_final(result: RunResult, ax: Axes | None = None) -> Axes:
    """Draw the desired and final true robot positions of every configuration, with tethers.

    Desired positions are blue dots, final true ones red stars, each robot's desired and true
    position linked by a grey line, the final tethers at their true positions green crosses
    linked from the connectivity point: all configurations superposed, like the paper's Fig. 15.
    """
    if ax is None:
        ax = _new_axes()
    draw_world(result.world, ax)
    n_R = result.roster.n_robots
    for k, c in enumerate(result.configurations):
        first = k == 0
        links = np.full((3 * len(c.p_GR_des), 2), np.nan)
        links[0::3], links[1::3] = c.p_GR_des, c.p_GR_true
        ax.plot(links[:, 0], links[:, 1], "-", color="0.45", linewidth=0.7,
                label="desired → true" if first else None)  # fmt: skip
        ax.plot(c.p_GR_des[:, 0], c.p_GR_des[:, 1], "o", color="tab:blue", markersize=4,
                label="desired" if first else None)  # fmt: skip
        ax.plot(c.p_GR_true[:, 0], c.p_GR_true[:, 1], "*", color="tab:red", markersize=6,
                label="true (final)" if first else None)  # fmt: skip
        if c.chain:
            p_chain = c.p_GS_true[[m - 1 - n_R for m in c.chain]]
            pts = _chain_points(result.world, c.connectivity_point, p_chain)
            ax.plot(pts[:, 0], pts[:, 1], "-", color="tab:green", linewidth=0.8, alpha=0.6)
            ax.plot(p_chain[:, 0], p_chain[:, 1], "x", color="tab:green",
                    label="tether (true)" if first else None)  # fmt: skip
        centre = c.p_GR_des.mean(axis=0)
        ax.annotate(f"C{c.index}", (float(centre[0]), float(centre[1])),
                    textcoords="offset points", xytext=(0, 12),
                    fontsize=8, ha="center")  # fmt: skip
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    ax.set_title(f"{result.scenario}: {result.strategy}, seed {result.seed}, "
                 f"p_m = {result.p_m:.3f}")  # fmt: skip
    ax.legend(loc="best", fontsize=8)
    return ax


def plot_errors(results: Mapping[str, RunResult], ax: Axes | None = None) -> Axes:
    """Motion error per configuration (eq. 17) of several strategies (like Figs. 11, 16).

    The tether strategy is drawn twice: after the initial motion and after the corrections.
    """
    if ax is None:
        ax = _new_axes((8.0, 4.5))
    for name, r in results.items():
        i = [c.index for c in r.configurations]
        colour = STRATEGY_COLOURS.get(name, None)
        ax.plot(i, [c.e_m_final for c in r.configurations], "o-", color=colour,
                label=f"{name}" + (" (corrected)" if name != "open-loop" else ""))  # fmt: skip
        if name == "tether":
            ax.plot(i, [c.e_m_initial for c in r.configurations], "*--", color="tab:blue",
                    label="tether (initial motion)")  # fmt: skip
    ax.set_yscale("log")
    first = next(iter(results.values()), None)
    if first is not None:
        ax.set_title(f"{first.scenario}: motion error per configuration, seed {first.seed}")
    ax.set_xlabel("configuration")
    ax.set_ylabel("motion error e_m [mm]")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)
    return ax


def save_figure(ax: Axes, path: str | os.PathLike[str], dpi: int = 110) -> Path:
    """Write the figure of ``ax`` to ``path`` (parents created)."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig = ax.figure
    assert isinstance(fig, Figure)
    fig.tight_layout()
    fig.savefig(out, dpi=dpi)
    return out


STAGE_NAMES = {
    "start": "start",
    "tether": "tether-motion",
    "initial": "initial swarm-motion",
    "correction": "closed-loop correction",
}


@dataclass(frozen=True)
class AnimationFrame:
    """What one frame of :func:`animate_run` draws.

    Parameters
    ----------
    stage : str
    configuration : int
    p_GR, p_GS : (n, 2) ndarray
        True robot and sensor positions [mm].
    p_chain : (k, 2) ndarray
        The active tether, from its connectivity point through its sensors (true positions).
    p_GR_est : (n_R, 2) ndarray or None
        The controller's belief of the robots after its last localization (None before one).
    """

    stage: str
    configuration: int
    p_GR: FloatArray
    p_GS: FloatArray
    p_chain: FloatArray
    p_GR_est: FloatArray | None


def animation_frames(result: RunResult, max_frames: int = 120) -> list[AnimationFrame]:
    """Return the frames :func:`animate_run` draws, evenly subsampled to ``max_frames``."""
    if not result.frames:
        raise ValueError("animate_run: the result has no frames (run with record_frames=True)")
    frames = result.frames
    step = max(1, int(np.ceil(len(frames) / max_frames)))
    picked = list(range(0, len(frames), step))
    if picked[-1] != len(frames) - 1:
        picked.append(len(frames) - 1)
    roster, world = result.roster, result.world
    robots, sensors = roster.robots, roster.sensors
    by_index = {c.index: c for c in result.configurations}
    estimates = sorted(result.estimates, key=lambda e: e[0])

    def chain_of(stage: str, i: int) -> tuple[str | None, tuple[int, ...]]:
        c = by_index.get(i)
        if c is None:
            return None, ()
        if stage == "tether" and c.intermediate_connectivity_point is not None:
            return c.intermediate_connectivity_point, c.intermediate_chain
        return c.connectivity_point, c.chain

    out = []
    e = 0
    latest: FloatArray | None = None
    for f in picked:
        stage, i, X = frames[f]
        while e < len(estimates) and estimates[e][0] <= f:
            latest = np.asarray(estimates[e][3][:, :2], dtype=float)
            e += 1
        cp, chain = chain_of(stage, i)
        pts = _chain_points(world, cp, X[list(chain), :2]) if chain else np.zeros((0, 2))
        out.append(AnimationFrame(stage, int(i), X[robots, :2], X[sensors, :2], pts, latest))
    return out


def _rgb_code(rgb: NDArray[np.uint8]) -> NDArray[np.int64]:
    """Each colour of ``rgb (..., 3)`` as one integer ``0xRRGGBB``."""
    c = rgb.astype(np.int64)
    return (c[..., 0] << 16) | (c[..., 1] << 8) | c[..., 2]


def gif_palette(images: Sequence[NDArray[np.uint8]], size: int = 256) -> NDArray[np.uint8]:
    """Return the ``size`` most frequent colours ``(k, 3)`` of ``images``, exact, commonest first.

    >>> img = np.zeros((2, 3, 3), np.uint8); img[0] = 255
    >>> gif_palette([img], 2).tolist()
    [[0, 0, 0], [255, 255, 255]]
    """
    codes, counts = np.unique(np.concatenate([_rgb_code(im).reshape(-1) for im in images]),
                              return_counts=True)  # fmt: skip
    top = codes[np.argsort(-counts, kind="stable")[:size]]
    return np.stack([top >> 16, (top >> 8) & 255, top & 255], axis=-1).astype(np.uint8)


def palette_image(rgb: NDArray[np.uint8], palette: NDArray[np.uint8]) -> Any:
    """Return ``rgb (h, w, 3)`` as a PIL "P" image on ``palette (k, 3)``, nearest colour each.

    Exact for the colours in the palette (Pillow's own mapping onto a given palette rounds
    them on a coarse colour grid: white became (252, 252, 252)).

    >>> img = np.array([[[255, 255, 255], [250, 10, 0]]], np.uint8)
    >>> out = palette_image(img, np.array([[255, 255, 255], [255, 0, 0]], np.uint8))
    >>> np.asarray(out).tolist(), np.asarray(out.convert("RGB")).tolist()
    ([[0, 1]], [[[255, 255, 255], [255, 0, 0]]])
    """
    from PIL import Image

    pal_code = _rgb_code(palette)
    order = np.argsort(pal_code)
    flat = _rgb_code(rgb).reshape(-1)
    index = order[np.minimum(np.searchsorted(pal_code[order], flat), len(order) - 1)]
    miss = np.flatnonzero(pal_code[index] != flat)
    if len(miss):
        d = rgb.reshape(-1, 3)[miss, None, :].astype(np.int64) - palette[None].astype(np.int64)
        index[miss] = np.argmin((d**2).sum(axis=-1), axis=1)
    img = Image.fromarray(index.astype(np.uint8).reshape(rgb.shape[:2]), mode="P")
    full = np.zeros((256, 3), np.uint8)
    full[: len(palette)] = palette
    img.putpalette(full.tobytes())
    return img


def animate_run(
    result: RunResult,
    path: str | os.PathLike[str],
    *,
    max_frames: int = 120,
    fps: int = 10,
    dpi: int = 70,
    progress: Callable[[int, int], None] | None = None,
) -> Path:
    """Write a GIF of the whole execution: swarm, sensors, tether links, landmarks, estimates.

    Needs ``result.frames`` (``run_scenario(..., record_frames=True)``); frames are evenly
    subsampled to at most ``max_frames`` (:func:`animation_frames`). Each frame shows the true
    robots and sensors, the active tether, the controller's belief after its last
    localization and, in the title, the scenario, strategy, configuration and stage.
    ``progress(frame, total)`` is called as frames are written.

    The picture is drawn once without its moving parts (world, desired positions, axes,
    legend); every frame restores that background and draws only the four moving artists and
    the title over it (blitting), instead of redrawing the whole figure, twice, as
    ``FuncAnimation.save`` does: the text of the axes and the legend was most of the time.
    """
    picked = animation_frames(result, max_frames)
    world = result.world
    X_all = np.concatenate([f[2][:, :2] for f in result.frames])
    lo, hi = X_all.min(axis=0), X_all.max(axis=0)
    if world.landmarks:
        lo = np.minimum(lo, world.p_GL.min(axis=0))
        hi = np.maximum(hi, world.p_GL.max(axis=0))
    pad = 0.08 * float(np.max(hi - lo)) + 50.0
    n_C = len(result.configurations)

    fig = Figure(figsize=(7.5, 5.0), dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    ax = fig.subplots()
    draw_world(world, ax)
    for k, c in enumerate(result.configurations):
        ax.plot(c.p_GR_des[:, 0], c.p_GR_des[:, 1], ".", color="tab:blue", markersize=2,
                alpha=0.5, label="desired" if k == 0 else None)  # fmt: skip
    ax.set_xlim(lo[0] - pad, hi[0] + pad)
    ax.set_ylim(lo[1] - pad, hi[1] + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x [mm]")
    ax.set_ylabel("y [mm]")
    # animated=True: left out of the background, drawn by hand on every frame.
    (rob,) = ax.plot([], [], "o", color="tab:red", markersize=4, label="robots (true)",
                     animated=True)  # fmt: skip
    (est,) = ax.plot([], [], "+", color="k", markersize=5,
                     label="robots (estimate, last fix)", animated=True)  # fmt: skip
    (sen,) = ax.plot([], [], "s", color="tab:green", markersize=4, label="sensors (true)",
                     animated=True)  # fmt: skip
    (link,) = ax.plot([], [], "-", color="tab:green", linewidth=0.8, label="tether",
                      animated=True)  # fmt: skip
    title = ax.set_title("", fontsize=9)
    title.set_animated(True)
    ax.legend(loc="upper left", fontsize=6, framealpha=0.8)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)

    images: list[NDArray[np.uint8]] = []
    for k, f in enumerate(picked):
        canvas.restore_region(background)
        rob.set_data(f.p_GR[:, 0], f.p_GR[:, 1])
        sen.set_data(f.p_GS[:, 0], f.p_GS[:, 1])
        link.set_data(f.p_chain[:, 0], f.p_chain[:, 1])
        if f.p_GR_est is None:
            est.set_data([], [])
        else:
            est.set_data(f.p_GR_est[:, 0], f.p_GR_est[:, 1])
        stage = STAGE_NAMES.get(f.stage, f.stage)
        title.set_text(f"{result.scenario}: {result.strategy}, seed {result.seed}, "
                       f"C{f.configuration}/{n_C} {stage}")  # fmt: skip
        for artist in (rob, est, sen, link, title):  # the order a full draw would use
            ax.draw_artist(artist)
        images.append(np.asarray(canvas.buffer_rgba())[..., :3].copy())
        if progress is not None:
            progress(k, len(picked))
    # One palette for the whole GIF (quantizing every frame on its own was as slow as all
    # the drawing): the 256 most frequent colours of the first, middle and last frames,
    # exact, so white stays white and the markers keep their colours; other (anti-aliased)
    # pixels take the nearest palette colour.
    palette = gif_palette([images[0], images[len(images) // 2], images[-1]])
    frames = [palette_image(im, palette) for im in images]
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(out, format="GIF", save_all=True, append_images=frames[1:],
                   duration=int(1000 / fps), loop=0)  # fmt: skip
    return out
