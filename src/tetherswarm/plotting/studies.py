"""Figures of the Monte Carlo studies, drawn like the paper's (99 % confidence-interval bars).

Every function takes the ``summary.json`` content of a study. :func:`plot_summary` picks the
figure by ``summary["experiment"]`` from :data:`PLOTTERS` (a module that adds a study may add
its figure there) and falls back to a generic per-configuration plot.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

Summary = Mapping[str, Any]


def _subplots(*args: Any, figsize: tuple[float, float], **kw: Any) -> tuple[Figure, Any]:
    """Make a figure without pyplot (no global state, no display backend needed)."""
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(*args, **kw)


def _series(
    summary: Summary, strategy: str, metric: str
) -> tuple[list[float], list[float], list[tuple[float, float]]]:
    """``(x, mean, (lower, upper) bar lengths)`` of one strategy and metric by configuration."""
    pts = sorted(
        (r["configuration"], r["mean"], r["ci99"])
        for r in summary["rows"]
        if r["strategy"] == strategy
        and r["metric"] == metric
        and r["configuration"] is not None
        and r["mean"] is not None
    )
    x = [float(c) for c, _, _ in pts]
    m = [float(v) for _, v, _ in pts]
    err = [(v - ci[0], ci[1] - v) if ci else (0.0, 0.0) for _, v, ci in pts]
    return x, m, err


def _errorbar(ax: Any, summary: Summary, strategy: str, metric: str, **style: Any) -> bool:
    x, m, err = _series(summary, strategy, metric)
    if not x:
        return False
    yerr = [[e[0] for e in err], [e[1] for e in err]]
    ax.errorbar(x, m, yerr=yerr, capsize=4, linestyle="none", **style)
    return True


def _row(summary: Summary, strategy: str, metric: str, configuration: Any = None) -> Any:
    for r in summary["rows"]:
        if (
            r["strategy"] == strategy
            and r["metric"] == metric
            and r["configuration"] == configuration
        ):
            return r
    return None


def _caption(fig: Figure, summary: Summary) -> None:
    fig.suptitle(summary.get("title", summary["experiment"]), fontsize=10)
    fig.text(
        0.99,
        0.005,
        f"{summary['trials']} runs, seed {summary['seed']}; bars: 99 % CI of the mean",
        ha="right",
        va="bottom",
        fontsize=7,
        color="0.4",
    )


def plot_fig8(summary: Summary) -> Figure:
    """Fig. 8: motion error ``e_m1`` versus correction step (0: after the initial motion)."""
    fig, ax = _subplots(figsize=(5.5, 4))
    steps = sorted(
        int(r["metric"].removeprefix("e_m_step"))
        for r in summary["rows"]
        if r["metric"].startswith("e_m_step") and r["strategy"] == "tether"
    )
    for metric, label, style in (
        ("e_m_step", "true motion error $e_{m1}$ (17)", dict(marker="o", color="tab:red")),
        ("e_l_step", "localization error $e_{l1}$ (6)", dict(marker="s", color="tab:blue",
                                                             mfc="none")),
    ):
        xs, ms, lo, hi = [], [], [], []
        for k in steps:
            r = _row(summary, "tether", f"{metric}{k}", 1)
            if r is None or r["mean"] is None:
                continue
            xs.append(k)
            ms.append(r["mean"])
            ci = r["ci99"] or [r["mean"], r["mean"]]
            lo.append(r["mean"] - ci[0])
            hi.append(ci[1] - r["mean"])
        if xs:
            ax.errorbar(xs, ms, yerr=[lo, hi], capsize=4, label=label, **style)
    e_l = _row(summary, "tether", "e_l", 1)
    if e_l is not None and e_l["mean"] is not None:
        ax.axhline(e_l["mean"], color="tab:blue", linestyle="--", linewidth=1,
                   label="final localization error $e_{l1}$ (6)")
        if e_l["ci99"]:
            ax.axhspan(*e_l["ci99"], color="tab:blue", alpha=0.12)
    ax.set_xlabel("corrective motion step")
    ax.set_ylabel("error [mm]")
    ax.set_xticks(steps)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _caption(fig, summary)
    return fig


def plot_fig11(summary: Summary) -> Figure:
    """Fig. 11: open loop (green diamonds), initial (blue stars), corrected (red dots)."""
    fig, ax = _subplots(figsize=(6.5, 4))
    _errorbar(ax, summary, "open_loop", "e_m", marker="D", color="tab:green",
              label="open-loop control")
    _errorbar(ax, summary, "tether", "e_m_initial", marker="*", markersize=10, color="tab:blue",
              label="closed loop, after initial motion")
    _errorbar(ax, summary, "tether", "e_m", marker="o", color="tab:red",
              label="closed loop, after corrections")
    _errorbar(ax, summary, "inchworm", "e_m", marker="^", color="tab:orange",
              label="anchor-based (inchworm), after corrections")
    _finish_per_configuration(ax, summary)
    _caption(fig, summary)
    return fig


#: The ``inchworm`` study's strategies: label -> (legend, marker, colour).
INCHWORM_STYLE = {
    "open_loop": ("open loop", "D", "tab:green"),
    "tether": ("tether strategy", "o", "tab:red"),
    "inchworm": ("inchworm, optimal anchors", "^", "tab:orange"),
    "inchworm_alternate": ("inchworm, alternating halves", "v", "tab:brown"),
    "inchworm_variance": ("inchworm, first criterion", "<", "tab:olive"),
}


def plot_inchworm(summary: Summary) -> Figure:
    """``p_m`` (eq. 19) up to each configuration for the three strategies, on one plot."""
    fig, ax = _subplots(figsize=(6.5, 4))
    for k, (label, (legend, marker, color)) in enumerate(INCHWORM_STYLE.items()):
        x, m, err = _series(summary, label, "p_m_upto")
        if x:
            ax.errorbar([v + 0.06 * (k - 2) for v in x], m,
                        yerr=[[e[0] for e in err], [e[1] for e in err]], capsize=3,
                        marker=marker, color=color, label=legend)  # fmt: skip
    ax.set_yscale("log")
    configs = sorted({r["configuration"] for r in summary["rows"]
                      if r["configuration"] is not None})  # fmt: skip
    ax.set_xticks(configs)
    ax.set_xlabel("configuration number")
    ax.set_ylabel("$p_m$ (19) up to the configuration")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _caption(fig, summary)
    return fig


def plot_fig16(summary: Summary) -> Figure:
    """Fig. 16: corrected error with static (purple) vs mobile (red) sensors; sensors used."""
    fig, (ax, ax2) = _subplots(
        2, 1, figsize=(6.5, 5.5), sharex=True, gridspec_kw={"height_ratios": [2.2, 1]}
    )
    _errorbar(ax, summary, "static", "e_m", marker="D", color="tab:purple",
              label="static sensors")
    _errorbar(ax, summary, "tether", "e_m", marker="o", color="tab:red", label="mobile sensors")
    _finish_per_configuration(ax, summary, xlabel=False)
    for offset, strategy, color in ((-0.18, "static", "tab:purple"), (0.18, "tether", "tab:red")):
        x, m, _ = _series(summary, strategy, "sensors_used")
        if x:
            ax2.bar([v + offset for v in x], m, width=0.34, color=color, alpha=0.7,
                    label=strategy)
    ax2.set_ylabel("sensors used")
    ax2.set_xlabel("configuration number")
    ax2.grid(alpha=0.3, axis="y")
    _caption(fig, summary)
    return fig


def _finish_per_configuration(ax: Any, summary: Summary, xlabel: bool = True) -> None:
    ys = [r["mean"] for r in summary["rows"] if r["metric"] in ("e_m", "e_m_initial")
          and r["configuration"] is not None and r["mean"]]
    if ys and max(ys) / max(min(ys), 1e-9) > 50:
        ax.set_yscale("log")
    else:
        ax.set_ylim(bottom=0)
    configs = sorted(
        {r["configuration"] for r in summary["rows"] if r["configuration"] is not None}
    )
    ax.set_xticks(configs)
    if xlabel:
        ax.set_xlabel("configuration number")
    ax.set_ylabel("swarm-motion error $e_{mi}$ [mm]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


#: Table I of the paper: strategy -> (sample mean, sample std, 99 % CI of the mean).
PAPER_TABLE1 = {
    "closed_loop": (0.074, 0.037, (0.070, 0.078)),
    "open_loop": (0.659, 0.436, (0.608, 0.709)),
}


def plot_table1(summary: Summary) -> Figure:
    """Table I as a figure: ``p_m`` per strategy with 99 % CIs, the paper's values beside."""
    fig, ax = _subplots(figsize=(6.5, 4))
    rows = [r for r in summary["rows"] if r["metric"] == "p_m" and r["mean"] is not None]
    for k, r in enumerate(rows):
        ci = r["ci99"] or [r["mean"], r["mean"]]
        ax.errorbar([k], [r["mean"]], yerr=[[r["mean"] - ci[0]], [ci[1] - r["mean"]]],
                    marker="o", capsize=6, color="tab:red" if r["strategy"] != "open_loop"
                    else "tab:green", label="ours" if k == 0 else None)
        if r["strategy"].startswith("inchworm"):
            continue  # not in the paper's Table I
        paper = PAPER_TABLE1["open_loop" if r["strategy"] == "open_loop" else "closed_loop"]
        ax.errorbar([k + 0.2], [paper[0]], yerr=[[paper[0] - paper[2][0]], [paper[2][1] -
                    paper[0]]], marker="s", mfc="none", capsize=6, color="0.35",
                    label="paper (Table I)" if k == 0 else None)
    ax.set_xticks(range(len(rows)), [r["strategy"] for r in rows], fontsize=8)
    ax.set_ylabel("swarm-motion performance $p_m$ (19)")
    ax.set_yscale("log")
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    _caption(fig, summary)
    return fig


