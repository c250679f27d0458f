"""The closed loop linearized: its eigenvalues against the chapter and against simulation.

The step map's Jacobian comes from central differences advanced by the
Simulator (drake_control.analysis.linearize); these tests check it three ways: against
the chapter's error dynamics in free space (7.19, 7.40; a joint loop's modes
to their analytic discrete roots, frequency, damping ratio and joint),
against what the simulation does with a small perturbation, and on a loop
that chatters.
"""

import re

import numpy as np
import pytest
from pydrake.systems.analysis import InitializeParams, Simulator

from drake_control import WallConfig, build_scenario, load_scenario, simulate
from drake_control.analysis.linearize import (
    _NumericState,
    assign_nearest,
    format_report,
    linearize,
    operating_point,
)
from drake_control.analysis.predictions import elastic_normal_force
from drake_control.controllers.base import joint_damping
from drake_control.scenarios.results import CHATTER_TOLERANCE

OLD_DEFAULT = {"force.admittance_mass": 2.0, "force.admittance_damping": 300.0}
"""The force loop's admittance before the stability work: B_c = 2 kg, F_c = 300 N s/m."""


def _match(computed: np.ndarray, predicted: np.ndarray) -> np.ndarray:
    """Relative distance |z_c - z_p| / |z_p| of each prediction to the computed
    eigenvalue assigned to it one to one (`assign_nearest`)."""
    pair = assign_nearest(predicted, computed)
    assert (pair >= 0).all(), "fewer computed eigenvalues than predictions"
    return np.abs(computed[pair] - predicted) / np.maximum(np.abs(predicted), 1e-12)


def _clusters(values: np.ndarray, radius: float) -> list[np.ndarray]:
    """The indices of `values` in groups linked by distances under `radius`
    (single linkage): a lone value is a group of one."""
    group = np.arange(values.size)
    for i, j in zip(*np.nonzero(np.abs(values[:, None] - values[None, :]) < radius), strict=True):
        group[group == group[j]] = group[i]
    return [np.flatnonzero(group == g) for g in np.unique(group)]


@pytest.mark.parametrize("controller", ["joint-inverse-dynamics", "task-inverse-dynamics"])
def test_free_space_eigenvalues_are_the_chapters_error_dynamics(robot, controller):
    """In free space with the exact model, every eigenvalue of the loop is one of
    z = exp(s P), s a root of s^2 + Kd s + Kp per axis (7.19, 7.40), to 1 %."""
    lin = linearize(load_scenario(controller, robot=robot, reference="hold", duration=0.5))
    predicted = np.array([p.eigenvalue for p in lin.predictions])
    n = build_scenario(load_scenario(controller, robot=robot)).q0.size
    assert predicted.size == 2 * n and lin.eigenvalues.size == 2 * n, format_report(lin)
    distance = _match(lin.eigenvalues, predicted)
    assert distance.max() < 0.01, f"{distance.max():.2%}\n{format_report(lin)}"
    assert 0.95 < lin.spectral_radius < 1.0


def test_a_joint_loop_has_the_laws_frequency_and_damping_ratio_in_its_joints():
    """Joint-space inverse dynamics on planar2 in free space with a damping
    ratio of 0.3: each joint's error follows e'' + 2 zeta w e' + w^2 e = 0
    (7.19; Kp = w^2, Kd = 2 zeta w, w = 12 rad/s).

    Sampled at the plant's step T = P = 1 ms, the law's torque held over the
    step: the plant steps semi-implicitly (v+ = v + T a, q+ = q + T v+) with
    its joint damping D applied at v+ (the law cancels it at v), so
    (B + T D)(v+ - v) = T B y with y = -Kp e - Kd v. A joint alone, g the
    diagonal of (B + T D)^-1 B, has
    z^2 - (2 - g T (Kd + T Kp)) z + 1 - g T Kd = 0; the off-diagonal (3.6e-4)
    couples the joints and moves the roots by 2e-7: the modes' eigenvalues
    are those roots to 1e-6. Their continuous equivalents s = log(z) / T
    are the law's up to the step's T Kd / 2 = 0.36 %, the implicit damping's
    1 - g = T D (B^-1)_ii (0.09 %, 0.46 %) and (T w)^2 = 0.014 %: the
    frequency w sqrt(1 - zeta^2) / (2 pi) = 1.822 Hz and the damping ratio
    0.3 to 1 % (measured 0.15 %). Each mode lives in one joint, its angle and
    speed, and the report prints it so: a flipped sign of the damping ratio,
    a frequency off by 2 pi or a mode named after the other joint fails."""
    zeta = 0.3
    config = load_scenario(
        "joint-inverse-dynamics",
        robot="planar2",
        reference="hold",
        duration=0.5,
        **{"gains.damping_ratio": zeta},
    )
    scenario = build_scenario(config)
    lin = linearize(scenario)
    kp, kd, T = scenario.controller.kp, scenario.controller.kd, lin.period
    w = np.sqrt(kp)
    np.testing.assert_allclose(kd, 2 * zeta * w)
    plant = scenario.plant
    B = plant.CalcMassMatrix(
        plant.GetMyContextFromRoot(operating_point(scenario, 0.5).get_context())
    )
    g = np.diag(np.linalg.solve(B + T * np.diag(joint_damping(plant)), B))
    modes = lin.modes()
    report = format_report(lin)
    assert len(modes) == 2, report
    for joint in (1, 2):
        (mode,) = [m for m in modes if f"joint {joint} angle" in m.states]
        assert set(mode.states) == {f"joint {joint} angle", f"joint {joint} speed"}, report
        i = joint - 1
        roots = np.roots([1.0, -(2 - g[i] * T * (kd[i] + T * kp[i])), 1 - g[i] * T * kd[i]])
        assert abs(mode.eigenvalue - roots[roots.imag > 0][0]) < 1e-6, report
        assert mode.frequency_hz == pytest.approx(
            w[i] * np.sqrt(1 - zeta**2) / (2 * np.pi), rel=0.01
        )
        assert mode.damping_ratio == pytest.approx(zeta, rel=0.01), report
        states = rf"joint {joint} (angle|speed), joint {joint} (angle|speed)"
        assert re.search(rf" 1\.82 +\+0\.300  {states}$", report, re.MULTILINE), report


