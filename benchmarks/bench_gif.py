"""Writing ``run.gif`` (``tetherswarm run --animate``): blitted frames against full redraws.

One fig11 run (seed 11) with its frames recorded; then the same frames written twice:

- ``animate_run`` as shipped: the world, desired positions, axes and legend drawn once, each
  frame restoring that background and drawing the moving artists and the title, every frame
  mapped onto one exact palette;
- the reference it replaced: ``FuncAnimation.save`` with ``PillowWriter``, which redraws the
  whole figure twice per frame and lets Pillow quantize each frame on its own.

Prints wall and CPU seconds of both, their ratio, the frame count and the file sizes;
never asserts (machine load changes times).

    python benchmarks/bench_gif.py
"""

from __future__ import annotations

import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from tetherswarm.experiments.scenario import builtin_scenario_path, load_scenario
from tetherswarm.experiments.single_run import run_scenario
from tetherswarm.plotting.run import STAGE_NAMES, animate_run, animation_frames, draw_world


def full_redraw_gif(result: Any, path: Path, max_frames: int = 120, fps: int = 10,
                    dpi: int = 70) -> Path:  # fmt: skip
    """The same picture written the way ``animate_run`` did before blitting."""
    picked = animation_frames(result, max_frames)
    world = result.world
    X_all = np.concatenate([f[2][:, :2] for f in result.frames])
    lo, hi = X_all.min(axis=0), X_all.max(axis=0)
    if world.landmarks:
        lo, hi = np.minimum(lo, world.p_GL.min(axis=0)), np.maximum(hi, world.p_GL.max(axis=0))
    pad = 0.08 * float(np.max(hi - lo)) + 50.0
    fig = Figure(figsize=(7.5, 5.0))
    FigureCanvasAgg(fig)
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
    (rob,) = ax.plot([], [], "o", color="tab:red", markersize=4, label="robots (true)")
    (est,) = ax.plot([], [], "+", color="k", markersize=5, label="robots (estimate, last fix)")
    (sen,) = ax.plot([], [], "s", color="tab:green", markersize=4, label="sensors (true)")
    (link,) = ax.plot([], [], "-", color="tab:green", linewidth=0.8, label="tether")
    title = ax.set_title("", fontsize=9)
    ax.legend(loc="upper left", fontsize=6, framealpha=0.8)
    n_C = len(result.configurations)

    def update(k: int) -> tuple[Any, ...]:
        f = picked[k]
        rob.set_data(f.p_GR[:, 0], f.p_GR[:, 1])
        sen.set_data(f.p_GS[:, 0], f.p_GS[:, 1])
        link.set_data(f.p_chain[:, 0], f.p_chain[:, 1])
        est.set_data(*(([], []) if f.p_GR_est is None else (f.p_GR_est[:, 0], f.p_GR_est[:, 1])))
        title.set_text(f"{result.scenario}: {result.strategy}, seed {result.seed}, "
                       f"C{f.configuration}/{n_C} {STAGE_NAMES.get(f.stage, f.stage)}")  # fmt: skip
        return rob, sen, link, est, title

    anim = FuncAnimation(fig, update, frames=len(picked), blit=False)
    anim.save(str(path), writer=PillowWriter(fps=fps), dpi=dpi)
    return path


def timed(fn: Callable[[], Any]) -> tuple[float, float]:
    """Wall and CPU seconds of one call."""
    w0, c0 = time.perf_counter(), time.process_time()
    fn()
    return time.perf_counter() - w0, time.process_time() - c0


def main() -> None:
    setup = load_scenario(builtin_scenario_path("fig11")).setup()
    result = run_scenario(setup, strategy="tether", seed=11, record_frames=True)
    n = len(animation_frames(result))
    with tempfile.TemporaryDirectory() as tmp:
        new, old = Path(tmp) / "blitted.gif", Path(tmp) / "redrawn.gif"
        w_new, c_new = timed(lambda: animate_run(result, new))
        w_old, c_old = timed(lambda: full_redraw_gif(result, old))
        print(f"fig11 seed 11: {len(result.frames)} recorded frames, {n} in the GIF")
        print(f"blitted (animate_run): wall {w_new:6.2f} s  CPU {c_new:6.2f} s  "
              f"{new.stat().st_size / 1e3:.0f} kB")
        print(f"full redraws (before): wall {w_old:6.2f} s  CPU {c_old:6.2f} s  "
              f"{old.stat().st_size / 1e3:.0f} kB")
        print(f"CPU ratio before / after: {c_old / c_new:.1f}")


if __name__ == "__main__":
    main()