def _crlb_line(ax: Any, summary: Summary, strategy: str, x_of: Mapping[Any, float],
               **style: Any) -> None:
    pts = sorted(
        (x_of[r["configuration"]], r["value"])
        for r in summary.get("rms", [])
        if r["strategy"] == strategy and r["metric"] == "crlb_rms" and r["value"] is not None
        and r["configuration"] in x_of
    )
    if pts:
        ax.plot(*zip(*pts, strict=True), **style)


def _distances(summary: Summary, strategy: str) -> dict[Any, float]:
    return {
        r["configuration"]: r["mean"]
        for r in summary["rows"]
        if r["strategy"] == strategy and r["metric"] == "distance"
    }


def _distance_series(summary: Summary, strategy: str, metric: str) -> tuple[Any, Any, Any]:
    dist = _distances(summary, strategy)
    x, m, err = [], [], []
    for r in summary["rows"]:
        if r["strategy"] == strategy and r["metric"] == metric and r["mean"] is not None:
            ci = r["ci99"] or [r["mean"], r["mean"]]
            x.append(dist.get(r["configuration"], r["configuration"]))
            m.append(r["mean"])
            err.append((r["mean"] - ci[0], ci[1] - r["mean"]))
    return x, m, [[e[0] for e in err], [e[1] for e in err]]


