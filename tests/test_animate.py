"""Animations (`runtime.animate`): the arm drawn is the arm the generated model moves.

The stick figure comes from the exported URDF (`Chain`), the tool path from the
generated ``fk``: in every frame the drawn tool point must be f(q) at that frame's
sample, and for spatial arms the drawn tool axes the rotation of f(q)'s Euler angles.
The written GIF (and MP4) has one image per frame; ``simulate --plant both --animate``
writes the animation, the two-plant figure and table, with a progress bar.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from generated_robots import load_shipped
from PIL import Image
from pinocchio_reference import rotation_of

from cso_codegen.runtime.show.animate import ArmAnimation, Chain, frame_samples, progress_bar

ROOT = Path(__file__).resolve().parents[1]


def _motion(robot, seconds=1.0, dt=1e-3, seed=7):
    """A smooth joint motion about the middle of the limits, and x_d = f(q) shifted."""
    rng = np.random.default_rng(seed)
    joints = robot.manifest["plant"]["joints"]
    lower = np.array([max(j["lower"], -np.pi) for j in joints])
    upper = np.array([min(j["upper"], np.pi) for j in joints])
    t = np.arange(int(round(seconds / dt)) + 1) * dt
    phase = rng.uniform(0, 2 * np.pi, robot.dof)
    q = (lower + upper) / 2 + 0.3 * (upper - lower) * np.sin(3 * t[:, None] + phase)
    return t, q, robot.fk.batch(q) + 0.002


@pytest.mark.parametrize("name", ["a465_planar", "two_link_planar", "a465", "rrp_arm"])
def test_drawn_tool_point_is_f_of_q_in_every_frame(name):
    _, robot = load_shipped(name)
    t, q, x_d = _motion(robot)
    anim = ArmAnimation(robot, t, q, x_d, fps=10, magnify=5.0)
    try:
        assert len(anim.frames) == 11  # 0, 0.1, …, 1.0 s
        np.testing.assert_array_equal(anim.frames, np.arange(11) * 100)
        x = robot.fk.batch(q)
        for k, i in enumerate(anim.frames):
            anim.draw(k)
            rows = 2 if anim.planar else 3
            np.testing.assert_allclose(anim.drawn_tool_point(), x[i, :rows], rtol=0,
                                       atol=1e-12)
            if robot.manifest["task"] == "spatial_zyz":
                axes = np.stack([np.subtract(*np.array(line.get_data_3d())[:, ::-1].T)
                                 for line in anim.axes_lines], axis=1)
                axes /= np.linalg.norm(axes, axis=0)
                np.testing.assert_allclose(axes, rotation_of("zyz", x[i, 3:]), atol=1e-12)
            # the trace ends at x_d + M (x - x_d) of this sample
            end = (np.array(anim.trace.get_data()) if anim.planar
                   else np.array(anim.trace.get_data_3d()))[:, -1]
            np.testing.assert_allclose(end, x_d[i, :rows] + 5.0 * (x[i, :rows]
                                                                   - x_d[i, :rows]), atol=1e-12)
    finally:
        anim.close()


def test_chain_of_an_exported_urdf_with_compound_rotations_matches_pinocchio(tmp_path):
    """Origins with three non-zero rpy angles and a prismatic joint (test_export's URDF):
    the chain's tool frame against Pinocchio reading the original file."""
    pin = pytest.importorskip("pinocchio")
    from test_export import COMPOUND_URDF

    import derive
    from derive.export import urdf_text

    original = tmp_path / "tilted.urdf"
    original.write_text(COMPOUND_URDF)
    exported = tmp_path / "exported.urdf"
    exported.write_text(urdf_text(derive.load_description(original)))
    chain = Chain.from_urdf(exported)
    model = pin.buildModelFromUrdf(str(original))
    data, tip = model.createData(), model.getFrameId("tip")
    for q in np.random.default_rng(3).uniform([-3, -3, 0], [3, 3, 0.2], (20, 3)):
        rotations, points = chain.frames(q)
        pin.framesForwardKinematics(model, data, q)
        np.testing.assert_allclose(points[-1], data.oMf[tip].translation, atol=1e-12)
        np.testing.assert_allclose(rotations[-1], data.oMf[tip].rotation, atol=1e-12)


def test_frame_samples_follow_fps_and_speed():
    t = np.arange(2001) * 1e-3
    assert len(frame_samples(t, 12)) == 25  # 0 … 2 s at 1/12 s
    assert len(frame_samples(t, 10, speed=2.0)) == 11
    with pytest.raises(ValueError):
        frame_samples(t, 0)


def test_gif_and_mp4_have_one_image_per_frame(tmp_path):
    _, robot = load_shipped("a465_planar")
    t, q, x_d = _motion(robot, seconds=0.5)
    anim = ArmAnimation(robot, t, q, x_d, fps=10)
    seen = []
    try:
        paths = anim.save(tmp_path / "arm.gif", progress=lambda d, n: seen.append((d, n)))
    finally:
        anim.close()
    assert seen[-1] == (6, 6) and len(seen) == 6
    with Image.open(paths[0]) as gif:
        assert gif.n_frames == 6
    if shutil.which("ffmpeg") and shutil.which("ffprobe"):
        assert paths[1].suffix == ".mp4"
        probe = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-select_streams",
                                "v:0", "-show_entries", "stream=nb_read_frames", "-of",
                                "csv=p=0", str(paths[1])], capture_output=True, text=True)
        assert probe.stdout.strip() == "6", probe.stderr


