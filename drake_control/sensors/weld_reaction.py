"""Reading the reaction forces of a plant's joints (the welds a sensor or the
ground truth measures), one read per step for every reader."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from drake_control._systems import weak_callback


class WeldReaction(LeafSystem):
    """The reaction forces of joints of a plant, [torque; force] of each in its child frame Jc.

    One read of the plant's reaction forces serves every joint given: the
    wrist sensor's weld and the wall's weld (the ground truth) share one in
    the force scenarios. Each read converts all of the plant's reaction
    forces to Python, the largest fixed cost of a sensor in the loop.

    .. pydrake_system::

        name: WeldReaction
        input_ports:
        - reaction_forces
        output_ports:
        - reading

    Args:
        plant: the plant (finalized).
        joints: a joint of `plant`, or a sequence of them; `reading` stacks
            their [torque; force] in that order (6 each).
    """

    def __init__(self, plant: MultibodyPlant, joints):
        super().__init__()
        joints = list(joints) if isinstance(joints, (list, tuple)) else [joints]
        # The port is indexed by the joint's ordinal, its rank among the
        # plant's joints: the index where no joint was removed (a locked one).
        ordinals = [int(j) for j in plant.GetJointIndices()]
        self._indices = [ordinals.index(int(joint.index())) for joint in joints]
        self._input = self.DeclareAbstractInputPort(
            "reaction_forces", plant.get_reaction_forces_output_port().Allocate()
        )
        self._output = self.DeclareVectorOutputPort(
            "reading",
            6 * len(joints),
            weak_callback(self._CalcReading),
            prerequisites_of_calc={self.input_port_ticket(self._input.get_index())},
        )

    def get_input_port(self):
        return self._input

    def get_output_port(self):
        return self._output

    def _CalcReading(self, context: Context, output: BasicVector):
        forces = self._input.Eval(context)
        if len(self._indices) == 1:
            output.SetFromVector(forces[self._indices[0]].get_coeffs())
        else:
            output.SetFromVector(np.concatenate([forces[i].get_coeffs() for i in self._indices]))
