"""The batch closed loop (runtime/loop/batch.py): same metrics as the single compiled run, the
payload plant against Pinocchio, non-finite runs reported, threads change nothing."""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from cso_codegen.runtime.load.artifacts import ArtifactError
from cso_codegen.runtime.load.compiled import compiler

pytestmark = pytest.mark.skipif(compiler() is None, reason="no C compiler")

GAINS = dict(Kp=(11.0, 6.5, 9.0), Lambda_x=(23.0, 31.0, 17.0), Lambda_z=(27.0, 19.0, 25.0),
             K_beta=(6.0, 12.0, 9.0), K_gamma=(0.05, 0.11, 0.07), k_d=34.0, k=0.02)


@pytest.fixture(scope="module")
def setup():
    from cso_codegen.runtime.experiment.definition import paper_experiment
    from cso_codegen.runtime.experiment.gains import Gains
    from cso_codegen.runtime.load.loader import load_robot
    from cso_codegen.runtime.loop.batch import batch_loop

    experiment = replace(paper_experiment(), duration=1.2, settle_time=0.4)
    robot = load_robot("a465_planar", backend="compiled")
    gains = Gains(**GAINS)
    loop = batch_loop(robot, experiment.sample_period)
    return experiment, robot, gains, loop


def _metrics(loop, experiment, robot, vector, scenario, threads=1):
    from cso_codegen.runtime.experiment.task import task_angle_mask
    from cso_codegen.runtime.loop.batch_inputs import run_inputs

    ri = run_inputs(loop, experiment, robot, vector, scenario)
    out = loop.run(ri.X0, ri.times, ri.P, ri.S, threads=threads)
    return loop.unpack(out[0], ri.times[-1], ri.times.size, task_angle_mask(robot.manifest))


@pytest.mark.parametrize("kp_scale", [1.0, 20.0])
def test_batch_metrics_equal_the_compiled_run(setup, kp_scale):
    """Nominal scenario: the C reduction gives run_closed_loop's metrics (same bits where
    the arithmetic is the same; the RMS sums in another order). K_p x 20 saturates the
    amplifiers in about a thousand samples, so the count is checked on numbers, not 0."""
    from cso_codegen.runtime.experiment.scenarios import Scenario
    from cso_codegen.runtime.loop.closed_loop import run_closed_loop

    experiment, robot, gains, loop = setup
    gains = replace(gains, Kp=tuple(kp_scale * k for k in gains.Kp))
    vector = gains.vector(3, robot.manifest["controller"]["gain_layout"])
    ours = _metrics(loop, experiment, robot, vector, Scenario())
    ref = run_closed_loop(experiment, robot=robot, gains=gains).metrics
    assert ours["ok"]
    assert (ref["input"]["saturation_count"] > 100) == (kp_scale > 1)
    te, rte = ours["tracking_error"], ref["tracking_error"]
    assert te["max_abs_after_settle"] == rte["max_abs_after_settle"]
    assert te["share_all_inside_band"] == rte["share_all_inside_band"]
    np.testing.assert_allclose(te["rms"], rte["rms"], rtol=1e-12)
    assert (ours["observation_error"]["max_abs_after_settle"]
            == ref["observation_error"]["max_abs_after_settle"])
    for key in ("min", "max", "saturation_count"):
        assert ours["input"][key] == ref["input"][key]
    np.testing.assert_allclose(ours["input"]["total_variation_per_second"],
                               ref["input"]["total_variation_per_second"], rtol=1e-12)
    assert ours["joints"]["inside_limits"] == ref["joints"]["inside_limits"]


