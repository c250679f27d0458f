"""The force loop does not chatter over its working range (7.46-7.51), and its
first contact overshoots the reference by at most a quarter of it plus 1 N.

A mean is not a steady state: the old admittance held 25 N on average while
the force alternated every step by +-2.8 N. Each run here lasts 6 s and is
judged over its last second by what a person at the wall would notice: the
contact force's ripple, whether its step-to-step alternation grows, the
torques' alternation, and the mean. The grid is tests/force_grid.py.
"""

import pytest
from force_grid import DURATION, POINTS, config

from drake_control import load_scenario, simulate
from drake_control.analysis.impact import impact_peaks
from drake_control.scenarios.builder import build_scenario
from drake_control.scenarios.config import control_period
from drake_control.scenarios.results import CHATTER_TOLERANCE, alternation

WINDOW = 1.0  # [s] judged at the end of each run
GRID = [pytest.param(*point[:5], id=point[5]) for point in POINTS]
assert DURATION > WINDOW


def judge(result, force_reference: float, control_period: float) -> dict[str, float]:
    """The numbers the assertions use, over the last `WINDOW` of `result`."""
    t, f = result.t, result.force_contact[:, 0]
    window = t >= t[-1] - WINDOW
    first, second = window & (t < t[-1] - WINDOW / 2), t >= t[-1] - WINDOW / 2
    # Alternations are taken over one sample per control period (at 500 Hz a
    # held torque moves the force every other plant step by design).
    stride = max(1, round(control_period / (t[1] - t[0])))
    torques = result.actuation[window][::stride]
    return {
        "impact overshoot": result.metrics["impact_peak_force_N"] - force_reference,
        "time to contact": result.metrics["time_to_contact_s"],
        "mean error": abs(f[window].mean() - force_reference) / force_reference,
        "std": f[window].std(),
        "std first half": f[first].std(),
        "std second half": f[second].std(),
        "alternation first half": alternation(f[first][::stride, None])[0],
        "alternation second half": alternation(f[second][::stride, None])[0],
        "torque alternation": alternation(torques).max(),
    }


@pytest.mark.slow
@pytest.mark.parametrize("name, robot, force, modulus, extra", GRID)
def test_the_force_loop_meets_the_wall_and_holds_the_force_without_chatter(
    name, robot, force, modulus, extra
):
    scenario = build_scenario(config(name, robot, force, modulus, extra))
    n = judge(simulate(scenario), force, control_period(scenario.config))
    peaks = impact_peaks(scenario)
    report = ", ".join(f"{k} {v:.3g}" for k, v in n.items())
    # Ripple: std under 0.5 % of the reference (or 0.02 N for the small ones).
    assert n["std"] < max(0.005 * force, 0.02), report
    # Not growing: the period-2 component of the force does not grow over the
    # window, and for the stationary press neither does the std (the slide of
    # force-parallel slows down at the end of the run, which moves the force
    # slowly: its std is judged above, its growth by the alternation).
    assert n["alternation second half"] <= 1.5 * n["alternation first half"] + 1e-3, report
    if name == "force-direct":
        assert n["std second half"] <= 1.5 * n["std first half"] + 1e-3, report
    # Torque chatter: the step-to-step alternation of every torque under
    # CHATTER_TOLERANCE (0.01 N m; the old design alternated by 6.8 N m at 25 N).
    assert n["torque alternation"] < CHATTER_TOLERANCE, report
    assert n["mean error"] < 0.01, report
    # The first contact, judged from the true contact force (the wall's weld):
    # a bounded overshoot, and contact within 1.5 s of the start from home.
    # The target, 1.25 f_r + 1 N; where even the physical bound exceeds it
    # (`drake_control.analysis.impact`: none of today's points), within 20 %
    # of that bound.
    peak = n["impact overshoot"] + force
    if peaks.floor <= peaks.target:
        assert peak <= peaks.target, f"{report}; {peaks}"
    else:
        assert peak <= 1.2 * peaks.floor, f"{report}; {peaks}"
    assert n["time to contact"] <= 1.5, report


def test_the_ripple_metrics_see_the_old_chatter_that_the_mean_hides():
    """The old admittance (B_c = 2 kg, F_c = 300 N s/m) at 25 N on arm6: the
    mean is right, the ripple metrics and the judge are not fooled."""
    config = load_scenario(
        "force-direct",
        force_reference=25.0,
        admittance_mass=2.0,
        admittance_damping=300.0,
        duration=2.0,
    )
    result = simulate(config)
    metrics = result.metrics
    assert abs(metrics["steady_contact_force_N"] - 25.0) < 0.1  # 0.4 %
    assert metrics["force_ripple_std_N"] > 0.05 * 25.0  # ten times the judge's limit
    assert metrics["force_ripple_p2p_N"] > 4.0
    assert metrics["force_chatter_N"] == pytest.approx(metrics["force_ripple_std_N"], rel=0.05)
    n = judge(result, 25.0, config.time_step)
    assert n["std"] > max(0.005 * 25.0, 0.02) and n["torque alternation"] > CHATTER_TOLERANCE
