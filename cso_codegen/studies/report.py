"""Figures of the studies: tuner convergence, Pareto front, tuned beside starting run,
sweep heat maps and robustness distributions (PNG, matplotlib's Agg backend)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def convergence_plot(evaluations: list[dict], generations: list[dict], path: Path) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    J = np.array([e["J"] for e in evaluations])
    feasible = np.array([e["feasible"] for e in evaluations])
    index = np.arange(J.size)
    ax.semilogy(index[feasible], J[feasible], ".", ms=3, color="tab:blue", label="feasible")
    if (~feasible).any():
        ax.semilogy(index[~feasible], J[~feasible], ".", ms=3, color="tab:red",
                    label="infeasible (J ≥ 1000)")
    ax.semilogy(index, np.minimum.accumulate(J), "k-", lw=1.5, label="best so far")
    ax.axhline(J[0], color="tab:gray", ls="--", lw=1, label="first guess")
    ax.set_xlabel("evaluation (gain set)")
    ax.set_ylabel("objective J")
    ax.set_title("CMA-ES convergence")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def pareto_plot(evaluations, front, feasible, best, path: Path) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    if feasible:
        pts = np.array([[e["mean_error"], e["variation"]] for e in feasible])
        ax.plot(pts[:, 1], pts[:, 0], ".", ms=3, color="tab:blue", alpha=0.5,
                label="feasible gain sets")
        order = front[np.argsort(pts[front, 1])]
        ax.plot(pts[order, 1], pts[order, 0], "o-", ms=4, color="tab:orange",
                label="Pareto front")
    seed = evaluations[0]
    ax.plot(seed["variation"], seed["mean_error"], "s", color="k", label="first guess")
    ax.plot(best["variation"], best["mean_error"], "*", ms=12, color="tab:green",
            label="chosen (min J)")
    ax.set_xlabel("input variation of the worst joint, mean over scenarios "
                  "(× the limit 3 u_max/s)")
    ax.set_ylabel("error after settling, mean over scenarios (× band)")
    ax.set_title("error vs input variation (pareto/: a gain file per front point)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def tuned_vs_start_plot(robot, experiment, start_gains, tuned_gains, path: Path) -> None:
    """Tracking error and input of the nominal run, first guess beside tuned gains."""
    from ..runtime.experiment.task import task_angle_mask
    from ..runtime.loop.closed_loop import run_closed_loop

    plt = _pyplot()
    mask = task_angle_mask(robot.manifest)
    scale = np.where(mask, 180 / math.pi, 1e3)
    runs = [("first guess", run_closed_loop(experiment, robot=robot, gains=start_gains)),
            ("tuned", run_closed_loop(experiment, robot=robot, gains=tuned_gains))]
    n = robot.dof
    fig, axes = plt.subplots(2, 2, figsize=(11, 6), sharex=True)
    for col, (label, result) in enumerate(runs):
        t = result.series["t"]
        for i in range(n):
            axes[0, col].plot(t, result.series["tracking_error"][:, i] * scale[i],
                              lw=0.8, label=f"x{i + 1} [{'°' if mask[i] else 'mm'}]")
            axes[1, col].plot(t, result.series["u"][:, i], lw=0.8, label=f"u{i + 1}")
        te = result.metrics["tracking_error"]
        worst = np.asarray(te["max_abs_after_settle"], dtype=float) * scale
        axes[0, col].set_title(f"{label}: max after {experiment.settle_time:g} s "
                               f"{' / '.join(f'{v:.2f}' for v in worst)}, "
                               f"{100 * te['share_all_inside_band']:.1f}% in band",
                               fontsize=9)
        axes[0, col].set_ylim(-2, 2)
        axes[0, col].axhline(1, color="k", lw=0.5, ls=":")
        axes[0, col].axhline(-1, color="k", lw=0.5, ls=":")
        axes[1, col].set_xlabel("t [s]")
    axes[0, 0].set_ylabel("tracking error [mm, °]")
    axes[1, 0].set_ylabel("input [V]")
    axes[0, 1].legend(fontsize=7, loc="upper right")
    axes[1, 1].legend(fontsize=7, loc="upper right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def heat_map(x_name, x_values, y_name, y_values, grid: np.ndarray, metric: str,
             path: Path) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 4.5))
    image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis",
                      extent=(-0.5, len(x_values) - 0.5, -0.5, len(y_values) - 0.5))
    ax.set_xticks(range(len(x_values)), [f"{v:.3g}" for v in x_values], fontsize=7)
    ax.set_yticks(range(len(y_values)), [f"{v:.3g}" for v in y_values], fontsize=7)
    for (j, i), value in np.ndenumerate(grid):
        ax.text(i, j, "fail" if np.isnan(value) else f"{value:.3g}", ha="center",
                va="center", fontsize=6, color="w")
    ax.set_xlabel(x_name)
    ax.set_ylabel(y_name)
    ax.set_title(metric, fontsize=9)
    fig.colorbar(image, ax=ax)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def line_plot(x_name, x_values, series: dict[str, np.ndarray], path: Path) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(len(series), 1, figsize=(6, 2.2 * len(series)), sharex=True)
    axes = np.atleast_1d(axes)
    for ax, (metric, values) in zip(axes, series.items()):
        ax.plot(x_values, values, "o-", ms=3)
        ax.set_ylabel(metric, fontsize=8)
    axes[-1].set_xlabel(x_name)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def distributions_plot(metrics: dict[str, np.ndarray], path: Path, title: str) -> None:
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.2 * len(metrics), 3))
    axes = np.atleast_1d(axes)
    for ax, (name, values) in zip(axes, metrics.items()):
        values = values[np.isfinite(values)]
        ax.hist(values, bins=20, color="tab:blue", alpha=0.8)
        ax.set_xlabel(name, fontsize=8)
    axes[0].set_ylabel("plants")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