_EST_STYLE = {"paper": dict(marker="o", color="tab:red"), "joint": dict(marker="^",
              color="tab:blue")}


def _connected_note(ax: Any, summary: Summary, strategy: str) -> None:
    r = _row(summary, strategy, "connected")
    if r is not None and r["mean"] is not None:
        ax.set_title(f"chain connected in {r['mean']:.0%} of trials; solid: those trials, "
                     "dotted: all", fontsize=8)


def plot_a1_length(summary: Summary) -> Figure:
    """Fig. A1(a): error of each sensor versus its distance to the home base."""
    fig, ax = _subplots(figsize=(5.5, 4))
    for est in summary["settings"]["estimators"]:
        x, m, yerr = _distance_series(summary, est, "e_l")
        ax.errorbar(x, m, yerr=yerr, capsize=4, linestyle="-", label=f"{est} estimator",
                    **_EST_STYLE.get(est, {}))
        x, m, _ = _distance_series(summary, est, "e_l_all")
        style = {**_EST_STYLE.get(est, {}), "mfc": "none", "alpha": 0.5}
        ax.plot(x, m, linestyle=":", label=f"{est}, all trials (broken chains too)", **style)
    _connected_note(ax, summary, "tether")
    dist = _distances(summary, "crlb")
    _crlb_line(ax, summary, "crlb", dist, color="k", linestyle="--",
               label="Cramér-Rao bound (RMS)")
    ax.set_xlabel("distance of the sensor to the home base [mm]")
    ax.set_ylabel("localization error $e_{lS_k}$ (A1) [mm]")
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _caption(fig, summary)
    return fig


