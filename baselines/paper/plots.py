"""The figures: learning curves (paper Fig. 6), reward per target (Fig. 7) and the learned
joint plan on the map (Fig. 3). matplotlib with the Agg backend, small PNGs."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import itertools

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes

from baselines.tabular.stats import Interval, curve_ci, diff_ci
from hadq_env import core
from hadq_env.core import Event, World

__all__ = ["log_bins", "plot_learning_curves", "plot_plan", "plot_targets"]

DPI = 100
AGENT_COLOURS = ("#e6b800", "#2ca02c", "#1f77b4", "#d62728", "#9467bd", "#8c564b")


def interval_bars(
    ax: Axes, xs: Sequence[float], intervals: Sequence[Interval], width: float, label: str
) -> None:
    """Bars at ``xs`` of the intervals' means, their 95% ranges as error bars (the studies' bar charts)."""
    ax.bar(
        xs,
        [iv.mean for iv in intervals],
        width,
        yerr=[[iv.mean - iv.lo for iv in intervals], [iv.hi - iv.mean for iv in intervals]],
        capsize=3,
        label=label,
    )


def log_bins(curves: np.ndarray, n_bins: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """Average each row of ``curves`` (seeds x episodes) over logarithmically spaced bins of
    episodes: single episodes at the start, wide bins at the end. Returns (episode at the
    bin's geometric centre, seeds x bins)."""
    episodes = curves.shape[-1]
    edges = np.unique(np.round(np.geomspace(1, episodes + 1, n_bins + 1)).astype(int)) - 1
    edges[-1] = episodes
    means = np.stack([curves[..., lo:hi].mean(axis=-1) for lo, hi in itertools.pairwise(edges)], -1)
    centres = np.sqrt(edges[:-1] + 1.0) * np.sqrt(edges[1:] * 1.0)
    return centres, means


def _band(ax: Axes, x: np.ndarray, curves: np.ndarray, label: str, colour: str) -> None:
    m, lo, hi = curve_ci(curves)
    ax.plot(x, m, color=colour, lw=1.2, label=label)
    ax.fill_between(x, lo, hi, color=colour, alpha=0.25, lw=0)


def plot_learning_curves(
    path: Path, series: Sequence[tuple[str, str, np.ndarray]], early: int, late: int
) -> None:
    """``series``: (label, short label, totals as seeds x episodes). Panels: smoothed
    per-episode total, its running accumulation, and (with two series) the accumulated
    difference of the first minus the second."""
    colours = ("#1f77b4", "#d62728", "#2ca02c")
    n_panels = 3 if len(series) == 2 else 2
    fig, axes = plt.subplots(1, n_panels, figsize=(4.2 * n_panels, 3.4), dpi=DPI)
    episodes = series[0][2].shape[1]
    x = np.arange(1, episodes + 1)
    for (label, _, totals), colour in zip(series, colours, strict=False):
        centres, binned = log_bins(totals)
        _band(axes[0], centres, binned, label, colour)
        _band(axes[1], x, np.cumsum(totals, axis=1), label, colour)
    n_seeds = series[0][2].shape[0]
    axes[0].set_title("total reward per episode\n(mean over log-spaced bins of episodes)", fontsize=9)
    axes[0].set_xscale("log")  # shows the early transient and the flat end in one panel
    axes[1].set_title("accumulated total reward", fontsize=9)
    for ax in axes[:2]:
        ax.axvspan(1, early, color="grey", alpha=0.12, lw=0)
        ax.axvspan(episodes - late + 1, episodes, color="grey", alpha=0.12, lw=0)
    if n_panels == 3:
        (_, l1, a), (_, l2, b) = series
        ca, cb = np.cumsum(a, axis=1), np.cumsum(b, axis=1)
        idx = np.unique(np.linspace(0, episodes - 1, min(episodes, 300)).astype(int))
        ivs = [diff_ci(ca[:, i], cb[:, i]) for i in idx]
        m = np.array([iv.mean for iv in ivs])
        axes[2].plot(x[idx], m, color="k", lw=1.2)
        axes[2].fill_between(x[idx], [iv.lo for iv in ivs], [iv.hi for iv in ivs], color="k", alpha=0.2, lw=0)
        axes[2].axhline(0, color="grey", lw=0.8)
        axes[2].set_title(f"accumulated {l1} - {l2}", fontsize=9)
        axes[2].axvspan(1, early, color="grey", alpha=0.12, lw=0)
    for ax in axes:
        ax.set_xlabel("episode" + (" (log scale)" if ax is axes[0] else ""), fontsize=9)
        ax.tick_params(labelsize=8)
    axes[0].set_ylabel("reward (sum over agents)", fontsize=9)
    axes[0].legend(fontsize=8, loc="lower right")
    fig.suptitle(f"Experiments 1 and 2 (cf. paper Fig. 6): mean and 95% CI over {n_seeds} seeds", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_targets(
    path: Path,
    counts: Sequence[int],
    per_target: Sequence[tuple[float, float, float]],
    paper: dict[int, float],
    n_seeds: int,
) -> None:
    """Greedy total reward / number of h+m targets (mean, 95% CI) beside the paper's Table II."""
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(8.4, 3.4), dpi=DPI)
    m = np.array([p[0] for p in per_target])
    lo = np.array([p[1] for p in per_target])
    hi = np.array([p[2] for p in per_target])
    ax.errorbar(counts, m, yerr=[m - lo, hi - m], fmt="o-", color="#d62728", capsize=3, lw=1.2)
    ax.set_title(f"ours: greedy policy, mean and 95% CI over {n_seeds} seeds", fontsize=9)
    xs = sorted(paper)
    bx.plot(xs, [paper[k] for k in xs], "s--", color="#555555")
    bx.set_title("paper, Table II (as printed)", fontsize=9)
    for a in (ax, bx):
        a.set_xlabel("number of h + m targets", fontsize=9)
        a.set_ylabel("total reward / targets", fontsize=9)
        a.set_xticks(sorted(set(counts) | set(xs)))
        a.tick_params(labelsize=8)
        a.grid(alpha=0.3)
    fig.suptitle("Experiment 3 (cf. paper Fig. 7)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _background(ax: Axes, world: World) -> None:
    """The map at the start of an episode, as ``hadq_env.render.rgb_array`` draws it, with each
    target's kind written beside it."""
    from hadq_env import render

    extent = (-0.5, world.cols - 0.5, world.rows - 0.5, -0.5)
    for j, cell in enumerate(world.target_cell):
        r, c = divmod(cell, world.cols)
        ax.text(c + 0.32, r - 0.3, world.kinds[world.target_kind[j]], fontsize=7, ha="center", va="center")
    ax.imshow(render.rgb_array(world, core.reset(world)), extent=extent, interpolation="nearest")


def plot_plan(
    path: Path,
    world: World,
    agents: Sequence[str],
    trajectory: Sequence[Sequence[tuple[int, int]]],
    events: Sequence[Sequence[int]],
    title: str,
) -> None:
    """Each agent's greedy path as a line (offset a little per agent so shared cells stay
    readable), with its clears (star) and partial/joint visits (diamond) marked."""
    fig, ax = plt.subplots(figsize=(4.6, 4.9), dpi=DPI)
    _background(ax, world)
    n = len(agents)
    for i, (name, cells) in enumerate(zip(agents, trajectory, strict=True)):
        colour = AGENT_COLOURS[world.agent_type[i] % len(AGENT_COLOURS)]
        off = (i - (n - 1) / 2) * 0.16
        ys = np.array([r for r, _ in cells], dtype=float) + off
        xs = np.array([c for _, c in cells], dtype=float) + off
        ax.plot(xs, ys, "-", color=colour, lw=2.2, alpha=0.95, label=f"{name} ({len(cells) - 1} steps)")
        ax.plot(xs, ys, "-", color="black", lw=0.5)
        mid = max(1, len(xs) // 2)
        if len(xs) > 1:
            ax.annotate(
                "",
                xy=(xs[mid], ys[mid]),
                xytext=(xs[mid - 1], ys[mid - 1]),
                arrowprops={"arrowstyle": "->", "color": "black", "lw": 1.0},
            )
        for k, e in enumerate(events[i]):
            x, y = xs[k + 1], ys[k + 1]
            if e == Event.CLEAR:
                ax.plot(x, y, "*", color=colour, mec="black", ms=11, mew=0.7)
            elif e in (Event.PARTIAL, Event.VISIT):
                ax.plot(x, y, "D", color=colour, mec="black", ms=6, mew=0.7)
    ax.set_xticks(range(world.cols))
    ax.set_yticks(range(world.rows))
    ax.tick_params(labelsize=7)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.06), ncol=2, frameon=False)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
