"""The arm moving: an animation of a run, desired against actual tool path.

`python -m cso_codegen animate RUN` (a ``simulate --out`` folder or its
``timeseries.npz``), or ``simulate --animate``, writes ``animation.gif`` and, where
ffmpeg is installed, ``animation.mp4``: the arm as a stick figure through its joint
origins to the tool point, the desired tool path x_d(t) (dashed) and the actual one
traced over the last seconds, with the tracking error optionally magnified (the trace shows
x_d + M (x − x_d); the arm is always drawn as it is). Planar arms are drawn in their
plane (base x–y), spatial ones as a 3D stick figure with the tool frame's axes.
matplotlib's writers (Pillow, ffmpeg), Agg backend: no display, no GPU.

**Where the link positions come from.** The generated functions give f(q), the task
coordinates of the tool, not the joint origins the drawing needs. They come from the
exported URDF beside the generated code (``generated/<robot>/<robot>.urdf``, written by
`python -m derive` from the same validated description): `Chain` reads its origins,
axes and joint types with the standard library and composes the transforms in numpy.
The runtime imports no SymPy and no build side; and because the chain is read from a
different artifact than ``fk``, the test that the drawn tool point equals f(q) at every
frame checks the drawing against the generated model, not against itself.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .artifacts import ArtifactError

DEFAULT_FPS = 12
DEFAULT_TAIL = 3.0  # s of actual path shown behind the tool


def _rpy(r: float, p: float, y: float) -> np.ndarray:
    """R = Rz(y) Ry(p) Rx(r) (URDF)."""
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues: rotation by ``angle`` about the unit ``axis``."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


@dataclass(frozen=True)
class Chain:
    """The serial chain of an exported URDF: per joint origin (R, p), axis and type."""

    names: tuple[str, ...]
    origins: tuple[tuple[np.ndarray, np.ndarray], ...]
    axes: tuple[np.ndarray, ...]
    prismatic: tuple[bool, ...]
    tool: tuple[np.ndarray, np.ndarray]

    @classmethod
    def from_urdf(cls, path: Path) -> Chain:
        """Read the chain `derive.export` writes: moving joints in order, then the
        fixed joint to the tool link."""
        root = ET.parse(path).getroot()

        def origin(node):
            o = node.find("origin")
            xyz = np.array([float(v) for v in o.get("xyz").split()])
            rpy = [float(v) for v in o.get("rpy").split()]
            return _rpy(*rpy), xyz

        moving = [j for j in root.findall("joint") if j.get("type") != "fixed"]
        fixed = [j for j in root.findall("joint") if j.get("type") == "fixed"]
        if not moving or len(fixed) != 1:
            raise ArtifactError(f"{path}: not a chain written by derive.export")
        return cls(tuple(j.get("name") for j in moving), tuple(origin(j) for j in moving),
                   tuple(np.array([float(v) for v in j.find("axis").get("xyz").split()])
                         for j in moving),
                   tuple(j.get("type") == "prismatic" for j in moving), origin(fixed[0]))

    @property
    def dof(self) -> int:
        return len(self.names)

    def frames(self, q) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Rotations and origins (base frame) of joint frames 1…n and of the tool frame."""
        rotation, position = np.eye(3), np.zeros(3)
        rotations, points = [], []
        for (R0, p0), axis, slide, qi in zip(self.origins, self.axes, self.prismatic, q):
            position = position + rotation @ p0
            rotation = rotation @ R0
            if slide:
                position = position + rotation @ (axis * qi)
            else:
                rotation = rotation @ _axis_angle(axis, qi)
            rotations.append(rotation)
            points.append(position)
        R_t, p_t = self.tool
        points.append(position + rotation @ p_t)
        rotations.append(rotation @ R_t)
        return rotations, points

    def points(self, q) -> np.ndarray:
        """(n + 2, 3): the base origin, joint origins 1…n and the tool point."""
        return np.vstack([np.zeros(3)] + self.frames(q)[1])


