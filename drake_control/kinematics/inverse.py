"""Inverse kinematics of a `TaskSpace`: damped Newton steps to one pose, and the
IK of a whole logged path (`TaskSpace.solve_ik` and `TaskSpace.track_ik`)."""

import math
from collections.abc import Sequence

import numpy as np

from drake_control.errors import InputError


class UnreachablePose(InputError):
    """The inverse kinematics did not reach its target; `error` is the pose
    error x~ where it stopped (the task's axes)."""

    def __init__(self, message: str, error: np.ndarray):
        super().__init__(message)
        self.error = error


def solve_ik(
    task,
    x_r: Sequence[float],
    q_guess: Sequence[float],
    *,
    tolerance: float = 1e-12,
    max_iterations: int = 200,
) -> np.ndarray:
    """Returns q with k(q) = x_r, by damped Newton steps from `q_guess`.

    Steps are q += J^+ x~ (the minimum-norm step where m < n), halved
    until the error decreases, and clamped to the joint limits.

    Raises:
        ValueError: if the iteration does not reach |x~| < `tolerance`
            (x_r out of reach, or the guess on the wrong side of a limit).
    """
    x_r = _target(task, x_r)
    q = np.clip(
        np.asarray(q_guess, dtype=float),
        task.model.GetPositionLowerLimits(),
        task.model.GetPositionUpperLimits(),
    )
    x, J = task.pose_and_jacobian(q)
    return _newton(task, x_r, q, x, J, tolerance, max_iterations)[0]


def track_ik(
    task,
    x_r: np.ndarray,
    q_start: Sequence[float],
    *,
    tolerance: float = 1e-10,
    stride: int = 100,
) -> np.ndarray:
    """Returns the IK of every pose of the (T, m) `x_r`, following the path from
    `q_start`, NaN where a pose has no solution.

    Every `stride`-th pose (and the last) is solved in turn by `solve_ik`'s
    steps from the previous one's solution, the first from `q_start`. Then
    all poses at once by full Newton steps from the interpolation of those
    solutions; a pose where these do not decrease the error to `tolerance`
    is solved by `solve_ik`'s steps from the solution of the pose before it.
    A redundant task (m < n) has no unique IK: there every pose is solved in
    turn (stride 1), so that each solution is the previous one plus
    minimum-norm steps.
    """
    x_r = np.asarray(x_r, dtype=float)
    if x_r.ndim != 2 or x_r.shape[1] != task.num_axes:
        raise InputError(f"x_r must be (T, {task.num_axes}) poses {task.axes}, got {x_r.shape}")
    changed = np.ones(len(x_r), dtype=bool)
    changed[1:] = np.any(x_r[1:] != x_r[:-1], axis=1)
    if not changed.all():  # a repeated pose has the previous pose's solution
        q = track_ik(task, x_r[changed], q_start, tolerance=tolerance, stride=stride)
        return q[np.cumsum(changed) - 1]
    if task.num_axes < task.model.num_positions():
        stride = 1
    T, lower, upper = len(x_r), *_limits(task)
    valid = np.all(np.isfinite(x_r), axis=1)
    if "theta" in task.axes:
        valid &= np.abs(np.cos(x_r[:, task.axes.index("theta")])) >= task.singularity_tolerance
    out = np.full((T, task.model.num_positions()), np.nan)
    q = np.clip(np.asarray(q_start, dtype=float), lower, upper)
    x, J = task.pose_and_jacobian(q)
    coarse = [*range(0, T - 1, stride), T - 1] if T else []
    for k in coarse:
        if valid[k]:
            try:
                q, x, J = _newton(task, x_r[k], q, x, J, tolerance, 200)
                out[k] = q
            except InputError:
                pass
    solved = np.isfinite(out[:, 0])
    todo = valid & ~solved
    if not todo.any():
        return out
    samples, known = np.flatnonzero(todo), np.flatnonzero(solved)
    guess = np.empty((samples.size, out.shape[1]))
    for i in range(out.shape[1]):
        guess[:, i] = np.interp(samples, known, out[known, i]) if known.size else q[i]
    out[samples] = _newton_all(task, x_r[samples], guess, tolerance)
    for k in samples[np.isnan(out[samples, 0])]:
        before = np.flatnonzero(np.isfinite(out[:k, 0]))
        q = out[before[-1]] if before.size else np.clip(q_start, lower, upper)
        try:
            out[k] = _newton(task, x_r[k], q, *task.pose_and_jacobian(q), tolerance, 200)[0]
        except InputError:
            pass
    return out