def plot_a1_landmark(summary: Summary) -> Figure:
    """Fig. A1(b): error versus distance, home base and landmarks of variance 1x-3x."""
    ests = summary["settings"]["estimators"]
    fig, axes = _subplots(1, len(ests), figsize=(5.2 * len(ests), 4), sharey=True,
                             squeeze=False)
    colors = {"L0": "k", "L1": "tab:blue", "L2": "tab:orange", "L3": "tab:red"}
    names = {"L0": "home base L0", "L1": "L1 ($\\sigma^2_{out}=\\sigma^2_{int}$)",
             "L2": "L2 ($2\\sigma^2_{int}$)", "L3": "L3 ($3\\sigma^2_{int}$)"}
    for ax, est in zip(axes[0], ests, strict=True):
        for label, color in colors.items():
            x, m, yerr = _distance_series(summary, f"{est}:{label}", "e_l")
            if not x:
                continue
            ax.errorbar(x, m, yerr=yerr, capsize=3, marker="o", color=color, label=names[label])
            _crlb_line(ax, summary, f"crlb:{label}", _distances(summary, f"crlb:{label}"),
                       color=color, linestyle=":", alpha=0.8)
        delta = summary.get("delta", {}).get(est, {})
        r = _row(summary, "tether:L0", "connected")
        share = "" if r is None or r["mean"] is None else f"; chains connected: {r['mean']:.0%}"
        ax.set_title(f"{est} estimator (dotted: Cramér-Rao bound, RMS{share})\n"
                     + ", ".join(f"δ({k})={v:.4f}" for k, v in delta.items()), fontsize=8)
        ax.set_xlabel("distance of the sensor to the connectivity point [mm]")
        ax.grid(alpha=0.3)
        ax.set_ylim(bottom=0)
    axes[0][0].set_ylabel("localization error $e_{lS_k}$ (A1) [mm]")
    axes[0][0].legend(fontsize=8)
    _caption(fig, summary)
    return fig


def plot_a1_nodes(summary: Summary) -> Figure:
    """Fig. A1(c): tip-sensor error versus number of nodes."""
    fig, ax = _subplots(figsize=(6.5, 4.8))
    for est in summary["settings"]["estimators"]:
        _errorbar(ax, summary, est, "e_l_tip", label=f"{est} estimator",
                  **_EST_STYLE.get(est, {}))
        x, m, _ = _series(summary, est, "e_l_tip_all")
        style = {**_EST_STYLE.get(est, {}), "mfc": "none", "alpha": 0.5}
        ax.plot(x, m, linestyle=":", label=f"{est}, all trials (broken chains too)", **style)
    x, m, _ = _series(summary, "tether", "connected")
    if x:
        parts = [f"{int(c)}: {v:.0%}" for c, v in zip(x, m, strict=True)]
        lines = [", ".join(parts[k:k + 5]) for k in range(0, len(parts), 5)]
        ax.set_title("chain connected, by number of nodes (solid: those trials, dotted: all)\n"
                     + "\n".join(lines), fontsize=7)  # fmt: skip
    counts = sorted({r["configuration"] for r in summary["rows"] if r["strategy"] == "crlb"})
    _crlb_line(ax, summary, "crlb", {c: float(c) for c in counts}, color="k", linestyle="--",
               label="Cramér-Rao bound (RMS)")
    ax.set_xlabel("number of nodes $n_N$")
    ax.set_ylabel("tip-sensor localization error (A1) [mm]")
    ax.set_xticks(counts)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    _caption(fig, summary)
    return fig


def plot_faults(summary: Summary) -> Figure:
    """Faults study: success rate per fault kind with and without its remedy, and e_m.

    Left: the fraction of runs that reached the last configuration with every corrected
    error within the success bound (Wilson 99 % interval). Right: the corrected motion error
    per configuration.
    """
    fig, (left, right) = _subplots(1, 2, figsize=(11, 4.2), width_ratios=(1, 2))
    kinds: dict[str, None] = {}
    for r in summary["rows"]:
        if ":" in r["strategy"]:
            kinds.setdefault(r["strategy"].split(":", 1)[0])
    colours = {k: f"C{n}" for n, k in enumerate(kinds)}
    for n, kind in enumerate(kinds):
        for v, (variant, fill) in enumerate((("with", "full"), ("without", "none"))):
            r = _row(summary, f"{kind}:{variant}", "success")
            if r is None or r["mean"] is None:
                continue
            lo, hi = r["ci99"] or (r["mean"], r["mean"])
            xpos = n + (v - 0.5) * 0.35
            left.bar(xpos, r["mean"], width=0.33, color=colours[kind],
                     alpha=1.0 if variant == "with" else 0.35, edgecolor=colours[kind])
            left.errorbar([xpos], [r["mean"]], yerr=[[r["mean"] - lo], [hi - r["mean"]]],
                          color="k", capsize=3, linestyle="none")  # fmt: skip
            x, m, err = _series(summary, f"{kind}:{variant}", "e_m")
            if x:
                right.errorbar([c + (v - 0.5) * 0.2 for c in x], m,
                               yerr=[[e[0] for e in err], [e[1] for e in err]], capsize=3,
                               marker="o", fillstyle=fill, linestyle="none",
                               color=colours[kind], label=f"{kind}, {variant} remedy")  # fmt: skip
    left.set_xticks(range(len(kinds)), [k.replace("_", " ") for k in kinds], fontsize=8)
    left.set_ylim(0, 1.05)
    left.set_ylabel("success rate (fraction of runs)")
    from matplotlib.patches import Patch

    left.legend(handles=[Patch(color="0.3", label="with remedy (left bar)"),
                         Patch(color="0.3", alpha=0.35, label="without (right bar)")],
                fontsize=7, loc="lower left")  # fmt: skip
    left.grid(alpha=0.3, axis="y")
    right.set_xlabel("configuration")
    right.set_ylabel("corrected motion error $e_{mi}$ [mm]")
    right.grid(alpha=0.3)
    right.legend(fontsize=7, ncol=2)
    _caption(fig, summary)
    return fig