def test_scenarios_change_the_run_and_threads_do_not(setup):
    from cso_codegen.runtime.experiment.scenarios import Scenario
    from cso_codegen.runtime.loop.batch_inputs import run_inputs

    experiment, robot, gains, loop = setup
    vector = gains.vector(3, robot.manifest["controller"]["gain_layout"])
    scenarios = [Scenario(), Scenario(payload=0.8), Scenario(coulomb_scale=2.0),
                 Scenario(viscous_scale=0.5), Scenario(resolution_scale=8.0)]
    inputs = [run_inputs(loop, experiment, robot, vector, s) for s in scenarios]
    X0, P, S = (np.array([getattr(r, k) for r in inputs]) for k in ("X0", "P", "S"))
    one = loop.run(X0, inputs[0].times, P, S, threads=1)
    two = loop.run(X0, inputs[0].times, P, S, threads=2)
    assert np.array_equal(one, two)
    reversed_ = loop.run(X0[::-1], inputs[0].times, P[::-1], S[::-1], threads=2)
    assert np.array_equal(reversed_[::-1], one)
    # the loop without payload terms gives the same bits where the payload is 0
    from cso_codegen.runtime.loop.batch import batch_loop

    lean = batch_loop(robot, experiment.sample_period, payload=False)
    keep = [0, 2, 3, 4]
    assert np.array_equal(lean.run(X0[keep], inputs[0].times, P[keep], S[keep]), one[keep])
    # every perturbation moves the run's error (row 0 is the nominal)
    error = loop.reduced["max_error_after"]
    block = one[:, error[0]:error[0] + error[1]]
    for i in range(1, len(scenarios)):
        assert not np.array_equal(block[i], block[0]), scenarios[i]


def test_vector_units_and_scalar_loop_give_the_same_bits(setup):
    """The generic (2-lane), AVX2 (4-lane) and AVX-512 (8-lane) vector units and the loop
    of CasADi's scalar C: equal reduced numbers for perturbed plants and a run that
    stops, any run count."""
    from cso_codegen.runtime.experiment.scenarios import Scenario
    from cso_codegen.runtime.loop.batch import batch_loop
    from cso_codegen.runtime.loop.batch_inputs import run_inputs

    experiment, robot, gains, loop = setup
    vector = gains.vector(3, robot.manifest["controller"]["gain_layout"])
    broken = vector.copy()
    broken[15] = 1e300
    cases = [(vector, Scenario()), (vector, Scenario(payload=0.8)),
             (broken, Scenario()), (vector, Scenario(coulomb_scale=2.0)),
             (vector * 1.3, Scenario(viscous_scale=0.5)),
             (vector, Scenario(resolution_scale=8.0))]
    inputs = [run_inputs(loop, experiment, robot, g, s) for g, s in cases]
    X0, P, S = (np.array([getattr(r, k) for r in inputs]) for k in ("X0", "P", "S"))
    times = inputs[0].times
    scalar = batch_loop(robot, experiment.sample_period, vectorize=False)
    assert loop.vectorized and not scalar.vectorized
    reference = scalar.run(X0, times, P, S)
    assert reference[2, 0] == 1.0 and reference[0, 0] == 0.0  # the broken run stops
    for variant in ("auto", "generic", "avx2", "avx512"):
        # 1, 3, 6 runs: groups with lanes left over; runs[2:3]: every run of a group stops
        for rows in (slice(0, 1), slice(0, 3), slice(0, 6), slice(2, 3)):
            try:
                out = loop.run(X0[rows], times, P[rows], S[rows], threads=2, variant=variant)
            except ArtifactError:
                assert variant.startswith("avx")
                continue
            assert np.array_equal(out.view(np.int64), reference[rows].view(np.int64))


@pytest.mark.parametrize("vectorize", [True, False])
def test_batch_units_compile_without_warnings(setup, tmp_path, vectorize):
    """Every C unit of the batch loop (vector or scalar), -Wall -Wextra -Werror."""
    import subprocess

    from cso_codegen.runtime.load.compiled import compiler_command
    from cso_codegen.runtime.loop.batch import batch_sources

    _, _, _, loop = setup
    sizes = dict(n=loop.n, nx=loop.state_size, np=loop.layout.size, ns=loop.n_settings,
                 no=loop.n_out)
    sources, vectorized = batch_sources(loop.sample, sizes, vectorize)
    assert vectorized == vectorize and len(sources) == (3 if vectorize else 1)
    for name, text in sources.items():
        path = tmp_path / name
        path.write_text(text)
        done = subprocess.run([*compiler_command(), "-std=c99", "-O2", "-Wall", "-Wextra",
                               "-Werror", "-fPIC", "-c", str(path), "-o",
                               str(path.with_suffix(".o"))], capture_output=True, text=True)
        assert done.returncode == 0, done.stderr[-2000:]


def test_non_finite_run_is_reported_with_its_sample(setup):
    from cso_codegen.runtime.experiment.scenarios import Scenario

    experiment, robot, gains, loop = setup
    vector = gains.vector(3, robot.manifest["controller"]["gain_layout"])
    vector[15] = 1e300  # k_d: the observer's x̂˙ = … + k_d z overflows within samples
    metrics = _metrics(loop, experiment, robot, vector, Scenario())
    assert not metrics["ok"]
    assert metrics["reason"].startswith("non-finite value at sample ")
    assert "tracking_error" not in metrics


