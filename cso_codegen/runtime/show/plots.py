"""The paper's Figs. 3–5 from a simulated run (matplotlib, Agg backend, PNG files).

- Fig. 3: desired (dashed) and actual (solid) task coordinates against time, positions
  in m and angles in degrees;
- Fig. 4: tracking errors Δx (left) and observation errors z (right) per coordinate, in
  mm and degrees, with the ±1 mm / ±0.5° bands of the paper's claim. The error axis is
  linear inside twice the band and logarithmic beyond (a symlog), so the band stays
  readable beside a start-up transient many times its size;
- Fig. 5: the input voltage of each joint, with the amplifier limits if they are in view.

Every panel is labelled with the task coordinate's own name from the manifest (p_x, p_z,
roll, q:joint, …). Degrees appear here only, at the edge; the series are SI.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

# TeX of the task coordinate names of derive.task (others are shown as upright text)
_TEX = {"px": "p_x", "py": "p_y", "pz": "p_z", "phi": r"\phi", "roll": r"\mathrm{roll}",
        "pitch": r"\mathrm{pitch}", "yaw": r"\mathrm{yaw}", "zyz_phi": r"\phi",
        "zyz_theta": r"\theta", "zyz_psi": r"\psi", "arm_angle": r"\psi_\mathrm{arm}"}


def _display(angle_mask: np.ndarray, small: bool) -> tuple[np.ndarray, list[str]]:
    """Scale and unit per task axis: m or mm for positions, degrees for angles."""
    scale = np.where(angle_mask, 180.0 / np.pi, 1e3 if small else 1.0)
    units = ["°" if a else ("mm" if small else "m") for a in angle_mask]
    return scale, units


def coordinate_tex(name: str) -> str:
    """The TeX (inside $…$) of a task coordinate's name: ``pz`` → ``p_z``, ``q:elbow`` →
    ``q_\\mathrm{elbow}``; a name the table does not know is shown as upright text."""
    if name in _TEX:
        return _TEX[name]
    if name.startswith("q:"):
        return r"q_\mathrm{" + name[2:].replace("_", r"\_") + "}"
    return r"\mathrm{" + name.replace("_", r"\_") + "}"


def _names(result, n: int) -> list[str]:
    """The task coordinates' names of ``result`` (its metrics carry the manifest's), as
    TeX; ``x_1 … x_n`` for a result without them."""
    names = result.metrics.get("task_names")
    if not names or len(names) != n:
        return [f"x_{i + 1}" for i in range(n)]
    return [coordinate_tex(name) for name in names]


def fig3_tracking(result, path: Path) -> Path:
    s = result.series
    mask = _angle_mask(result)
    scale, units = _display(mask, small=False)
    n = len(mask)
    fig, axes = plt.subplots(n, 1, figsize=(6.5, 2.3 * n), sharex=True, layout="constrained")
    for i, (ax, name) in enumerate(zip(axes, _names(result, n))):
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
    for i, name in enumerate(_names(result, n)):
        for j, (key, title) in enumerate((("tracking_error", rf"\Delta {name}"),
                                          ("z", rf"z_{{{name}}}"))):
            ax = axes[i, j]
            ax.plot(s["t"], s[key][:, i] * scale[i], color="C0" if j == 0 else "C2", lw=1.0)
            for sign in (-1, 1):
                ax.axhline(sign * band[i], color="0.5", lw=0.8, ls=":")
            ax.axhline(0.0, color="0.3", lw=0.5)
            _band_axis(ax, s[key][:, i] * scale[i], band[i])
            ax.set_ylabel(f"[{units[i]}], symlog")
            ax.set_title(f"({next(letter)}) ${title}$", loc="left", fontsize=10)
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
        ax.set_xlim(s["t"][0], s["t"][-1])
    fig.suptitle(f"Fig. 4 — tracking (left) and observation (right) errors; dotted: "
                 f"±{band[0]:g} {units[0]}, ±{band[-1]:g} {units[-1]}; linear inside twice "
                 f"the band\n({result.variant.label})", fontsize=10)
    return _save(fig, path)


def _band_axis(ax, values: np.ndarray, band: float) -> None:
    """Linear inside ±2·band, logarithmic beyond; ticks at 0, ±band and the decades
    the data reach, labelled as plain numbers."""
    from matplotlib.ticker import FixedLocator, FuncFormatter

    ax.set_yscale("symlog", linthresh=2.0 * band, linscale=2.0)
    reach = float(np.max(np.abs(values[np.isfinite(values)]), initial=band))
    ticks = [0.0, band, -band]
    decade = 10.0 ** np.ceil(np.log10(2.0 * band))
    while decade <= reach * 1.0001:
        ticks += [decade, -decade]
        decade *= 10.0
    ax.yaxis.set_major_locator(FixedLocator(sorted(ticks)))
    ax.yaxis.set_minor_locator(FixedLocator([]))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    limit = max(reach, 1.5 * band) * 1.1
    ax.set_ylim(-limit, limit)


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


def plant_error_figure(native, mujoco, path):
    """Tracking errors of one variant on both plants, overlaid per task axis (mm, °)."""
    mask = _angle_mask(native)
    scale, units = _display(mask, small=True)
    band = np.asarray(native.metrics["band"]) * scale
    n = len(mask)
    fig, axes = plt.subplots(n, 1, figsize=(6.5, 2.1 * n), sharex=True, layout="constrained")
    axes = np.atleast_1d(axes)
    for i, (ax, name) in enumerate(zip(axes, _names(native, n))):
        for result, color, label in ((native, "C0", "native plant (exact stick-slip)"),
                                     (mujoco, "C3", "MuJoCo (frictionloss, implicitfast)")):
            s = result.series
            ax.plot(s["t"], s["tracking_error"][:, i] * scale[i], color=color, lw=0.9,
                    alpha=0.85, label=label)
        for sign in (-1, 1):
            ax.axhline(sign * band[i], color="0.5", lw=0.8, ls=":")
        ax.set_ylabel(rf"$\Delta {name}$ [{units[i]}]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    axes[-1].set_xlim(native.series["t"][0], native.series["t"][-1])
    fig.suptitle(f"Tracking error on two plants ({native.variant.label})", fontsize=10)
    return _save(fig, path)
