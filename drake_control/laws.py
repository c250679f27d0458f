"""The chapter's laws as the scenarios make them: default gains from the robot's inertia.

Each factory takes a `LawSetup` (the config, the controller's model and task
space, the start configuration) and returns the controller system; the
registry `drake_control.config.SCENARIOS` names the factory of each scenario.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from drake_control.controller_base import as_gain
from drake_control.errors import InputError
from drake_control.gains import joint_gains, task_gains, unit_gains
from drake_control.joint_control import (
    JointInverseDynamicsController,
    JointPdController,
    JointPdGravityController,
)
from drake_control.kinematics import TaskSpace
from drake_control.task_control import (
    InverseJacobianController,
    TaskInverseDynamicsController,
    TaskPdGravityController,
    TransposedJacobianController,
)

if TYPE_CHECKING:
    from drake_control.config import ScenarioConfig


@dataclasses.dataclass
class LawSetup:
    """What the controller factories need."""

    config: ScenarioConfig
    family: str
    natural_frequency: float
    model: MultibodyPlant
    task: TaskSpace
    q0: np.ndarray

    def bandwidth(self) -> tuple[float, float]:
        omega = self.config.natural_frequency or self.natural_frequency
        return omega, self.config.damping_ratio

    def optional_kd(self):
        """The configured damping of the P laws 7.23 and 7.27 (off unless given)."""
        return 0.0 if self.config.kd is None else self.config.kd

    def gains(self, defaults, uses_kd: bool = True):
        """Returns the configured gains where given, else `defaults`."""
        kp_default, kd_default = defaults
        size = kp_default.size
        kp = kp_default if self.config.kp is None else as_gain("kp", self.config.kp, size)
        if not uses_kd:
            return kp, None
        kd = kd_default if self.config.kd is None else as_gain("kd", self.config.kd, size)
        return kp, kd


def pd(use_reference_velocity: bool):
    def make(setup: LawSetup):
        kp, kd = setup.gains(joint_gains(setup.model, setup.q0, *setup.bandwidth()))
        return JointPdController(setup.model, kp, kd, use_reference_velocity)

    return make


def pd_gravity(setup: LawSetup):
    kp, kd = setup.gains(joint_gains(setup.model, setup.q0, *setup.bandwidth()))
    return JointPdGravityController(setup.model, kp, kd)


def joint_inverse_dynamics(setup: LawSetup):
    kp, kd = setup.gains(unit_gains(setup.model.num_velocities(), *setup.bandwidth()))
    return JointInverseDynamicsController(setup.model, kp, kd)


def transposed_jacobian(setup: LawSetup):
    kp, _ = setup.gains(
        task_gains(setup.task, setup.q0, *setup.bandwidth(), inertia="task"), uses_kd=False
    )
    return TransposedJacobianController(setup.task, kp, setup.optional_kd())


def _require_square_jacobian(setup: LawSetup, equation: str):
    """The laws with J^-1 take an arm with as many joints as task axes: for a
    redundant one the chapter's J^-1 does not exist (a pseudo-inverse would
    leave its self-motion uncontrolled), so they refuse it."""
    n, m = setup.model.num_velocities(), setup.task.num_axes
    if n != m:
        raise InputError(
            f"{setup.config.controller} ({equation}) needs J^-1, and this robot has n = {n} "
            f"joints for m = {m} task axes; task-transposed-jacobian (7.23), task-pd-gravity "
            f"(7.30) and the joint-space laws take it"
        )


def inverse_jacobian(setup: LawSetup):
    _require_square_jacobian(setup, "7.27")
    kp, _ = setup.gains(joint_gains(setup.model, setup.q0, *setup.bandwidth()), uses_kd=False)
    return InverseJacobianController(setup.task, kp, setup.optional_kd())


def task_pd_gravity(setup: LawSetup):
    kp, kd = setup.gains(task_gains(setup.task, setup.q0, *setup.bandwidth()))
    return TaskPdGravityController(setup.task, kp, kd)


def task_inverse_dynamics(setup: LawSetup):
    _require_square_jacobian(setup, "7.40" if setup.family == "task" else "7.40, 7.46")
    kp, kd = setup.gains(unit_gains(setup.task.num_axes, *setup.bandwidth()))
    return TaskInverseDynamicsController(
        setup.task, kp, kd, use_measured_force=setup.family == "force"
    )
