"""The paper's Figs. 3–5 from a simulated run (matplotlib, Agg backend, PNG files).

- Fig. 3: desired (dashed) and actual (solid) p_x, p_y [m] and φ [°] against time;
- Fig. 4: tracking errors Δx (left) and observation errors z (right) per axis, in mm and
  degrees, with the ±1 mm / ±0.5° bands of the paper's claim;
- Fig. 5: the input voltage of each joint, with the amplifier limits if they are in view.

Degrees appear here only, at the edge; the series are SI.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

AXIS_NAMES = ("p_x", "p_y", r"\phi")


def _display(angle_mask: np.ndarray, small: bool) -> tuple[np.ndarray, list[str]]:
    """Scale and unit per task axis: m or mm for positions, degrees for angles."""
    scale = np.where(angle_mask, 180.0 / np.pi, 1e3 if small else 1.0)
    units = ["°" if a else ("mm" if small else "m") for a in angle_mask]
    return scale, units


def _names(n: int) -> list[str]:
    return list(AXIS_NAMES[:n]) if n <= len(AXIS_NAMES) else [f"x_{i + 1}" for i in range(n)]


def fig3_tracking(result, path: Path) -> Path:
    s = result.series
    mask = _angle_mask(result)
    scale, units = _display(mask, small=False)
    n = len(mask)
    fig, axes = plt.subplots(n, 1, figsize=(6.5, 2.3 * n), sharex=True, layout="constrained")
    for i, (ax, name) in enumerate(zip(axes, _names(n))):
        ax.plot(s["t"], s["x"][:, i] * scale[i], "-", color="C0", lw=1.4, label="actual")
        ax.plot(s["t"], s["x_d"][:, i] * scale[i], "--", color="C3", lw=1.2, label="desired")
        ax.set_ylabel(f"${name}$ [{units[i]}]")
        ax.set_title(f"({chr(97 + i)}) ${name}$", loc="left", fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].legend(loc="lower right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(s["t"][0], s["t"][-1])
    fig.suptitle(f"Fig. 3 — desired and actual trajectory ({result.variant.label})", fontsize=10)
    return _save(fig, path)


def fig4_errors(result, path: Path) -> Path:
    s = result.series
    mask = _angle_mask(result)
    scale, units = _display(mask, small=True)
    band = np.asarray(result.metrics["band"]) * scale
    n = len(mask)
    fig, axes = plt.subplots(n, 2, figsize=(9.0, 2.3 * n), sharex=True, layout="constrained")
    letter = iter("abcdefghijklmnopqrstuvwxyz")
    for i, name in enumerate(_names(n)):
        for j, (key, title) in enumerate((("tracking_error", rf"\Delta {name}"),
                                          ("z", rf"z_{{{name}}}"))):
            ax = axes[i, j]
            ax.plot(s["t"], s[key][:, i] * scale[i], color="C0" if j == 0 else "C2", lw=1.0)
            for sign in (-1, 1):
                ax.axhline(sign * band[i], color="0.5", lw=0.8, ls=":")
            ax.axhline(0.0, color="0.3", lw=0.5)
            ax.set_ylabel(f"[{units[i]}]")
            ax.set_title(f"({next(letter)}) ${title}$", loc="left", fontsize=10)
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
        ax.set_xlim(s["t"][0], s["t"][-1])
    fig.suptitle(f"Fig. 4 — tracking (left) and observation (right) errors; dotted: "
                 f"±{band[0]:g} {units[0]}, ±{band[-1]:g} {units[-1]}  ({result.variant.label})",
                 fontsize=10)
    return _save(fig, path)


def fig5_inputs(result, path: Path, voltage_limit=None) -> Path:
    s = result.series
    u = s["u"]
    n = u.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(6.5, 2.3 * n), sharex=True, layout="constrained")
    for i, ax in enumerate(axes):
        ax.plot(s["t"], u[:, i], color="C1", lw=0.9)
        ax.set_ylabel("[V]")
        ax.set_title(f"({chr(97 + i)}) joint {i + 1}", loc="left", fontsize=10)
        ax.grid(alpha=0.3)
        if voltage_limit is not None:
            lo, hi = ax.get_ylim()
            for sign in (-1, 1):
                level = sign * voltage_limit[i]
                if lo <= level <= hi:
                    ax.axhline(level, color="C3", lw=0.8, ls="--")
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(s["t"][0], s["t"][-1])
    fig.suptitle(f"Fig. 5 — input voltages ({result.variant.label})", fontsize=10)
    return _save(fig, path)


def paper_figures(result, folder: Path, voltage_limit=None) -> list[Path]:
    """Write fig3_tracking.png, fig4_errors.png, fig5_inputs.png into ``folder``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    return [fig3_tracking(result, folder / "fig3_tracking.png"),
            fig4_errors(result, folder / "fig4_errors.png"),
            fig5_inputs(result, folder / "fig5_inputs.png", voltage_limit)]


def _angle_mask(result) -> np.ndarray:
    return np.array([u == "rad" for u in result.metrics["units"]["task"]])


def _save(fig, path: Path) -> Path:
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
