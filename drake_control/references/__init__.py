"""The references the laws follow: joint trajectories, task paths (hold, point to
point, circle, sequence) and their Drake sources, the force ramp (`trajectories`)."""

from drake_control.references.trajectories import (
    KNOT_SPACING,
    Circle,
    Hold,
    PointToPoint,
    ReferenceOutputs,
    Sequence,
    TaskPath,
    TaskTrajectorySource,
    force_ramp,
    joint_trajectory,
    minimum_jerk,
    task_reference_source,
)

__all__ = [
    "KNOT_SPACING",
    "Circle",
    "Hold",
    "PointToPoint",
    "ReferenceOutputs",
    "Sequence",
    "TaskPath",
    "TaskTrajectorySource",
    "force_ramp",
    "joint_trajectory",
    "minimum_jerk",
    "task_reference_source",
]