def _newton_all(
    task, x_r: np.ndarray, q: np.ndarray, tolerance: float, iterations: int = 20
) -> np.ndarray:
    """Full Newton steps (clamped to the joint limits) for all rows at once while
    each row's error decreases, at most `iterations`; returns the rows that
    reached `tolerance`, NaN for the others."""
    lower, upper = _limits(task)
    out = np.full_like(q, np.nan)
    rows, previous = np.arange(len(q)), np.full(len(q), np.inf)
    for _ in range(iterations):
        x, J, singular = task.batch_kinematics(q, jacobian=True)
        error = task.pose_error(x_r[rows], x)
        norm = np.sqrt(np.einsum("ij,ij->i", error, error))
        done = norm < tolerance
        out[rows[done]] = q[done]
        going = ~done & ~singular & (norm < previous)
        rows, q, J, error, previous = (a[going] for a in (rows, q, J, error, norm))
        if not rows.size:
            break
        q = np.clip(q + _newton_steps(J, error), lower, upper)
    return out


def _target(task, x_r) -> np.ndarray:
    x_r = np.asarray(x_r, dtype=float)
    if x_r.shape != (task.num_axes,) or not np.all(np.isfinite(x_r)):
        raise InputError(f"x_r must be {task.num_axes} finite numbers {task.axes}, got {x_r}")
    task.check_pose_angles(x_r, "the IK target")
    return x_r


def _newton(task, x_r, q, x, J, tolerance: float, max_iterations: int):
    """Damped Newton steps towards x_r from q (whose pose x and Jacobian J are
    given); returns (q, x, J) at the solution or raises InputError."""
    lower, upper = task.model.GetPositionLowerLimits(), task.model.GetPositionUpperLimits()
    square = task.num_axes == q.size
    q_start, error = q, task.pose_error(x_r, x)
    for _ in range(max_iterations):
        norm = math.sqrt(error @ error)
        if norm < tolerance:
            return q, x, J
        try:
            step = np.linalg.solve(J, error) if square else np.linalg.lstsq(J, error)[0]
        except np.linalg.LinAlgError:  # exactly singular: the least-squares step
            step = np.linalg.lstsq(J, error)[0]
        for _ in range(30):
            q_new = np.clip(q + step, lower, upper)
            x_new, J_new = task.pose_and_jacobian(q_new)
            error_new = task.pose_error(x_r, x_new)
            if math.sqrt(error_new @ error_new) < norm:
                break
            step *= 0.5
        else:
            break
        q, x, error, J = q_new, x_new, error_new, J_new
    raise UnreachablePose(
        f"inverse kinematics did not converge to x_r = {np.round(x_r, 6).tolist()} "
        f"({task.axes}): residual {np.linalg.norm(error):.3g} after {max_iterations} "
        f"iterations from q_guess {np.round(np.asarray(q_start, float), 4).tolist()}; "
        f"the target may be out of reach or behind a joint limit",
        error,
    )


def _limits(task) -> tuple[np.ndarray, np.ndarray]:
    return task.model.GetPositionLowerLimits(), task.model.GetPositionUpperLimits()


def _newton_steps(J: np.ndarray, error: np.ndarray) -> np.ndarray:
    """Returns the (minimum-norm) steps J^+ e of the stacks J (T, m, n), e (T, m)."""
    if J.shape[1] == J.shape[2]:
        try:
            return np.linalg.solve(J, error[..., None])[..., 0]
        except np.linalg.LinAlgError:  # one of them exactly singular
            pass
    return (np.linalg.pinv(J) @ error[..., None])[..., 0]
