"""A mode of the sampled loop read back as a continuous one (`continuous_mode`):
z = exp(s P) of a known s gives back its frequency and damping ratio, the
signs included (a growing mode has a negative damping ratio)."""

import cmath
import math

import pytest

from drake_control.analysis.linearize import continuous_mode

PERIOD = 1e-3  # [s]


@pytest.mark.parametrize("zeta", [0.05, 0.47, 0.9, -0.2])
@pytest.mark.parametrize("omega", [12.0, 240.0])  # [rad/s] natural frequencies
def test_a_sampled_second_order_pole_gives_back_its_frequency_and_damping(omega, zeta):
    s = complex(-zeta * omega, omega * math.sqrt(1 - zeta**2))
    frequency, damping = continuous_mode(cmath.exp(s * PERIOD), PERIOD)
    assert frequency == pytest.approx(s.imag / (2 * math.pi), rel=1e-9)
    assert damping == pytest.approx(zeta, rel=1e-9)


def test_real_modes_decay_with_damping_one_and_grow_with_minus_one():
    assert continuous_mode(0.95, PERIOD) == pytest.approx((0.0, 1.0))
    assert continuous_mode(1.05, PERIOD) == pytest.approx((0.0, -1.0))


def test_an_alternating_mode_is_at_the_nyquist_frequency():
    """z = -r: period-2 chatter, at 1 / (2 P), damped where r < 1."""
    frequency, damping = continuous_mode(-0.5, PERIOD)
    assert frequency == pytest.approx(1 / (2 * PERIOD))
    assert 0 < damping < 1
    assert continuous_mode(-2.17, PERIOD)[1] < 0


def test_z_zero_is_an_infinitely_fast_decay():
    assert continuous_mode(0.0, PERIOD) == (0.0, 1.0)