def plot_generic(summary: Summary) -> Figure:
    """Every (strategy, metric) with configurations, as points with 99 % CI bars."""
    fig, ax = _subplots(figsize=(6.5, 4))
    seen: dict[tuple[str, str], None] = {}
    for r in summary["rows"]:
        if r["configuration"] is not None:
            seen.setdefault((r["strategy"], r["metric"]))
    for strategy, metric in seen:
        _errorbar(ax, summary, strategy, metric, marker="o", label=f"{strategy} {metric}")
    ax.set_xlabel("configuration")
    ax.grid(alpha=0.3)
    if seen:
        ax.legend(fontsize=7)
    _caption(fig, summary)
    return fig


def plot_generalization(summary: Summary) -> Figure:
    """Draw the generated worlds' error per configuration and the run-level fractions."""
    fig, (ax, ax2) = _subplots(1, 2, figsize=(10, 4), gridspec_kw={"width_ratios": [1.6, 1]})
    _errorbar(ax, summary, "open_loop", "e_m", marker="D", color="tab:green", label="open loop")
    _errorbar(ax, summary, "tether", "e_m", marker="o", color="tab:red", label="tether")
    _errorbar(ax, summary, "inchworm", "e_m", marker="^", color="tab:orange", label="inchworm")
    _finish_per_configuration(ax, summary)
    g = summary.get("generalization", {})
    bars = [("worlds refused", g.get("refusal_rate"), "0.5")]
    for name, text, colour in (("tether", "tether", "tab:red"),
                               ("open_loop", "open loop", "tab:green"),
                               ("inchworm", "inchworm", "tab:orange")):  # fmt: skip
        if name in g:  # a summary from before the inchworm rows has none for it
            bars.append((f"{text}: no known contact", g[name].get("no_known_contact_fraction"),
                         colour))  # fmt: skip
    bars.append(("tether: every tether connected",
                 g.get("tether", {}).get("all_connected_fraction"), "tab:red"))  # fmt: skip
    labels = [label for label, _, _ in bars]
    values = [0.0 if v is None else float(v) for _, v, _ in bars]
    ax2.barh(range(len(bars)), values, color=[c for _, _, c in bars])
    ax2.set_yticks(range(len(bars)), labels, fontsize=8)
    ax2.set_xlim(0, 1)
    ax2.set_xlabel("fraction of worlds / runs")
    ax2.invert_yaxis()
    ax2.grid(alpha=0.3, axis="x")
    _caption(fig, summary)
    return fig


#: Figure of each study; other modules may add theirs.
PLOTTERS: dict[str, Callable[[Summary], Figure]] = {
    "fig8": plot_fig8,
    "fig11": plot_fig11,
    "fig16": plot_fig16,
    "table1": plot_table1,
    "inchworm": plot_inchworm,
    "a1-length": plot_a1_length,
    "a1-landmark": plot_a1_landmark,
    "a1-nodes": plot_a1_nodes,
    "generalization": plot_generalization,
    "faults": plot_faults,
}


def plot_summary(summary: Summary, path: str | os.PathLike[str]) -> Path:
    """Draw the study's figure and save it as a PNG at ``path``; return the path."""
    fig = PLOTTERS.get(summary["experiment"], plot_generic)(summary)
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout(rect=(0, 0.02, 1, 0.95))
    fig.savefig(p, dpi=130)
    return p

