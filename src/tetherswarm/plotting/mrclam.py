"""Pictures of the MRCLAM study: trajectories and error against its bound over time.

Both take a :class:`~tetherswarm.experiments.mrclam.MrclamRun`; nothing here uses pyplot.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

if TYPE_CHECKING:
    from tetherswarm.experiments.mrclam import MrclamRun

#: 95 % quantile of chi-square with 2 degrees of freedom.
_K95 = float(np.sqrt(5.991))


def plot_trajectories(run: MrclamRun, path: str | os.PathLike[str],
                      estimate: str = "joint_smoother") -> Path:
    """Truth, dead reckoning and ``estimate`` of every robot, in metres; saved as PNG."""
    R = run.truth.shape[1]
    fig = Figure(figsize=(3.2 * R, 4.6))
    FigureCanvasAgg(fig)
    dr = run.estimates["dead_reckoning"][0]
    est = run.estimates[estimate][0]
    for i in range(R):
        ax = fig.add_subplot(1, R, i + 1)
        ax.plot(dr[:, i, 0] / 1e3, dr[:, i, 1] / 1e3, color="tab:green", lw=0.7,
                label="dead reckoning")
        ax.plot(run.truth[:, i, 0] / 1e3, run.truth[:, i, 1] / 1e3, color="k", lw=0.9,
                label="truth (Vicon)")
        ax.plot(est[:, i, 0] / 1e3, est[:, i, 1] / 1e3, color="tab:red", lw=0.7, alpha=0.8,
                label=estimate.replace("_", " "))
        ax.set_title(f"robot {i + 1}")
        ax.set_xlim(-3, 7)
        ax.set_ylim(-7, 7)
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        if i == 0:
            ax.set_ylabel("y [m]")
            ax.legend(loc="lower left", fontsize=7)
    fig.suptitle(f"{run.summary['run']}: trajectories")
    fig.tight_layout()
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=110)
    return p


def plot_errors(run: MrclamRun, path: str | os.PathLike[str],
                estimates: tuple[str, ...] = ("joint_causal", "joint_smoother")) -> Path:
    """Position error and its 95 % bound over time, per robot and estimator; saved as PNG.

    The bound drawn is the radius ``sqrt(5.991 * lambda_max(P))`` of the 95 % ellipse's
    major axis; the shaded part is the calibration slice.
    """
    R = run.truth.shape[1]
    fig = Figure(figsize=(12, 2.0 * R))
    FigureCanvasAgg(fig)
    colours = {"joint_causal": "tab:blue", "joint_smoother": "tab:red"}
    for i in range(R):
        ax = fig.add_subplot(R, 1, i + 1)
        for name in estimates:
            X, P = run.estimates[name]
            assert P is not None
            e = np.hypot(*(X[:, i, :2] - run.truth[:, i, :2]).T)
            bound = _K95 * np.sqrt(np.linalg.eigvalsh(P[:, i, :2, :2])[:, -1])
            c = colours.get(name, None)
            ax.plot(run.t, e, color=c, lw=0.6, label=f"{name.replace('_', ' ')} error")
            ax.plot(run.t, bound, color=c, lw=0.6, ls="--", alpha=0.7, label="95 % bound")
        ax.axvspan(run.t[0], run.t_eval, color="0.9")
        ax.set_ylim(0, 600)
        ax.set_ylabel(f"robot {i + 1}\n[mm]")
        if i == 0:
            ax.legend(loc="upper right", ncol=4, fontsize=7)
    ax.set_xlabel("time [s] (grey: calibration slice)")
    fig.suptitle(f"{run.summary['run']}: position error and 95 % bound")
    fig.tight_layout()
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=110)
    return p
