"""Three-vectors and 3 x 3 rotations on Python floats, for code that runs every step.

A numpy call on a 3-vector costs more than its arithmetic; these take and
return lists of floats (a rotation as its rows, e.g. ``R.matrix().tolist()``).
"""

from __future__ import annotations

from collections.abc import Sequence

Vector3 = Sequence[float]
Rows3 = Sequence[Sequence[float]]


def cross(a: Vector3, b: Vector3) -> list[float]:
    """Returns a x b."""
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def rotate(R: Rows3, v: Vector3) -> list[float]:
    """Returns R v."""
    return [row[0] * v[0] + row[1] * v[1] + row[2] * v[2] for row in R]


def rotate_back(R: Rows3, v: Vector3) -> list[float]:
    """Returns R^T v."""
    r0, r1, r2 = R
    return [r0[j] * v[0] + r1[j] * v[1] + r2[j] * v[2] for j in range(3)]


def compose(R: Rows3, S: Rows3) -> list[list[float]]:
    """Returns the rows of R S."""
    s0, s1, s2 = S
    return [[r[0] * s0[j] + r[1] * s1[j] + r[2] * s2[j] for j in range(3)] for r in R]