@pytest.mark.parametrize("name", ["a465_planar", "a465"])
def test_payload_and_viscous_plant_against_pinocchio(descriptions, name):
    """q̈ of the perturbed plant = Pinocchio's `aba` with a point mass on the tool frame and
    the viscous torque −(D + δ) q̇ passed in the torque."""
    import pinocchio as pin

    from cso_codegen.runtime.experiment.scenarios import gravity_vector
    from cso_codegen.runtime.experiment.task import position_count
    from cso_codegen.runtime.load.loader import load_robot
    from cso_codegen.runtime.loop.batch import perturbed_dynamics
    from tests.pinocchio_reference import Reference

    desc = descriptions[name]
    robot = load_robot(name)
    n, k = robot.dof, position_count(robot.manifest)
    mass, delta = 0.9, np.linspace(0.4, 1.3, n)
    gravity = gravity_vector(robot)
    np.testing.assert_array_equal(gravity, 9.81 * np.array(desc.gravity_direction)[:k])
    q, v, tau = (ca.SX.sym(s, n) for s in ("q", "v", "tau"))
    fd, _ = perturbed_dynamics(robot, k, ca.DM(mass), ca.DM(delta), ca.DM(gravity))
    ours = ca.Function("fd", [q, v, tau], [fd(q, v, tau)])

    ref = Reference.from_description(desc)
    model = ref.model
    tool = model.frames[ref.tool]
    model.appendBodyToJoint(tool.parentJoint, pin.Inertia(mass, tool.placement.translation,
                                                          np.zeros((3, 3))), pin.SE3.Identity())
    data = model.createData()
    D = np.array([j.viscous_friction for j in desc.joints])
    rng = np.random.default_rng(3)
    for _ in range(4):
        qs = rng.uniform(-1.0, 1.0, n) + np.array([0.8] + [0.0] * (n - 1))
        vs, taus = rng.normal(size=n), rng.normal(size=n) * 3
        expected = pin.aba(model, data, qs, vs, taus - (D + delta) * vs)
        np.testing.assert_allclose(np.asarray(ours(qs, vs, taus)).ravel(), expected,
                                   rtol=1e-9, atol=1e-9)


_TRACE = """
/* test harness: the last state of every lane of every group */
#define CSO_TRACE_RUNS 8
static double trace_x[CSO_TRACE_RUNS][NX];
static int trace_live[CSO_TRACE_RUNS];
static void trace_group(long g, const vd* x, const int* live)
{
    int l, j;
    for (l = 0; l < LANES && g + l < CSO_TRACE_RUNS; ++l) {
        for (j = 0; j < NX; ++j) trace_x[g + l][j] = x[j][l];
        trace_live[g + l] = live[l];
    }
}
int trace_read(double* x, int* live, long runs)
{
    long r;
    int j;
    for (r = 0; r < runs && r < CSO_TRACE_RUNS; ++r) {
        for (j = 0; j < NX; ++j) x[r * NX + j] = trace_x[r][j];
        live[r] = trace_live[r];
    }
    return 1;
}
#define CSO_BATCH_TRACE(g, x, live) trace_group(g, x, live)
"""


