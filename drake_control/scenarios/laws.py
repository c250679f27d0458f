"""The chapter's laws as the scenarios make them: default gains from the robot's inertia.

Each factory takes a `LawSetup` (the resolved config, the controller's model
and task space, the start and home configurations) and returns the
controller system; the registry `drake_control.scenarios.registry.SCENARIOS`
names the factory of each scenario.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from drake_control._systems import as_gain
from drake_control.controllers.base import implicit_damping_share
from drake_control.controllers.gains import joint_gains, task_gains, unit_gains
from drake_control.controllers.joint import (
    JointInverseDynamicsController,
    JointPdController,
    JointPdGravityController,
)
from drake_control.controllers.task import (
    InverseJacobianController,
    TaskInverseDynamicsController,
    TaskPdGravityController,
    TransposedJacobianController,
)
from drake_control.kinematics.task_space import TaskSpace

if TYPE_CHECKING:
    from drake_control.scenarios.config import ScenarioConfig


IMPLICIT_DAMPING_SHARE = 0.01
"""Where the discrete plant's implicit joint damping slows some joint's
response by more than this share, the inverse-dynamics laws make up for it
by default (`GainsConfig.compensate_implicit_damping`)."""


POSTURE_SPEED = 0.5
"""The null-space posture's natural frequency over the task's: slower than
the task, so that it never competes with it (and its poles stand apart)."""


@dataclasses.dataclass
class LawSetup:
    """What the controller factories need."""

    config: ScenarioConfig
    """The resolved config (its gains' natural frequency is set)."""
    model: MultibodyPlant
    task: TaskSpace
    q0: np.ndarray
    """The start configuration."""
    home_q: np.ndarray
    """The home configuration (the IK of the home pose)."""
    measured_force: bool = False
    """Whether a force loop feeds the law the measured force (7.46)."""

    def bandwidth(self) -> tuple[float, float]:
        gains = self.config.gains
        return gains.natural_frequency, gains.damping_ratio

    def posture_target(self) -> np.ndarray:
        """The null-space posture q_0 of a redundant arm: the configured target,
        else the home configuration."""
        target = self.config.posture.target
        return np.asarray(target, float) if target else self.home_q

    def implicit_damping_step(self) -> float:
        """The plant step T [s] whose implicit joint damping the inverse-dynamics
        laws make up for (0: none): the configured choice, else where the share
        exceeds IMPLICIT_DAMPING_SHARE at the start."""
        step = self.config.time_step
        compensate = self.config.gains.compensate_implicit_damping
        if compensate is None:
            compensate = implicit_damping_share(self.model, self.q0, step) > IMPLICIT_DAMPING_SHARE
        return step if compensate else 0.0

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
    return JointInverseDynamicsController(
        setup.model, kp, kd, implicit_damping_step=setup.implicit_damping_step()
    )


def transposed_jacobian(setup: LawSetup):
    kp, _ = setup.gains(
        task_gains(setup.task, setup.q0, *setup.bandwidth(), inertia="task"), uses_kd=False
    )
    return TransposedJacobianController(setup.task, kp, setup.optional_kd())


def inverse_jacobian(setup: LawSetup):
    kp, _ = setup.gains(joint_gains(setup.model, setup.q0, *setup.bandwidth()), uses_kd=False)
    return InverseJacobianController(
        setup.task, kp, setup.optional_kd(), posture_target=setup.posture_target()
    )


def task_pd_gravity(setup: LawSetup):
    kp, kd = setup.gains(task_gains(setup.task, setup.q0, *setup.bandwidth()))
    return TaskPdGravityController(setup.task, kp, kd)


def task_inverse_dynamics(setup: LawSetup):
    kp, kd = setup.gains(unit_gains(setup.task.num_axes, *setup.bandwidth()))
    posture = setup.config.posture
    omega, zeta = setup.bandwidth()
    posture_kp, posture_kd = unit_gains(setup.model.num_velocities(), omega * POSTURE_SPEED, zeta)
    return TaskInverseDynamicsController(
        setup.task,
        kp,
        kd,
        use_measured_force=setup.measured_force,
        posture_target=setup.posture_target(),
        posture_kp=posture_kp if posture.kp is None else posture.kp,
        posture_kd=posture_kd if posture.kd is None else posture.kd,
        implicit_damping_step=setup.implicit_damping_step(),
    )