def test_a_stable_force_loop_at_1_khz_has_a_radius_just_below_one(robot):
    lin = linearize(load_scenario("force-direct", robot=robot, duration=2.5))
    assert 0.99 < lin.spectral_radius < 1.0, format_report(lin)
    # Every state has a label of its own, in words.
    assert len(set(lin.state_labels)) == len(lin.state_labels) == len(lin.state_names)
    words = {"joint 2 speed", "sensor force x", "admittance offset along n", "approach in contact"}
    assert words <= set(lin.state_labels), lin.state_labels
    assert lin.chatter_amplitude is None
    # No mode near -1: the period-2 family is far inside the circle.
    negative = lin.eigenvalues[lin.eigenvalues.real < 0]
    assert np.abs(negative).max(initial=0.0) < 0.5, format_report(lin)


@pytest.mark.slow
def test_on_a_frictionless_wall_the_force_loop_is_the_admittance_on_the_wall(robot):
    """The dominant root of B_c s^2 + F_c s + k_e (7.48 with f = k_e x, k_e the
    contact's stiffness) is among the computed eigenvalues, to 0.5 %. The
    chapter's picture assumes x = x_c, which holds for the roots slower than
    the inverse-dynamics loop (planar2's other root, -180 1/s, is not); with
    friction the sticking tip couples the axes and adds slower modes."""
    wall = WallConfig(friction=0.0)
    lin = linearize(load_scenario("force-direct", robot=robot, duration=2.5, wall=wall))
    on_wall = np.array([p.eigenvalue for p in lin.predictions if "on the wall" in p.source])
    assert on_wall.size == 2
    dominant = on_wall[np.abs(on_wall) > np.abs(on_wall).max() - 1e-9]
    assert _match(lin.eigenvalues, dominant).max() < 0.005, format_report(lin)


@pytest.mark.slow
def test_the_old_admittance_chatters_and_the_analysis_says_so():
    """B_c = 2 kg on arm6 (task inertia 15 kg along x) at 25 N: the simulation
    alternates every step, the analysis finds the period-2 orbit, linearizes
    at its centre and reports an eigenvalue beyond -1; the default design
    (B_c = Lambda_xx) neither chatters nor has one.

    The mean force is right once the orbit is periodic: the admittance's
    state comes back every two steps, so its two force errors cancel and the
    pair's mean is f_r exactly (measured 25.0000 N from 2.2 s on). The
    window's 501 samples leave one of the +-2.8 N alternation unpaired,
    2.8 / 501 = 0.006 N, hence 0.02 N. The run lasts 3 s: the chatter starts
    at about 1.4 s (after contact at 0.75 s and the force's rise) and grows
    until 2.2 s, and while it grows the pair's mean dips to 24.91 N; a 2 s
    run averaged that growth (24.94 N since the approach of the contact
    transitions moved the contact later)."""
    config = load_scenario("force-direct", force_reference=25.0, duration=3.0, **OLD_DEFAULT)
    result = simulate(config)
    assert result.metrics["actuation_chatter_Nm"] > 100 * CHATTER_TOLERANCE
    assert result.metrics["chatter_frequency_Hz"] == pytest.approx(500.0, abs=5.0)
    assert result.metrics["force_ripple_std_N"] > 1.0  # while the mean is right:
    assert result.metrics["steady_contact_force_N"] == pytest.approx(25.0, abs=0.02)
    lin = linearize(config)
    assert lin.chatter_amplitude is not None
    assert lin.spectral_radius >= 1.0
    dominant = lin.modes(1)[0].eigenvalue
    assert dominant.real < -1.0 and abs(dominant.imag) < 1e-6, format_report(lin)

    design = load_scenario("force-direct", force_reference=25.0, duration=2.0)
    assert simulate(design).metrics["actuation_chatter_Nm"] < CHATTER_TOLERANCE
    assert linearize(design).spectral_radius < 1.0


