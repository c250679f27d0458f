"""Gains from a natural frequency and a damping ratio, scaled to the robot's inertia."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from drake_control.errors import InputError


def _check_bandwidth(natural_frequency: float, damping_ratio: float):
    if not (np.isfinite(natural_frequency) and natural_frequency > 0):
        raise InputError(f"natural_frequency must be > 0 rad/s, got {natural_frequency}")
    if not (np.isfinite(damping_ratio) and damping_ratio >= 0):
        raise InputError(f"damping_ratio must be >= 0, got {damping_ratio}")


def joint_gains(
    model: MultibodyPlant,
    q,
    natural_frequency: float,
    damping_ratio: float = 1.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Returns per-joint (kp, kd) = (B_ii w^2, 2 zeta w B_ii) at configuration `q`.

    For the laws that do not multiply by B^(q) (7.2, 7.4, 7.7): each joint,
    seen alone with inertia B_ii, then has natural frequency `natural_frequency`
    [rad/s] and damping ratio `damping_ratio`. One scalar gain for an 8 kg
    upper arm and a 0.2 kg wrist would leave the wrist unstable at 1 kHz.
    """
    _check_bandwidth(natural_frequency, damping_ratio)
    context = model.CreateDefaultContext()
    model.SetPositions(context, np.asarray(q, dtype=float))
    inertia = np.diag(model.CalcMassMatrix(context))
    return inertia * natural_frequency**2, inertia * 2.0 * damping_ratio * natural_frequency


def unit_gains(size: int, natural_frequency: float, damping_ratio: float = 1.0):
    """Returns (kp, kd) = (w^2, 2 zeta w) for the laws that multiply by B^ (7.14, 7.40)."""
    _check_bandwidth(natural_frequency, damping_ratio)
    return (
        np.full(size, natural_frequency**2),
        np.full(size, 2.0 * damping_ratio * natural_frequency),
    )


def task_inertia_matrix(task, q) -> np.ndarray:
    """Returns Lambda = (J B^-1 J^T)^-1 (m x m) at configuration `q`: the
    task-space (operational) inertia [kg, kg m^2]."""
    model = task.model
    context = model.CreateDefaultContext()
    model.SetPositions(context, np.asarray(q, dtype=float))
    J = task.jacobian(context)
    return np.linalg.inv(J @ np.linalg.solve(model.CalcMassMatrix(context), J.T))


def task_inertia(task, q, inertia: str = "apparent") -> np.ndarray:
    """Returns an inertia m_i of each task axis at configuration `q` [kg, kg m^2].

    * ``"apparent"``: m_i = 1 / (J B^-1 J^T)_ii, what a force along axis i
      alone accelerates.
    * ``"task"``: m_i = diag((J B^-1 J^T)^-1), the task-space (operational)
      inertia Lambda, which is far larger on axes coupled to heavy links:
      the force that inverse dynamics (7.40) spends on a unit acceleration
      of axis i.
    """
    model = task.model
    context = model.CreateDefaultContext()
    model.SetPositions(context, np.asarray(q, dtype=float))
    J = task.jacobian(context)
    mobility = J @ np.linalg.solve(model.CalcMassMatrix(context), J.T)
    if inertia == "apparent":
        return 1.0 / np.diag(mobility)
    if inertia == "task":
        return np.diag(np.linalg.inv(mobility))
    raise InputError(f"unknown inertia {inertia!r}; valid: 'apparent', 'task'")


def task_gains(
    task,
    q,
    natural_frequency: float,
    damping_ratio: float = 1.0,
    inertia: str = "apparent",
):
    """Returns per-axis (kp, kd) = (m_i w^2, 2 zeta w m_i) for the task laws 7.23, 7.29.

    m_i is an inertia of task axis i at configuration `q` (`task_inertia`),
    in the role that B_ii plays in `joint_gains`: the ``"apparent"`` one
    gives each axis alone the frequency w, and the damping stays well inside
    the 1 kHz stability bound: use it with a damping term (7.29). The
    ``"task"`` inertia gives the stiffer springs that the pure P law (7.23)
    needs against gravity; with a damping term it would make the light wrist
    unstable.
    """
    _check_bandwidth(natural_frequency, damping_ratio)
    masses = task_inertia(task, q, inertia)
    return masses * natural_frequency**2, masses * 2.0 * damping_ratio * natural_frequency
