"""Kinematics of the chapter's task space: the pose x = [x y z phi theta psi],
its analytic Jacobian and Jdot q' (`task_space`), the inverse kinematics
(`inverse`), the damped inverses of J (`damped`), poses of many
configurations at once (`batch`) and 3-vector arithmetic on floats (`vector3`)."""

from drake_control.kinematics.task_space import (
    ANGLE_AXES,
    AXES,
    AngleSingularityError,
    TaskKinematics,
    TaskSpace,
    angle_rate_matrix,
    angles_from_rotation,
    check_axes,
    rotation_from_angles,
    wrap_angle,
)

__all__ = [
    "ANGLE_AXES",
    "AXES",
    "AngleSingularityError",
    "TaskKinematics",
    "TaskSpace",
    "angle_rate_matrix",
    "angles_from_rotation",
    "check_axes",
    "rotation_from_angles",
    "wrap_angle",
]
