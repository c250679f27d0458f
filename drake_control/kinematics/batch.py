"""Forward kinematics of a serial chain for many configurations at once, in numpy.

`JointChain` is what `TaskSpace` uses to turn a whole logged run of q into poses
and Jacobians in one pass (post-processing and the IK of `track_ik`); Drake's
own kinematics serve everything evaluated once per step.
"""

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import MultibodyPlant

_ORIGIN = np.zeros(3)


def _compose(R: np.ndarray, p: np.ndarray, X: RigidTransform) -> tuple[np.ndarray, np.ndarray]:
    """Returns the poses (R, p) times X, for R stored column first (3, 3, T) and
    p (3, T): one matrix product each (numpy's stacked 3 x 3 products are slow)."""
    columns = R.reshape(3, -1)
    R_new = (X.rotation().matrix().T @ columns).reshape(R.shape)
    return R_new, p + (X.translation() @ columns).reshape(p.shape)


class JointChain:
    """The pose of a frame as a chain of constant transforms and joint motions
    about or along z: its forward kinematics and spatial Jacobian for many
    configurations at once, in numpy. Revolute, prismatic and weld joints only
    (NotImplementedError for others)."""

    def __init__(self, model: MultibodyPlant, frame):
        child_joint = {}
        for index in model.GetJointIndices():
            joint = model.get_joint(index)
            child_joint[joint.child_body().index()] = joint
        joints, body = [], frame.body()
        while body.index() != model.world_body().index():
            joint = child_joint.get(body.index())
            if joint is None or joint.type_name() not in ("revolute", "prismatic", "weld"):
                raise NotImplementedError(f"no batch kinematics through the joint of {body.name()}")
            joints.append(joint)
            body = joint.parent_body()
        self.num_velocities = model.num_velocities()
        self.steps = []  # (revolute?, position index, velocity index, the transform before it)
        X = RigidTransform()
        for joint in reversed(joints):
            X = X @ joint.frame_on_parent().GetFixedPoseInBodyFrame()
            if joint.type_name() == "weld":
                X = X @ joint.X_FM()
            else:
                revolute = joint.type_name() == "revolute"
                axis = joint.revolute_axis() if revolute else joint.translation_axis()
                S = RigidTransform(RotationMatrix.MakeFromOneVector(axis, 2), _ORIGIN)
                self.steps.append((revolute, joint.position_start(), joint.velocity_start(), X @ S))
                X = S.inverse()
            X = X @ joint.frame_on_child().GetFixedPoseInBodyFrame().inverse()
        self.tail = X @ frame.GetFixedPoseInBodyFrame()

    def evaluate(self, q: np.ndarray, jacobian: bool):
        """Returns R_WE column first (3, 3, T), p_WE (3, T) and, if asked, the
        spatial Jacobian [w; v] of the frame's origin (6, n, T) for the rows of `q`."""
        q = q.T
        T = q.shape[1]
        R, p = np.repeat(np.eye(3)[:, :, None], T, axis=2), np.zeros((3, T))
        axes = []
        for revolute, i, j, X in self.steps:
            R, p = _compose(R, p, X)
            if revolute:
                c, s = np.cos(q[i]), np.sin(q[i])
                R = np.stack((c * R[0] + s * R[1], c * R[1] - s * R[0], R[2]))
            else:
                p = p + q[i] * R[2]
            axes.append((revolute, j, R[2], p))
        R, p = _compose(R, p, self.tail)
        if not jacobian:
            return R, p, None
        J = np.zeros((6, self.num_velocities, T))
        for revolute, j, axis, origin in axes:
            if revolute:
                J[:3, j] = axis
                J[3:, j] = np.cross(axis, p - origin, axis=0)
            else:
                J[3:, j] = axis
        return R, p, J
