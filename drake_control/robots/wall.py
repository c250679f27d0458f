"""The wall in front of the robot: its configuration and its model in a plant.

A compliant hydroelastic box (models/wall.sdf) whose face the tool presses;
the controllers believe the face is at `WallConfig.distance`, and
`WallConfig.offset` is what they do not know.
"""

import dataclasses
import numbers
import xml.etree.ElementTree as ET

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex

from drake_control.errors import InputError
from drake_control.robots.models import DRAKE_NAMESPACE, make_parser, models_dir

DEFAULT_WALL_DISTANCE = 0.6
"""[m] The wall's nominal face where `WallConfig.distance` is None."""


@dataclasses.dataclass
class WallConfig:
    """The wall in front of the robot: a compliant hydroelastic box.

    Its contact face is the plane x = `distance` + `offset` in world with
    inward normal +x. The controllers believe the face is at `distance`;
    `offset` is the error of that belief (true minus nominal) [m].
    """

    distance: float | None = None
    """Nominal x of the contact face in world [m]; None: 0.6 m
    (`DEFAULT_WALL_DISTANCE`), or for a robot from a file, placed from its
    reach by the scenario builder (`drake_control.robots.setups`)."""

    offset: float = 0.0
    """True minus nominal position of the face [m], unknown to controllers."""

    hydroelastic_modulus: float = 3.0e6
    """Hydroelastic modulus of the wall [Pa] (a sponge ~1e5, glass ~1e8)."""

    dissipation: float = 5.0
    """Hunt-Crossley dissipation [s/m]."""

    friction: float = 0.2
    """Coulomb friction coefficient of the wall's surface (static = dynamic)."""

    def __post_init__(self):
        for name in ("distance", "offset", "hydroelastic_modulus", "dissipation", "friction"):
            value = getattr(self, name)
            if name == "distance" and value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise InputError(f"WallConfig.{name} must be a number, got {value!r}")
            if not np.isfinite(value):
                raise InputError(f"WallConfig.{name} must be finite, got {value}")
        if self.hydroelastic_modulus <= 0:
            raise InputError(
                f"WallConfig.hydroelastic_modulus must be > 0 Pa, got {self.hydroelastic_modulus}"
            )
        for name in ("dissipation", "friction"):
            if getattr(self, name) < 0:
                raise InputError(f"WallConfig.{name} must be >= 0, got {getattr(self, name)}")

    @property
    def nominal_x(self) -> float:
        """The x of the contact face the controllers believe in [m]: `distance`,
        or DEFAULT_WALL_DISTANCE where it is None."""
        return DEFAULT_WALL_DISTANCE if self.distance is None else self.distance

    @property
    def surface_x(self) -> float:
        """True x of the contact face in world [m]."""
        return self.nominal_x + self.offset


def _wall_sdf(wall: WallConfig) -> str:
    """Returns models/wall.sdf with its contact values replaced by `wall`'s."""
    ET.register_namespace("drake", DRAKE_NAMESPACE)
    tree = ET.parse(models_dir() / "wall.sdf")
    values = {
        "hydroelastic_modulus": wall.hydroelastic_modulus,
        "hunt_crossley_dissipation": wall.dissipation,
        "mu_dynamic": wall.friction,
        "mu_static": wall.friction,
    }
    for tag, value in values.items():
        for element in tree.iter(f"{{{DRAKE_NAMESPACE}}}{tag}"):
            element.text = repr(float(value))
    return ET.tostring(tree.getroot(), encoding="unicode")


def add_wall(plant: MultibodyPlant, wall: WallConfig) -> ModelInstanceIndex:
    """Adds the wall of `wall` to `plant`, welded so its face is at x = distance + offset.

    Returns:
        The model instance, named "wall".
    """
    (instance,) = make_parser(plant).AddModelsFromString(_wall_sdf(wall), "sdf")
    plant.WeldFrames(
        plant.world_frame(),
        plant.GetFrameByName("wall", instance),
        RigidTransform([wall.surface_x, 0.0, 0.0]),
    )
    return instance