def test_a_stopped_lane_follows_a_live_one():
    """A lane whose run diverged takes a live lane's state each time a sample flags it, so
    it never goes on computing from exploding numbers (sin and cos of 1e300 are slow);
    its numbers are never reported, so only this trace of the group's last states sees
    it. Lane 1's run (torque per volt 1e300: the plant's speed overflows at once) stops
    early; lane 0's runs to the end."""
    import ctypes
    from dataclasses import replace

    from cso_codegen.runtime.experiment.definition import paper_experiment
    from cso_codegen.runtime.experiment.gains import paper_gains
    from cso_codegen.runtime.experiment.scenarios import Scenario
    from cso_codegen.runtime.load.compiled import CompiledCasadi
    from cso_codegen.runtime.load.loader import load_robot
    from cso_codegen.runtime.loop.batch import batch_loop, batch_sources
    from cso_codegen.runtime.loop.batch_inputs import run_inputs

    robot = load_robot("a465_planar")
    experiment = replace(paper_experiment(), duration=0.3, settle_time=0.1)
    loop = batch_loop(robot, experiment.sample_period, payload=False)
    sizes = dict(n=robot.dof, nx=loop.state_size, np=loop.layout.size, ns=loop.n_settings,
                 no=loop.n_out)
    sources, vectorized = batch_sources(loop.sample, sizes)
    if not vectorized:
        pytest.skip("the lanes emitter refused this sample function")
    name = loop.sample.name()
    unit = sources[f"{name}_batch.c"]
    sources[f"{name}_batch.c"] = unit.replace("LANES_FN void batch(", _TRACE
                                              + "LANES_FN void batch(", 1)
    compiled = CompiledCasadi(loop.sample, f"{robot.name}_batch_traced", sources)
    layout = robot.manifest["controller"]["gain_layout"]
    gains = paper_gains().vector(robot.dof, layout)
    inputs = [run_inputs(loop, experiment, robot, gains, Scenario()) for _ in range(2)]
    X0, P, S = (np.ascontiguousarray(np.stack([getattr(i, k) for i in inputs]))
                for k in ("X0", "P", "S"))
    loop.layout.split(P[1])["plant"][:robot.dof] = 1e300  # torque per volt
    times = np.ascontiguousarray(inputs[0].times)
    out = np.empty((2, loop.n_out))
    entry = getattr(compiled.library, f"{name}_batch_generic")
    entry.argtypes = (ctypes.c_long, ctypes.c_long) + (ctypes.c_void_p,) * 5
    assert entry(2, times.size, times.ctypes.data, X0.ctypes.data, P.ctypes.data,
                 S.ctypes.data, out.ctypes.data) == 1
    status = out[:, loop.reduced["status"][0]]
    assert status[0] == 0.0 and status[1] != 0.0  # lane 1 stopped, lane 0 ran through
    x = np.empty((2, loop.state_size))
    live = np.empty(2, dtype=np.intc)
    compiled.library.trace_read(ctypes.c_void_p(x.ctypes.data),
                                ctypes.c_void_p(live.ctypes.data), ctypes.c_long(2))
    assert live.tolist() == [1, 0]
    assert np.isfinite(x[1]).all()
    assert np.array_equal(x[1], x[0])  # a copy of the live lane's, then the same steps


def test_runs_inputs_share_a_scenario_and_set_the_gains(setup):
    """The inputs of many runs (the engine's path: each scenario's part built once) are row
    by row those of one run alone, for runs that share a scenario and runs that do not;
    each row carries its own gains, and its controller state is what `ControlObserver`
    resets to from the same reading (the measured reading of q(0), observer started as
    the experiment says)."""
    from cso_codegen.runtime.experiment.scenarios import Scenario, scenario_trajectory
    from cso_codegen.runtime.loop.batch_inputs import run_inputs, runs_inputs
    from cso_codegen.runtime.loop.control_observer import ControlObserver

    experiment, robot, gains, loop = setup
    experiment = replace(experiment, observer_start="measured")  # s(0) depends on Λ_x
    base = gains.vector(3, robot.manifest["controller"]["gain_layout"])
    vectors = [base * (1.0 + 0.1 * i * np.arange(base.size) / base.size) for i in range(4)]
    friction = Scenario("friction", coulomb_scale=2.0)
    scenarios = [Scenario(), friction, Scenario(), friction]
    X0, P, S, times = runs_inputs(loop, experiment, robot, vectors, scenarios)
    n = robot.dof
    for r, (vector, scenario) in enumerate(zip(vectors, scenarios)):
        one = run_inputs(loop, experiment, robot, vector, scenario)
        assert X0[r].tolist() == one.X0.tolist()
        assert P[r].tolist() == one.P.tolist()
        assert S[r].tolist() == one.S.tolist()
        assert times.tolist() == one.times.tolist()
        assert P[r][:base.size].tolist() == vector.tolist()
        q_measured = np.rint(X0[r][:n] / P[r][loop.layout.split(np.arange(P.shape[1]))
                                              ["resolution"]])
        controller = ControlObserver(robot, vector, experiment.sample_period, "measured")
        resolution = P[r][loop.layout.split(np.arange(P.shape[1]))["resolution"]]
        controller.reset(q_measured * resolution,
                         scenario_trajectory(experiment, scenario).sample(0.0))
        assert X0[r][2 * n:].tolist() == controller.state.tolist()
    assert X0[0][2 * n:].tolist() != X0[2][2 * n:].tolist()  # one scenario, other gains
    assert P[0].tolist() != P[1].tolist()  # other friction
