"""Figures (PNG) analogous to paper Figs 3-6."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from .align import DT_S, VARIABLES, truncate  # noqa: E402

LABELS = {"x": "x (m)", "xdot": "xdot (m/s)", "phi": "phi (rad)", "phidot": "phidot (rad/s)"}
MODEL_COLOURS = {"full": "tab:green", "no_impedance": "tab:orange", "rigid": "tab:purple"}


def _band(ax, t, arr, colour, label):
    m, s = arr.mean(0), arr.std(0)
    ax.plot(t, m, color=colour, lw=2, label=label)
    ax.fill_between(t, m - s, m + s, color=colour, alpha=0.2)


def fig3_trials(human: dict, sims: list, path: Path) -> Path:
    """Per block: human trials (grey), human mean +- SD (black), simulated runs (light green),
    simulated mean +- SD (green), for x, xdot, phi, phidot."""
    blocks = sorted(b for b in human if any(s.block == b and s.internal_model == "full" for s in sims))
    fig, axes = plt.subplots(4, max(1, len(blocks)), figsize=(5 * max(1, len(blocks)), 10), squeeze=False)
    for j, b in enumerate(blocks):
        sim = next(s for s in sims if s.block == b and s.internal_model == "full")
        n, (h, r) = truncate([human[b].trials, sim.runs])
        t = np.arange(n) * DT_S
        for i, var in enumerate(VARIABLES):
            ax = axes[i, j]
            for a in h:
                ax.plot(t, a.data[var], color="0.7", lw=0.8)
            for a in r:
                ax.plot(t, a.data[var], color="tab:green", alpha=0.25, lw=0.8)
            _band(ax, t, np.array([a.data[var] for a in h]), "black", "experiment mean ± SD")
            _band(ax, t, np.array([a.data[var] for a in r]), "darkgreen", "OFC (full) mean ± SD")
            ax.set_ylabel(LABELS[var])
            if i == 0:
                ax.set_title(f"Block {b}: {len(h)} trials, {len(r)} runs")
        axes[-1, j].set_xlabel("time from onset (s)")
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig4_errors(summary: dict, path: Path) -> Path:
    """RMSE (top) and nRMSE (bottom) per variable for each block, mean +- SD over trials."""
    full = [s for s in summary["scenarios"] if "rmse" in s]
    fig, axes = plt.subplots(2, max(1, len(full)), figsize=(5 * max(1, len(full)), 6), squeeze=False)
    for j, s in enumerate(full):
        for i, key in enumerate(("rmse", "nrmse")):
            ax = axes[i, j]
            means = [s[key][v]["mean"] for v in VARIABLES]
            sds = [s[key][v]["sd"] for v in VARIABLES]
            ax.bar(VARIABLES, means, yerr=sds, color="tab:green", alpha=0.7, capsize=4)
            for k, v in enumerate(VARIABLES):
                vals = [row[f"{key}_{v}"] for row in s["per_trial"]]
                ax.plot([k] * len(vals), vals, "k.", ms=4)
            ax.set_ylabel("RMSE (state units)" if key == "rmse" else "nRMSE (% of range)")
            ax.set_title(f"Block {s['block']} ({key.upper()}, S1, {len(s['per_trial'])} trials)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig5_velocity(sims: list, path: Path) -> Path:
    """Cart velocity (mean +- SD of the runs) per internal model, true plant fixed; block 3
    (the paper's Fig 5), or the lowest block recorded."""
    fig, ax = plt.subplots(figsize=(7, 4))
    block = 3 if any(s.block == 3 for s in sims) else min((s.block for s in sims), default=3)
    chosen = [s for s in sims if s.block == block]
    if chosen:
        n, sets = truncate([s.runs for s in chosen])
        t = np.arange(n) * DT_S
        for s, runs in zip(chosen, sets):
            _band(ax, t, np.array([a.data["xdot"] for a in runs]), MODEL_COLOURS.get(s.internal_model, "k"),
                  s.internal_model)
    ax.set_xlabel("time from onset (s)")
    ax.set_ylabel("cart velocity (m/s)")
    ax.set_title(f"Cart velocity per internal model (block {block})")
    if chosen:
        ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def fig6_ratios(summary: dict, path: Path) -> Path:
    """Peak1/peak2 box plots: experiment per block and each internal model per block;
    left zoomed to 0.5-2, right on a log scale. A condition without two peaks is named."""
    groups, labels = [], []
    for b, e in sorted(summary["experiment"].items()):
        groups.append(e["peak_ratios"])
        labels.append(f"exp B{b}")
    for s in summary["scenarios"]:
        groups.append(s["peak_ratios"])
        labels.append(f"{s['internal_model']} B{s['block']}")
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for ax, zoom in zip(axes, (True, False)):
        data = [g if g else [np.nan] for g in groups]
        ax.boxplot(data, tick_labels=labels)
        ax.axhline(1.0, ls="--", color="0.5")
        if zoom:
            ax.set_ylim(0.5, 2.0)
            ax.set_title("peak1 / peak2 (zoomed)")
        else:
            ax.set_yscale("log")
            ax.set_title("peak1 / peak2 (log scale)")
        for k, g in enumerate(groups):
            if not g:
                ax.text(k + 1, 1.0, "no 2nd peak", rotation=90, ha="center", va="bottom", fontsize=8)
        ax.tick_params(axis="x", rotation=45)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
