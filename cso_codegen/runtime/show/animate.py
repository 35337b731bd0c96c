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
import math
import sys
import time
import xml.etree.ElementTree as ET
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..load.artifacts import ArtifactError, add_generated_option, use_generated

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
    if not (t[-1] - t[0]) * fps / speed + 1 <= MAX_FRAMES:
        raise ValueError(f"fps {fps:g} and speed {speed:g} give more than {MAX_FRAMES:,} "
                         f"frames")
    times = np.arange(t[0], t[-1] + 1e-12, speed / fps)
    return np.unique(np.clip(np.searchsorted(t, times - 1e-12), 0, len(t) - 1))


ZOOM_MARGIN = 0.005  # m around the desired path in the planar zoom
MAX_MAGNIFICATION = 1000.0


def auto_magnification(t, tool, desired, planar: bool, reach: float,
                       after: float = 1.0) -> float:
    """A magnification that makes the tracking error visible: the 90th percentile of the
    tool's distance from x_d after the first ``after`` seconds, drawn as a tenth of the
    planar zoom's half-width (which spans the desired path) or 2 % of the arm's reach
    (spatial arms), rounded down to 1, 2 or 5 times a power of ten, between 1 and 1000.
    ``tool``, ``desired``: the tool points (N, 2 or 3) [m] at times ``t``."""
    t, tool, desired = (np.asarray(a, float) for a in (t, tool, desired))
    late = t >= t[0] + after if t[-1] - t[0] > after else np.ones(len(t), bool)
    distance = np.linalg.norm(tool[late] - desired[late], axis=1)
    error = float(np.percentile(distance, 90)) if distance.size else 0.0
    span = float(np.max(np.ptp(desired, axis=0))) if len(desired) else 0.0
    target = 0.1 * (0.55 * span + ZOOM_MARGIN) if planar else 0.02 * reach
    if not (math.isfinite(error) and error > 0):
        return 1.0
    wanted = min(max(target / error, 1.0), MAX_MAGNIFICATION)
    decade = 10.0 ** math.floor(math.log10(wanted))
    return max(m * decade for m in (1.0, 2.0, 5.0) if m * decade <= wanted * (1 + 1e-12))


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

    def __init__(self, robot, t, q, x_d, *, magnify: float | str = "auto",
                 fps: float = DEFAULT_FPS, speed: float = 1.0,
                 tail: float | None = DEFAULT_TAIL, title: str = "", dpi: int = 120):
        from .plots import plt  # pyplot on the Agg backend

        self.robot, self.chain = robot, load_chain(robot)
        self.t, self.q = np.asarray(t, float), np.asarray(q, float)
        self.frames = frame_samples(self.t, fps, speed)
        self.fps, self.dpi = fps, dpi
        dt = (self.t[-1] - self.t[0]) / max(len(self.t) - 1, 1)
        self.tail = (len(self.t) if tail is None or tail / dt >= len(self.t)
                     else max(1, int(round(tail / dt))))
        self.points = np.stack([self.chain.points(self.q[k]) for k in self.frames])
        self.desired, tool = self._tool_paths(np.asarray(x_d, float))
        names = [c["name"] for c in robot.manifest.get("task_coordinates", [])]
        self.planar = "pz" not in names and bool(np.all(np.abs(self.points[..., 2]) < 1e-9))
        if self.planar:
            self.desired, tool = self.desired[:, :2], tool[:, :2]
        self._reach = float(np.max(np.linalg.norm(self.points, axis=2)))
        if magnify == "auto":
            drawn = np.isfinite(tool[:, 0])
            magnify = auto_magnification(self.t[drawn], tool[drawn], self.desired[drawn],
                                         self.planar, self._reach)
        self.magnify = float(magnify)
        self.actual = self.desired + self.magnify * (tool - self.desired)
        x_d = self.desired[::self.TRACE_STRIDE]
        label = "actual" if self.magnify == 1.0 else f"actual, error ×{self.magnify:g}"
        figure = self._planar_figure if self.planar else self._spatial_figure
        self.ax = figure(plt, x_d, label, dpi)
        shown = "" if self.magnify == 1.0 else f" — tracking error drawn ×{self.magnify:g}"
        self.title = title + shown
        self.clock = self.fig.suptitle(self.title, fontsize=9)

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
        self._limits(zoom, x_d, ZOOM_MARGIN)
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
        """Desired and actual tool point, (N, 3), at the samples the trace and the frames
        show (NaN elsewhere). The tool point is the chain's; the desired one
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
        full_actual[shown] = tool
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


def animate_result(result, robot, gif: Path, magnify: float | str = "auto",
                   fps: float = DEFAULT_FPS,
                   speed: float = 1.0, mp4: bool = True) -> list[Path]:
    """The animation of an `ExperimentResult` (``simulate --animate``)."""
    s = result.series
    anim = ArmAnimation(robot, s["t"], s["q"], s["x_d"], magnify=magnify, fps=fps,
                        speed=speed, title=f"{robot.name}: {result.variant.label}")
    try:
        return anim.save(gif, mp4, progress_bar("rendering"))
    finally:
        anim.close()


MAX_FRAMES = 20_000  # ~28 min of video at 12 fps; every frame is rendered and kept
MAX_SERIES_BYTES = 256 << 20  # one series of a run folder (2 M samples x 16 columns)
MAX_COLUMNS = 64
MAX_METRICS_BYTES = 64 << 20
SERIES = ("t", "q", "x_d", "x")  # what the animation reads (x: optional, the check)


def _series(zf: zipfile.ZipFile, key: str, npz: Path) -> np.ndarray | None:
    """The array ``key`` of the archive, its header checked before anything is read
    (a zip bomb's header asks for its size first): numbers only, 1-D or 2-D, at most
    MAX_SERIES_BYTES and MAX_COLUMNS. None when the archive has no such member."""
    try:
        info = zf.getinfo(key + ".npy")
    except KeyError:
        return None
    fmt = np.lib.format
    with zf.open(info) as handle:
        version = fmt.read_magic(handle)
        if version not in ((1, 0), (2, 0)):
            raise ValueError(f"{key}: .npy format {version} (1.0 or 2.0 expected)")
        read = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
        shape, fortran, dtype = read(handle)
        if dtype.hasobject or dtype.kind not in "fiub":
            raise ValueError(f"{key}: dtype {dtype} is not numbers")
        if len(shape) not in (1, 2) or (len(shape) == 2 and not 1 <= shape[1] <= MAX_COLUMNS):
            raise ValueError(f"{key}: shape {shape}; expected (samples,) or (samples, 1…"
                             f"{MAX_COLUMNS})")
        size = int(np.prod(shape, dtype=object)) * dtype.itemsize
        if size > MAX_SERIES_BYTES:
            raise ValueError(f"{key}: shape {shape} asks for {size / 2**20:.0f} MiB; at most "
                             f"{MAX_SERIES_BYTES >> 20} MiB per series")
    with zf.open(info) as handle:
        return np.asarray(fmt.read_array(handle, allow_pickle=False), dtype=float)


def read_run(run: Path, variant: str) -> tuple[dict[str, np.ndarray], str | None]:
    """The series of ``variant`` from a ``simulate --out`` folder (or its npz), and the
    robot named in the metrics.json beside it (None when there is none).

    The folder is input like any file: every array's header is checked before it is
    read (`_series`), t must be finite and increasing, q, x_d (and x, where present)
    finite with one row per sample; metrics.json is strict JSON of bounded size that
    names the robot as ``experiment.robot``. `ArtifactError` names the file and rule."""
    npz = run / "timeseries.npz" if run.is_dir() else run
    if not npz.is_file():
        raise ArtifactError(f"{npz}: no such file (a `simulate --out` folder or its "
                            "timeseries.npz)")
    try:
        with zipfile.ZipFile(npz) as zf:
            names = zf.namelist()
            variants = sorted({n.split("/", 1)[0] for n in names if "/" in n})
            series = {k: a for k in SERIES
                      if (a := _series(zf, f"{variant}/{k}", npz)) is not None}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, NotImplementedError,
            RuntimeError) as exc:
        raise ArtifactError(f"{npz}: not a `simulate --out` timeseries.npz ({exc})") from None
    missing = [k for k in ("t", "q", "x_d") if k not in series]
    if missing:
        raise ArtifactError(f"{npz}: variant {variant!r} has no {', '.join(missing)} "
                            f"(variants: {', '.join(variants) or 'none'})")
    _check_series(series, npz, variant)
    return series, _named_robot(npz.parent / "metrics.json")


def _check_series(series: dict[str, np.ndarray], npz: Path, variant: str) -> None:
    t = series["t"]
    where = f"{npz}: {variant}/"
    if t.ndim != 1 or t.size < 2:
        raise ArtifactError(f"{where}t: must be a list of at least 2 sample times, got "
                            f"shape {t.shape}")
    if not np.all(np.isfinite(t)) or not np.all(np.diff(t) > 0):
        raise ArtifactError(f"{where}t: must be finite and increasing")
    for key in ("q", "x_d", "x"):
        a = series.get(key)
        if a is None:
            continue
        if a.ndim != 2 or a.shape[0] != t.size:
            raise ArtifactError(f"{where}{key}: must have one row per sample ({t.size}), got "
                                f"shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ArtifactError(f"{where}{key}: must be finite")
    if "x" in series and series["x"].shape != series["x_d"].shape:
        raise ArtifactError(f"{where}x: shape {series['x'].shape}, x_d "
                            f"{series['x_d'].shape}: must be the same")


def _named_robot(metrics: Path) -> str | None:
    if not metrics.is_file():
        return None
    try:
        if metrics.stat().st_size > MAX_METRICS_BYTES:
            raise ArtifactError(f"{metrics}: larger than {MAX_METRICS_BYTES >> 20} MiB")
        doc = json.loads(metrics.read_text(encoding="utf-8"),
                         parse_constant=lambda c: (_ for _ in ()).throw(ValueError(
                             f"{c} is not JSON")))
    except OSError as exc:
        raise ArtifactError(f"{metrics}: cannot read it ({exc.strerror or exc})") from None
    except (ValueError, RecursionError) as exc:  # JSONDecodeError, UnicodeDecodeError too
        raise ArtifactError(f"{metrics}: not the metrics.json of a `simulate --out` folder "
                            f"({str(exc) or type(exc).__name__})") from None
    robot = doc.get("experiment", {}).get("robot") if isinstance(doc, dict) and isinstance(
        doc.get("experiment"), dict) else None
    if not isinstance(robot, str) or not robot.isidentifier():
        raise ArtifactError(f"{metrics}: experiment.robot: must name a generated robot, got "
                            f"{robot!r:.60}")
    return robot


def check_robot(series: dict[str, np.ndarray], robot, where: str) -> None:
    """``robot`` fits the run: q has its joints, x_d its task coordinates, and where the
    run recorded x, x is f(q) of this robot (a run of another arm of the same shape is
    refused, not drawn as this one)."""
    q, x_d = series["q"], series["x_d"]
    coordinates = len(robot.manifest.get("task_coordinates", [])) or robot.dof
    if q.shape[1] != robot.dof:
        raise ArtifactError(f"{where}: q has {q.shape[1]} joints, robot {robot.name} has "
                            f"{robot.dof}")
    if x_d.shape[1] != coordinates:
        raise ArtifactError(f"{where}: x_d has {x_d.shape[1]} task coordinates, robot "
                            f"{robot.name} has {coordinates}")
    if "x" in series:
        pick = np.unique(np.linspace(0, len(q) - 1, 16).astype(int))
        x = robot.fk.batch(q[pick])
        if not np.allclose(x, series["x"][pick], rtol=1e-9, atol=1e-9):
            raise ArtifactError(f"{where}: the run's x is not f(q) of robot {robot.name}: "
                                f"the run is of another robot (give --robot)")


def check_options(t: np.ndarray, fps: float, speed: float, magnify: float | str,
                  tail: float | None, still: float | None) -> None:
    """The numeric options, and the frame count they give, before anything is drawn."""
    numbers = [("--fps", fps), ("--speed", speed)]
    if magnify != "auto":
        numbers.insert(0, ("--magnify", magnify))
    for name, value in numbers:
        if not (math.isfinite(value) and value > 0):
            raise ArtifactError(f"{name}: must be a finite number > 0, got {value!r}")
    if tail is not None and not (math.isfinite(tail) and tail >= 0):
        raise ArtifactError(f"--tail: must be a finite number of seconds >= 0, got {tail!r}")
    if still is not None and not math.isfinite(still):
        raise ArtifactError(f"--still: must be a finite time, got {still!r}")
    duration = float(t[-1] - t[0])
    frames = duration * fps / speed + 1
    if not frames <= MAX_FRAMES:
        raise ArtifactError(f"--fps {fps:g} and --speed {speed:g} give {frames:.3g} frames of "
                            f"the {duration:g} s run; at most {MAX_FRAMES:,}")


def _magnification(text: str) -> float | str:
    if text == "auto":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'auto' or a number, got {text!r}") from None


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
    parser.add_argument("--magnify", type=_magnification, default="auto", metavar="M",
                        help="draw the actual tool path as x_d + M (x - x_d); default auto: "
                             "the largest error after 1 s drawn as 1/4 of the planar zoom "
                             "(2 %% of the reach in 3D), in 1-2-5 steps up to 1000; the "
                             "title states M")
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
    add_generated_option(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    from ..load.loader import load_robot

    try:
        use_generated(args.generated)
        series, named = read_run(args.run, args.variant)
        check_options(series["t"], args.fps, args.speed, args.magnify, args.tail,
                      args.still)
        name = args.robot or named
        if name is None:
            raise ArtifactError(f"{args.run}: no metrics.json names the robot; give --robot")
        robot = load_robot(name)
        check_robot(series, robot, f"{args.run}")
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
