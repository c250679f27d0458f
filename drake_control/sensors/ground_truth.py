"""Ground truth for logging: the contact force on the wall, never read by a controller.

`WallForce` (what the scenarios log) balances the reaction of the joint
that holds the wall (its weld, or its track); `ContactForceMonitor` sums
Drake's ``ContactResults``; the tests check that the two agree.
Controllers only see `WristForceSensor`.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import ContactResults, MultibodyPlant
from pydrake.multibody.tree import PrismaticJoint
from pydrake.systems.framework import BasicVector, Context, Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import AffineSystem, Multiplexer

from drake_control._systems import weak_callback
from drake_control.sensors.weld_reaction import WeldReaction


class ContactForceMonitor(LeafSystem):
    """Ground truth for logging: the total contact force on the wall, world frame [N].

    Sums the hydroelastic (and point-contact fallback) forces of
    ``ContactResults`` that act on the model instance "wall": the check of
    `WallForce`, which the scenarios log (the same to 1e-9 N, tested, and
    without a walk over the contact surfaces every step). For logging only:
    controllers use `WristForceSensor`.

    .. pydrake_system::

        name: ContactForceMonitor
        input_ports:
        - contact_results
        output_ports:
        - force_on_wall
    """

    def __init__(self, plant: MultibodyPlant):
        super().__init__()
        wall = plant.GetModelInstanceByName("wall")
        wall_bodies = plant.GetBodyIndices(wall)
        self._wall_body_indices = {int(b) for b in wall_bodies}
        # The ids' values: the GeometryId objects of the list would keep the plant alive.
        self._wall_geometries = {
            g.get_value()
            for b in wall_bodies
            for g in plant.GetCollisionGeometriesForBody(plant.get_body(b))
        }
        self._input = self.DeclareAbstractInputPort(
            "contact_results", plant.get_contact_results_output_port().Allocate()
        )
        self._output = self.DeclareVectorOutputPort(
            "force_on_wall",
            3,
            weak_callback(self._CalcForce),
            prerequisites_of_calc={self.all_input_ports_ticket()},
        )

    def get_input_port(self):
        return self._input

    def get_output_port(self):
        return self._output

    def _CalcForce(self, context: Context, output: BasicVector):
        results: ContactResults = self._input.Eval(context)
        total = np.zeros(3)
        for i in range(results.num_hydroelastic_contacts()):
            info = results.hydroelastic_contact_info(i)
            surface = info.contact_surface()
            force_on_A = info.F_Ac_W().translational()  # A: the body of geometry M
            if surface.id_M().get_value() in self._wall_geometries:
                total += force_on_A
            elif surface.id_N().get_value() in self._wall_geometries:
                total -= force_on_A
        for i in range(results.num_point_pair_contacts()):
            info = results.point_pair_contact_info(i)
            force_on_B = info.contact_force()
            if int(info.bodyB_index()) in self._wall_body_indices:
                total += force_on_B
            elif int(info.bodyA_index()) in self._wall_body_indices:
                total -= force_on_B
        output.SetFromVector(total)


def wall_joint(plant: MultibodyPlant):
    """The joint that holds the wall's body (model instance "wall") to the
    world: its weld, or its track ("wall_motion", a prismatic joint)."""
    wall = plant.GetModelInstanceByName("wall")
    (body,) = [plant.get_body(b) for b in plant.GetBodyIndices(wall)]
    return next(
        plant.get_joint(j)
        for j in plant.GetJointIndices(wall)
        if plant.get_joint(j).child_body().index() == body.index()
    )


class WallForce(Diagram):
    """Ground truth for logging: the total contact force on the wall, world frame [N].

    The wall's body (mass m) is held by one joint, its weld or its track (a
    prismatic joint along the unit n). The contact force f, the joint's
    reaction F_J (the plant's reaction-force output: on a track, the
    mount's actuation along n included) and the weight balance the body's
    acceleration: f = m s'' n - F_J - m g, with s'' = 0 for a weld (no walk
    over ``ContactResults``; `ContactForceMonitor` computes the same from
    them, and the tests check the two agree to 1e-9 N). For logging only:
    controllers use `WristForceSensor`.

    .. pydrake_system::

        name: WallForce
        input_ports:
        - reaction_forces (weld_reading with weld_reading=True)
        - wall_acceleration (on a track)
        output_ports:
        - force_on_wall

    Args:
        plant: the plant with the wall (finalized).
        weld_reading: take the wall joint's reading ([torque; force] in its
            child frame, 6) on an input ``weld_reading`` instead of
            ``reaction_forces``, from a `WeldReaction` that the wrist sensor
            shares (one read per step).
    """

    def __init__(self, plant: MultibodyPlant, weld_reading: bool = False):
        super().__init__()
        joint = wall_joint(plant)
        context = plant.CreateDefaultContext()
        # A track translates the body: its child frame keeps its orientation.
        R_WJc = joint.frame_on_child().CalcRotationMatrixInWorld(context).matrix()
        mass = joint.child_body().default_mass()
        weight_W = mass * plant.gravity_field().gravity_vector()
        self.on_track = isinstance(joint, PrismaticJoint)
        builder = DiagramBuilder()
        # force_on_wall = -R_WJc [0 I] [torque; force]_Jc + m s'' n - m g.
        D = -R_WJc @ np.hstack([np.zeros((3, 3)), np.eye(3)])
        if self.on_track:
            R_WJp = joint.frame_on_parent().CalcRotationMatrixInWorld(context).matrix()
            axis_W = R_WJp @ joint.translation_axis()
            D = np.hstack([D, mass * axis_W[:, None]])
        inputs = D.shape[1]
        balance = builder.AddNamedSystem(
            "balance",
            AffineSystem(
                np.zeros((0, 0)), np.zeros((0, inputs)), [], np.zeros((3, 0)), D, -weight_W
            ),
        )
        reading = balance.get_input_port()
        if self.on_track:
            both = builder.AddNamedSystem("reading_and_acceleration", Multiplexer([6, 1]))
            builder.Connect(both.get_output_port(), balance.get_input_port())
            reading = both.get_input_port(0)
        if weld_reading:
            builder.ExportInput(reading, "weld_reading")
        else:
            reaction = builder.AddNamedSystem("weld", WeldReaction(plant, joint))
            builder.Connect(reaction.get_output_port(), reading)
            builder.ExportInput(reaction.get_input_port(), "reaction_forces")
        if self.on_track:  # the second input
            builder.ExportInput(both.get_input_port(1), "wall_acceleration")
        builder.ExportOutput(balance.get_output_port(), "force_on_wall")
        builder.BuildInto(self)

    def get_input_port(self):
        """The first input: ``reaction_forces`` or ``weld_reading``."""
        return super().get_input_port(0)

    def get_input_port_wall_acceleration(self):
        """s'' [m/s^2] of the track (the plant's generalized acceleration of the wall)."""
        return self.GetInputPort("wall_acceleration")

    def get_output_port(self):
        return self.GetOutputPort("force_on_wall")
