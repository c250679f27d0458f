"""The per-step float arithmetic of `drake_control.kinematics.vector3` equals numpy's."""

import numpy as np
import pytest
from pydrake.math import RollPitchYaw, RotationMatrix

from drake_control.kinematics import vector3

RNG = np.random.default_rng(7)
CASES = [
    (
        RotationMatrix(RollPitchYaw(RNG.uniform(-np.pi, np.pi, 3))).matrix(),
        RotationMatrix(RollPitchYaw(RNG.uniform(-np.pi, np.pi, 3))).matrix(),
        RNG.normal(size=3),
        RNG.normal(size=3),
    )
    for _ in range(20)
]


@pytest.mark.parametrize("R, S, a, b", CASES)
def test_each_operation_equals_numpy(R, S, a, b):
    rows, other = R.tolist(), S.tolist()
    np.testing.assert_allclose(vector3.cross(a.tolist(), b.tolist()), np.cross(a, b), atol=1e-14)
    np.testing.assert_allclose(vector3.rotate(rows, a.tolist()), R @ a, atol=1e-14)
    np.testing.assert_allclose(vector3.rotate_back(rows, a.tolist()), R.T @ a, atol=1e-14)
    np.testing.assert_allclose(vector3.compose(rows, other), R @ S, atol=1e-14)


def test_rotate_back_undoes_rotate():
    R, _, a, _ = CASES[0]
    rows = R.tolist()
    np.testing.assert_allclose(vector3.rotate_back(rows, vector3.rotate(rows, a)), a, atol=1e-14)
