"""The plant's shared reciprocals (cso_codegen/runtime/loop/plant_division.py): the rewrite
is a·(1/d) as Python floats compute it, divisions by a value used once and by constants
stay, powers of two give the same bits, and every engine's final graph keeps the saving
(CasADi would fold a·(1/d) back into a/d when a graph is called or CSE'd)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from cso_codegen.runtime.experiment.definition import paper_experiment
from cso_codegen.runtime.experiment.task import position_count
from cso_codegen.runtime.load.loader import load_robot
from cso_codegen.runtime.loop import batch, closed_loop, plant
from cso_codegen.runtime.loop.plant_division import division_count, shared_reciprocals


def _toy() -> ca.Function:
    x = ca.SX.sym("x", 5)
    d = x[3] * x[4] + 1.5  # divides three times
    return ca.Function("toy", [x], [ca.vertcat(x[0] / d, x[1] / d, x[2] / d,
                                               x[0] / x[4],  # once: kept
                                               x[1] / 0.25,  # a power of two
                                               x[2] / 3.0)])  # a constant: kept


def _operations(fn: ca.Function) -> int:
    skip = (ca.OP_CONST, ca.OP_INPUT, ca.OP_OUTPUT)
    return sum(fn.instruction_id(k) not in skip for k in range(fn.n_instructions()))


def test_toy_rewrite_is_the_float_arithmetic():
    fn = _toy()
    out = shared_reciprocals(fn)
    assert division_count(fn) == 6
    assert division_count(out) == 3  # 1/d, x0/x4, x2/3
    assert _operations(out) == _operations(fn) + 1  # 1/d added, nothing else
    rng = np.random.default_rng(3)
    for _ in range(200):
        v = rng.normal(size=5) * 10.0 ** rng.uniform(-3, 3, 5)
        a, b, c, e, f = (float(t) for t in v)
        d = e * f + 1.5
        r = 1.0 / d
        expected = [a * r, b * r, c * r, a / f, b * 4.0, c / 3.0]
        got = np.asarray(out(v)).ravel().tolist()
        assert got == expected  # bit for bit, CasADi's VM
        original = np.asarray(fn(v)).ravel()
        assert got[4] == original[4]  # a power of two: the same bits as the division
        assert np.allclose(got, original, rtol=4e-16, atol=0)


def test_no_shared_value_no_change():
    x = ca.SX.sym("x", 3)
    fn = ca.Function("f", [x], [ca.vertcat(x[0] / x[1], x[1] / x[2], x[2] / 3.0)])
    out = shared_reciprocals(fn)
    assert division_count(out) == 3
    v = np.array([0.3, 7.1, -2.2])
    assert np.asarray(out(v)).ravel().tolist() == np.asarray(fn(v)).ravel().tolist()


def test_only_sx():
    x = ca.MX.sym("x")
    with pytest.raises(TypeError, match="not an SX Function"):
        shared_reciprocals(ca.Function("f", [x], [1 / x]))


@pytest.fixture(scope="module")
def paper():
    experiment = paper_experiment()
    return experiment, load_robot(experiment.robot, backend="compiled")


def _identity(fn):
    return fn


def test_batch_graph_keeps_the_saving(paper, monkeypatch):
    """The batch's sample has exactly the rewritten plant's divisions plus the controller's:
    what the rewrite saved on the plant is saved on the whole graph."""
    experiment, robot = paper
    args = (robot, experiment.sample_period, experiment.substeps, experiment.quantize)
    k = position_count(robot.manifest)
    for payload in (False, True):
        rewritten = batch.batch_sample_function(*args, payload=payload)
        step = division_count(batch._plant_step(*args[:3], k, payload))
        with monkeypatch.context() as m:
            m.setattr(batch, "shared_reciprocals", _identity)
            original = batch.batch_sample_function(*args, payload=payload)
            saved = division_count(batch._plant_step(*args[:3], k, payload)) - step
        assert saved >= 30  # the paper's arm: 52 plant divisions by 13 values, 60 with payload
        assert division_count(rewritten) == division_count(original) - saved


def test_closed_loop_and_compiled_plant_keep_the_saving(paper, monkeypatch):
    """The plant's sample graph, its measuring graph (the compiled plant map) and the
    compiled closed loop's sample all keep the rewritten plant's divisions."""
    experiment, robot = paper
    run = plant.Plant(robot, substeps=experiment.substeps, dt=experiment.sample_period)

    def counts():
        graph = run.graph
        return (division_count(graph),
                division_count(plant._measuring_graph(graph, robot.dof)),
                division_count(closed_loop.sample_function(robot, run)))

    rewritten = counts()
    with monkeypatch.context() as m:
        m.setattr(plant, "shared_reciprocals", _identity)
        m.setattr(plant, "_GRAPHS", {})
        original = counts()
    saved = original[0] - rewritten[0]
    assert saved >= 30
    assert [o - r for o, r in zip(original, rewritten)] == [saved] * 3


def test_rewritten_plant_is_the_plant(paper, monkeypatch):
    """One sample of the rewritten plant against the plant with its divisions: the same
    state to a few ulps, from states with the joints moving and at rest (stick-slip)."""
    experiment, robot = paper
    run = plant.Plant(robot, substeps=experiment.substeps, dt=experiment.sample_period)
    rewritten = run.graph
    with monkeypatch.context() as m:
        m.setattr(plant, "shared_reciprocals", _identity)
        m.setattr(plant, "_GRAPHS", {})
        original = run.graph
    assert division_count(rewritten) < division_count(original)
    joints = robot.manifest["plant"]["joints"]
    p = np.concatenate([[float(j[key]) for j in joints]
                        for key in ("torque_per_volt", "voltage_limit", "coulomb_friction")])
    rng = np.random.default_rng(7)
    for i in range(50):
        q = rng.uniform(-1.0, 1.0, robot.dof)
        qd = rng.normal(size=robot.dof) * (0.0 if i % 5 == 0 else 1.0)
        u = rng.uniform(-12.0, 12.0, robot.dof)
        a = [np.asarray(v).ravel() for v in rewritten(np.concatenate([q, qd]), u, p)]
        b = [np.asarray(v).ravel() for v in original(np.concatenate([q, qd]), u, p)]
        for x, y in zip(a, b):
            assert np.allclose(x, y, rtol=1e-12, atol=1e-15)
