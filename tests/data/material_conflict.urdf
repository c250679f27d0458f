<?xml version="1.0"?>
<!-- drake_control test model: a top-level material defined twice with
     other colors (line 8 after line 5): which one is meant is not known. -->
<robot name="material_conflict">
  <material name="grey">
    <color rgba="0.5 0.5 0.5 1"/>
  </material>
  <material name="grey">
    <color rgba="0.9 0.1 0.1 1"/>
  </material>
  <link name="base">
    <visual><geometry><box size="0.1 0.1 0.1"/></geometry><material name="grey"/></visual>
    <inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="arm">
    <visual><geometry><sphere radius="0.05"/></geometry><material name="grey"/></visual>
    <inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="base"/>
    <child link="arm"/>
    <axis xyz="0 0 1"/>
    <limit effort="10" lower="-3" upper="3" velocity="1"/>
  </joint>
</robot>
