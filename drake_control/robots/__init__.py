"""The robots and the scene: the shipped arms and the wall (`models`), a robot
from the user's URDF or SDF file (`robot_file`, with `description_prepass`),
and each robot's start pose and motions (`setups`)."""