def load_chain(robot) -> Chain:
    path = robot.artifacts.path(f"{robot.name}.urdf")
    if not path.is_file():
        raise ArtifactError(f"{robot.name}: no {path.name} in {robot.artifacts.folder}; "
                            "run `python -m derive`")
    return Chain.from_urdf(path)


def frame_samples(t: np.ndarray, fps: float, speed: float = 1.0) -> np.ndarray:
    """Sample indices shown at ``fps`` frames per second of video, ``speed`` × real time."""
    if not (fps > 0 and speed > 0):
        raise ValueError(f"fps and speed must be > 0, got {fps}, {speed}")
    times = np.arange(t[0], t[-1] + 1e-12, speed / fps)
    return np.unique(np.clip(np.searchsorted(t, times - 1e-12), 0, len(t) - 1))


class ArmAnimation:
    """A matplotlib figure of the arm at sample ``frames[k]`` after `draw(k)`.

    Planar arms get two panels: the arm in its plane at true scale, and a zoom on the
    tool's neighbourhood where the actual path is drawn with the error magnified (the
    transient may leave the zoom). Spatial arms get one 3D panel. ``arm`` (the stick
    figure: base, joints, tool point), ``tool``, ``trace`` (actual path so far) and
    ``target`` (x_d now) are the artists a test can read. ``tail``: seconds of actual path
    drawn behind the tool (None: all of it).
    """

    TRACE_STRIDE = 10  # samples per point of the traced paths (100 Hz at 1 kHz)

    def __init__(self, robot, t, q, x_d, *, magnify: float = 1.0, fps: float = DEFAULT_FPS,
                 speed: float = 1.0, tail: float | None = DEFAULT_TAIL, title: str = "",
                 dpi: int = 80):
        from .plots import plt  # pyplot on the Agg backend

        self.robot, self.chain = robot, load_chain(robot)
        self.t, self.q = np.asarray(t, float), np.asarray(q, float)
        self.frames = frame_samples(self.t, fps, speed)
        self.fps, self.dpi, self.magnify = fps, dpi, float(magnify)
        dt = (self.t[-1] - self.t[0]) / max(len(self.t) - 1, 1)
        self.tail = len(self.t) if tail is None else max(1, int(round(tail / dt)))
        self.points = np.stack([self.chain.points(self.q[k]) for k in self.frames])
        self.desired, self.actual = self._tool_paths(np.asarray(x_d, float))
        names = [c["name"] for c in robot.manifest.get("task_coordinates", [])]
        self.planar = "pz" not in names and bool(np.all(np.abs(self.points[..., 2]) < 1e-9))
        if self.planar:
            self.desired, self.actual = self.desired[:, :2], self.actual[:, :2]
        x_d = self.desired[::self.TRACE_STRIDE]
        label = "actual" if self.magnify == 1.0 else f"actual, error ×{self.magnify:g}"
        figure = self._planar_figure if self.planar else self._spatial_figure
        self.ax = figure(plt, x_d, label, dpi)
        self.title = title
        self.clock = self.fig.suptitle(title, fontsize=9)
        self._reach = float(np.max(np.linalg.norm(self.points, axis=2)))

    def _planar_figure(self, plt, x_d: np.ndarray, label: str, dpi: int):
        """The arm in its plane and the zoom on the tool; returns the arm's axes."""
        self.fig, (ax, zoom) = plt.subplots(1, 2, figsize=(8.0, 4.0), dpi=dpi,
                                            layout="constrained")
        for panel in (ax, zoom):
            panel.set_aspect("equal")
            panel.plot(*x_d.T, "--", color="C3", lw=1.0, label="desired $x_d(t)$")
            panel.set_xlabel("x [m]")
            panel.grid(alpha=0.3)
        ax.set_ylabel("y [m]")
        self.arm, = ax.plot([], [], "-o", color="0.25", lw=3, ms=5, mfc="w")
        self.tool, = ax.plot([], [], "o", color="C0", ms=5)
        self.trace, = zoom.plot([], [], "-", color="C0", lw=1.0, label=label)
        self.tip, = zoom.plot([], [], "o", color="C0", ms=5)
        self.target, = zoom.plot([], [], "x", color="C3", ms=8, mew=2)
        self.axes_lines = []
        self._limits(ax, np.vstack([self.points.reshape(-1, 3)[:, :2], x_d]), 0.05)
        self._limits(zoom, x_d, 0.005)
        zoom.set_title("tool", fontsize=9)
        zoom.legend(loc="upper left", fontsize=8)
        return ax

    def _spatial_figure(self, plt, x_d: np.ndarray, label: str, dpi: int):
        """One 3D panel: arm, tool frame, paths; returns its axes."""
        self.fig = plt.figure(figsize=(5.5, 5.0), dpi=dpi, layout="constrained")
        ax = self.fig.add_subplot(projection="3d")
        ax.plot(*x_d.T, "--", color="C3", lw=1.0, label="desired $x_d(t)$")
        self.trace, = ax.plot([], [], [], "-", color="C0", lw=1.0, label=label)
        self.arm, = ax.plot([], [], [], "-o", color="0.25", lw=3, ms=4, mfc="w")
        self.tool, = ax.plot([], [], [], "o", color="C0", ms=5)
        self.tip = None
        self.target, = ax.plot([], [], [], "x", color="C3", ms=7)
        self.axes_lines = [ax.plot([], [], [], "-", color=c, lw=1.5)[0]
                           for c in ("tab:red", "tab:green", "tab:blue")]
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        self._limits(ax, np.vstack([self.points.reshape(-1, 3), x_d]), 0.05)
        ax.legend(loc="upper left", fontsize=8)
        return ax

    def _tool_paths(self, x_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Desired and drawn (magnified) tool point, (N, 3), at the samples the trace and
        the frames show (NaN elsewhere). The tool point is the chain's; the desired one
        takes x_d for the task's position coordinates (px, py, pz by name) and the
        actual value for an axis the task does not hold."""
        count = len(self.t)
        shown = np.union1d(np.arange(0, count, self.TRACE_STRIDE), self.frames)
        tool = np.stack([self.chain.points(self.q[i])[-1] for i in shown])
        desired = tool.copy()
        names = [c["name"] for c in self.robot.manifest.get("task_coordinates", [])]
        for axis, name in enumerate(("px", "py", "pz")):
            if name in names:
                desired[:, axis] = x_d[shown, names.index(name)]
        full_desired, full_actual = np.full((count, 3), np.nan), np.full((count, 3), np.nan)
        full_desired[shown] = desired
        full_actual[shown] = desired + self.magnify * (tool - desired)
        return full_desired, full_actual

    @staticmethod
    def _limits(ax, cloud: np.ndarray, margin: float) -> None:
        """Equal ranges on every axis around ``cloud``, ``margin`` m and 10 % more."""
        lo, hi = np.nanmin(cloud, axis=0), np.nanmax(cloud, axis=0)
        centre, half = (lo + hi) / 2, 0.55 * float(np.max(hi - lo)) + margin
        for setter, c in zip((ax.set_xlim, ax.set_ylim, getattr(ax, "set_zlim", None)),
                             centre):
            setter(c - half, c + half)

    def draw(self, k: int):
        """Show frame ``k`` (sample ``frames[k]``); returns the artists."""
        i = int(self.frames[k])
        points = self.points[k]
        stride = self.TRACE_STRIDE
        first = -(-max(0, i - self.tail) // stride) * stride  # on the trace's grid
        trace = np.vstack([self.actual[first:i + 1:stride], self.actual[i:i + 1]])
        if self.planar:
            self.arm.set_data(points[:, 0], points[:, 1])
            self.tool.set_data(points[-1:, 0], points[-1:, 1])
            self.trace.set_data(trace[:, 0], trace[:, 1])
            self.tip.set_data(trace[-1:, 0], trace[-1:, 1])
            self.target.set_data(self.desired[i:i + 1, 0], self.desired[i:i + 1, 1])
        else:
            self.arm.set_data_3d(*points.T)
            self.tool.set_data_3d(*points[-1:].T)
            self.trace.set_data_3d(*trace.T)
            self.target.set_data_3d(*self.desired[i:i + 1].T)
            rotation = self.chain.frames(self.q[i])[0][-1]
            for line, column in zip(self.axes_lines, rotation.T):
                end = points[-1] + 0.12 * self._reach * column
                line.set_data_3d(*np.stack([points[-1], end]).T)
        self.clock.set_text(f"{self.title}   t = {self.t[i]:5.2f} s")
        return [self.arm, self.tool, self.trace, self.target, *self.axes_lines]

    def drawn_tool_point(self) -> np.ndarray:
        """The tool point of the stick figure as drawn now (for tests)."""
        if self.planar:
            x, y = self.arm.get_data()
            return np.array([x[-1], y[-1]])
        x, y, z = self.arm.get_data_3d()
        return np.array([x[-1], y[-1], z[-1]])

    def still(self, time_s: float, path: Path) -> Path:
        """Write the frame nearest to ``time_s`` as a PNG."""
        k = int(np.argmin(np.abs(self.t[self.frames] - time_s)))
        self.draw(k)
        self.fig.savefig(path, dpi=self.dpi)
        return Path(path)

    def save(self, gif: Path, mp4: bool = True, progress=None) -> list[Path]:
        """Write ``gif`` and, where ffmpeg is installed and ``mp4``, the same as .mp4;
        one rendering pass feeds both writers. ``progress(done, total)`` per frame."""
        from matplotlib import animation

        gif = Path(gif)
        writers = [(animation.PillowWriter(fps=self.fps), gif)]
        if mp4 and animation.writers.is_available("ffmpeg"):
            writers.append((animation.FFMpegWriter(fps=self.fps, codec="libx264",
                                                   extra_args=["-pix_fmt", "yuv420p"]),
                            gif.with_suffix(".mp4")))
        self.draw(0)
        self.fig.canvas.draw()
        self.fig.set_layout_engine("none")  # the layout of frame 0 for all: no re-layout
        for writer, path in writers:
            writer.setup(self.fig, str(path), dpi=self.dpi)
        try:
            total = len(self.frames)
            for k in range(total):
                self.draw(k)
                for writer, _ in writers:
                    writer.grab_frame()
                if progress is not None:
                    progress(k + 1, total)
        finally:
            for writer, _ in writers:
                writer.finish()
        return [path for _, path in writers]

    def close(self) -> None:
        from .plots import plt

        plt.close(self.fig)


def progress_bar(label: str, stream=None):
    """A text progress bar ``label [#####-----] done/total  elapsed`` on stderr."""
    stream = stream or sys.stderr
    start = time.perf_counter()

    shown = [-1]

    def update(done: int, total: int) -> None:
        width = 30
        filled = int(width * done / total)
        if filled == shown[0] and done != total:
            return  # redraw only when the bar grows
        shown[0] = filled
        stream.write(f"\r{label} [{'#' * filled}{'-' * (width - filled)}] {done}/{total} "
                     f"frames {time.perf_counter() - start:5.1f} s")
        if done == total:
            stream.write("\n")
        stream.flush()

    return update


def animate_result(result, robot, gif: Path, magnify: float = 1.0, fps: float = DEFAULT_FPS,
                   speed: float = 1.0, mp4: bool = True) -> list[Path]:
    """The animation of an `ExperimentResult` (``simulate --animate``)."""
    s = result.series
    anim = ArmAnimation(robot, s["t"], s["q"], s["x_d"], magnify=magnify, fps=fps,
                        speed=speed, title=f"{robot.name}: {result.variant.label}")
    try:
        return anim.save(gif, mp4, progress_bar("rendering"))
    finally:
        anim.close()


def read_run(run: Path, variant: str) -> tuple[dict[str, np.ndarray], str | None]:
    """The series of ``variant`` from a ``simulate --out`` folder (or its npz), and the
    robot named in the metrics.json beside it (None when there is none)."""
    npz = run / "timeseries.npz" if run.is_dir() else run
    if not npz.is_file():
        raise ArtifactError(f"{npz}: no such file (a `simulate --out` folder or its "
                            "timeseries.npz)")
    try:
        data = np.load(npz)
        if not isinstance(data, np.lib.npyio.NpzFile):
            raise ValueError("a single array, not an archive")
        with data:
            series = {key.split("/", 1)[1]: data[key] for key in data.files
                      if key.startswith(variant + "/")}
            variants = sorted({key.split("/", 1)[0] for key in data.files})
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ArtifactError(f"{npz}: not a `simulate --out` timeseries.npz ({exc})") from None
    missing = [k for k in ("t", "q", "x_d") if k not in series]
    if missing:
        raise ArtifactError(f"{npz}: variant {variant!r} has no {', '.join(missing)} "
                            f"(variants: {', '.join(variants)})")
    metrics = npz.parent / "metrics.json"
    robot = (json.loads(metrics.read_text())["experiment"]["robot"] if metrics.is_file()
             else None)
    return series, robot


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m cso_codegen animate",
        description="Animate a simulated run: the arm, the desired and the actual tool "
                    "path. Writes a GIF and, where ffmpeg is installed, an MP4.")
    parser.add_argument("run", type=Path,
                        help="a `simulate --out` folder or its timeseries.npz")
    parser.add_argument("--variant", default="observer",
                        help="which run of the file (default: observer)")
    parser.add_argument("--robot", help="generated robot (default: from metrics.json)")
    parser.add_argument("--magnify", type=float, default=1.0, metavar="M",
                        help="draw the actual tool path as x_d + M (x - x_d) (default 1)")
    parser.add_argument("--fps", type=float, default=DEFAULT_FPS,
                        help=f"frames per second of video (default {DEFAULT_FPS})")
    parser.add_argument("--speed", type=float, default=1.0,
                        help="seconds of the run per second of video (default 1)")
    parser.add_argument("--tail", type=float, default=DEFAULT_TAIL, metavar="S",
                        help=f"seconds of actual path behind the tool (default "
                             f"{DEFAULT_TAIL:g}; 0: all)")
    parser.add_argument("--out", type=Path, metavar="GIF",
                        help="output GIF (default: <run>/animation[_<variant>].gif)")
    parser.add_argument("--no-mp4", action="store_true", help="write the GIF only")
    parser.add_argument("--still", type=float, metavar="T",
                        help="write only the frame at t = T s, as PNG (--out FILE.png)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from .loader import load_robot

    try:
        if not (args.magnify > 0 and args.fps > 0 and args.speed > 0):
            raise ArtifactError("--magnify, --fps and --speed must be > 0")
        series, named = read_run(args.run, args.variant)
        name = args.robot or named
        if name is None:
            raise ArtifactError(f"{args.run}: no metrics.json names the robot; give --robot")
        robot = load_robot(name)
        if series["q"].shape[1] != robot.dof:
            raise ArtifactError(f"{args.run}: q has {series['q'].shape[1]} joints, robot "
                                f"{name} has {robot.dof}")
    except ArtifactError as exc:
        sys.stderr.write(f"error: {exc}\n")
        return 2
    folder = args.run if args.run.is_dir() else args.run.parent
    stem = "animation" if args.variant == "observer" else f"animation_{args.variant}"
    anim = ArmAnimation(robot, series["t"], series["q"], series["x_d"], magnify=args.magnify,
                        fps=args.fps, speed=args.speed, tail=args.tail or None,
                        title=f"{name}: {args.variant}")
    try:
        if args.still is not None:
            path = anim.still(args.still, args.out or folder / f"{stem}.png")
            print(f"wrote {path}")
            return 0
        for path in anim.save(args.out or folder / f"{stem}.gif", not args.no_mp4,
                              progress_bar("rendering")):
            print(f"wrote {path} ({path.stat().st_size / 1e3:.0f} kB)")
    except OSError as exc:
        sys.stderr.write(f"error: {exc.filename or args.out}: {exc.strerror or exc}\n")
        return 2
    finally:
        anim.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