def test_progress_bar_counts_frames():
    class Sink:
        text = ""

        def write(self, s):
            self.text += s

        def flush(self):
            pass

    sink = Sink()
    bar = progress_bar("rendering", sink)
    for k in range(1, 61):
        bar(k, 60)
    assert "60/60 frames" in sink.text and sink.text.endswith("\n")
    assert sink.text.count("\r") == 31  # one redraw per step of the 30-wide bar, + start


def test_simulate_animates_and_compares_both_plants(tmp_path):
    pytest.importorskip("mujoco")
    data = ROOT / "cso_codegen" / "runtime" / "experiment" / "data"
    text = (data / "paper_experiment.toml").read_text()
    text = text.replace('gains = "paper_gains.toml"', f'gains = "{data / "paper_gains.toml"}"')
    text = text.replace("duration = 16.0", "duration = 0.5")
    experiment = tmp_path / "short.toml"
    experiment.write_text(text)
    out = tmp_path / "run"
    done = subprocess.run([sys.executable, "-m", "cso_codegen", "simulate", "--experiment",
                           str(experiment), "--plant", "both", "--animate", "--out", str(out)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "7/7 frames" in done.stderr  # 0 … 0.5 s at 12 frames/s
    with Image.open(out / "animation.gif") as gif:
        assert gif.n_frames == 7
    assert (out / "fig_plants.png").is_file()
    metrics = json.loads((out / "metrics.json").read_text())
    assert sorted(metrics["variants"]) == ["observer", "observer_mujoco"]
    assert metrics["experiment"]["plant"] == "both"
    assert "observer_mujoco" in done.stdout  # the table has a row per plant
    still = tmp_path / "still.png"
    done = subprocess.run([sys.executable, "-m", "cso_codegen", "animate", str(out),
                           "--variant", "observer_mujoco", "--still", "0.25", "--out",
                           str(still)], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert still.stat().st_size > 1000
    refused = subprocess.run([sys.executable, "-m", "cso_codegen", "animate", str(out),
                              "--variant", "nonesuch"], cwd=ROOT, capture_output=True,
                             text=True, timeout=120)
    assert refused.returncode == 2 and "variants: observer, observer_mujoco" in refused.stderr


def test_a_task_by_coordinate_names_draws_its_position_coordinates(tmp_path):
    """Task (px, pz, q:c): the drawn tool point is the chain's, its px and pz are f(q)'s;
    the desired point takes x_d for px, pz and the actual py (no py in the task)."""
    from generated_robots import artifacts_root
    from test_export import write_tilted_task

    import derive
    from cso_codegen import load_robot

    desc = derive.load_description(write_tilted_task(tmp_path))
    robot = load_robot("tilted", backend="serialized", root=artifacts_root(desc))
    t, q, x_d = _motion(robot, seconds=0.3)
    anim = ArmAnimation(robot, t, q, x_d, fps=10, magnify=4.0)
    try:
        assert not anim.planar and len(anim.frames) == 4
        for k, i in enumerate(anim.frames):
            anim.draw(k)
            tool = anim.drawn_tool_point()
            x = robot.fk(q[i])
            np.testing.assert_allclose(tool[[0, 2]], x[:2], atol=1e-12)
            end = np.array(anim.trace.get_data_3d())[:, -1]
            np.testing.assert_allclose(end[[0, 2]], x_d[i, :2] + 4.0 * (x[:2] - x_d[i, :2]),
                                       atol=1e-12)
            assert end[1] == tool[1]  # py: not a task coordinate, no error to magnify
    finally:
        anim.close()


@pytest.mark.parametrize("content", [b"", b"not an npz\n", b"PK\x03\x04 truncated"])
def test_a_run_file_that_is_not_an_npz_is_exit_2_naming_it(tmp_path, capsys, content):
    from cso_codegen.runtime.show.animate import main

    bad = tmp_path / "timeseries.npz"
    bad.write_bytes(content)
    assert main([str(bad), "--robot", "a465_planar"]) == 2
    err = capsys.readouterr().err
    assert f"{bad}: not a `simulate --out` timeseries.npz" in err, err


def test_an_output_that_cannot_be_written_is_exit_2_naming_it(tmp_path, capsys):
    from cso_codegen.runtime.show.animate import main

    _, robot = load_shipped("a465_planar")
    t = np.linspace(0.0, 0.1, 11)
    q = np.tile(np.radians([90.0, -90.0, 0.0]), (t.size, 1))
    run = tmp_path / "timeseries.npz"
    np.savez(run, **{"observer/t": t, "observer/q": q,
                     "observer/x_d": np.array([robot.fk(qi) for qi in q])})
    out = tmp_path / "no_such_folder" / "frame.png"
    assert main([str(run), "--robot", "a465_planar", "--still", "0.05", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    # (a line about the backend may come first: the error is the last line)
    assert err.splitlines()[-1].startswith(f"error: {out}: ") and "Traceback" not in err, err