def test_the_linearization_predicts_a_perturbed_simulation():
    """A small perturbation along the slowest mode, simulated 200 periods,
    follows A^k (to 5 % of its size)."""
    scenario = build_scenario(load_scenario("force-direct", robot="planar2", duration=2.5))
    lin = linearize(scenario)
    simulator = operating_point(scenario, lin.time)
    base = simulator.get_context().Clone()
    context = simulator.get_mutable_context()
    state = _NumericState(scenario, base)
    z0 = state.get(base)
    mode = np.argmax(np.abs(lin.eigenvalues))
    direction = lin.eigenvectors[:, mode].real
    direction /= np.abs(direction).max()

    def run(z, steps=200):
        context.SetTimeStateAndParametersFrom(base)
        state.set(context, z)
        simulator.Initialize(InitializeParams(suppress_initialization_events=True))
        simulator.AdvanceTo(lin.time + steps * lin.period)
        return state.get(context)

    size = 1e-4
    simulated = (run(z0 + size * direction) - run(z0)) / size
    predicted = np.linalg.matrix_power(lin.A, 200) @ direction
    assert np.abs(simulated - predicted).max() < 0.05 * np.abs(predicted).max()


def test_the_unperturbed_step_map_continues_the_simulation_exactly():
    scenario = build_scenario(load_scenario("force-parallel", robot="planar2", duration=2.0))
    simulator = operating_point(scenario, 2.0)
    context = simulator.get_mutable_context()
    state = _NumericState(scenario, context)
    restarted = context.Clone()
    simulator.AdvanceTo(2.003)
    again = Simulator(scenario.diagram, restarted)
    again.Initialize(InitializeParams(suppress_initialization_events=True))
    again.AdvanceTo(2.003)
    np.testing.assert_array_equal(state.get(restarted), state.get(context))


CLUSTER = 5e-3
"""Eigenvalues closer than this are one cluster of near-repeated roots."""


@pytest.mark.slow
def test_the_difference_step_does_not_matter(robot):
    """1e-5 (the default) and 1e-6 give the same loop in contact: the solver's
    tolerance does not show in the differences.

    Compared is what is well defined. At P = 1 ms inverse dynamics turns
    7.40's critically damped (s + 40)^2 into the pair 0.967, 0.951 on every
    axis alike: two m-fold eigenvalues, which the contact's coupling spreads
    into clusters 2-3e-3 wide. In such a cluster each eigenvalue is ill
    conditioned (nearly parallel eigenvectors): on arm6 the two steps move
    one member by 2.2e-4 and the cluster's mean, the trace of A over the
    cluster's invariant subspace, by 4e-6; each shift is the first-order
    w^H dA v / w^H v of the two Jacobians' difference (to 10 %), not a
    square-root split. So the eigenvalues are paired one to one
    (`assign_nearest`; pairing in order paired 0.951672 with 0.951624, which
    has its own partner within 1e-7), and a lone eigenvalue (none other
    within CLUSTER) and each cluster's mean agree to 1e-4 (measured at most
    3.2e-5 and 4e-6), each member of a cluster to 1e-3: 1 1/s of
    s = log(z) / P, 2.5 % of the 40 1/s that the cluster comes from
    (measured 2.2e-4)."""
    scenario = build_scenario(load_scenario("force-direct", robot=robot, duration=2.5))
    coarse = linearize(scenario, epsilon=1e-5).eigenvalues
    fine = linearize(scenario, epsilon=1e-6).eigenvalues
    assert coarse.size == fine.size
    paired = fine[assign_nearest(coarse, fine)]
    for members in _clusters(coarse, CLUSTER):
        where = f"the cluster {np.round(coarse[members], 6)} -> {np.round(paired[members], 6)}"
        assert abs(paired[members].mean() - coarse[members].mean()) < 1e-4, where
        bound = 1e-4 if members.size == 1 else 1e-3
        assert np.abs(paired[members] - coarse[members]).max() < bound, where


@pytest.mark.slow
def test_the_contact_stiffness_integrates_the_steady_force(robot):
    """The elastic force that contact_stiffness differentiates is the steady
    contact force (the Hunt-Crossley term vanishes at rest), to 1 %, on a
    frictionless wall (a sticking tip's friction has an x part on tilted faces)."""
    config = load_scenario("force-direct", robot=robot, duration=2.5, wall=WallConfig(friction=0.0))
    scenario = build_scenario(config)
    context = operating_point(scenario, 2.5).get_context()
    plant_context = scenario.plant.GetMyContextFromRoot(context)
    normal = scenario.config.wall.unit_normal
    force = elastic_normal_force(scenario.plant, plant_context, normal)
    assert force == pytest.approx(10.0, rel=0.01)
    assert linearize(scenario).contact_stiffness > 1e3


def test_bad_operating_times_are_refused():
    with pytest.raises(ValueError, match="operating time"):
        linearize(load_scenario("joint-pd", robot="planar2"), at=-1.0)
