<?xml version="1.0"?>
<!-- drake_control test model: comments and collision geometry before the
     lines Drake warns of, so that the text Drake parses (without them)
     has its lines elsewhere than this file.

     The warning: the safety_controller of the joint 'elbow', line 36. -->
<robot name="shifted_lines">
  <!-- A comment of one line. -->
  <link name="base">
    <collision>
      <geometry>
        <box size="0.1 0.1 0.1"/>
      </geometry>
    </collision>
    <inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="arm">
    <collision>
      <geometry>
        <cylinder radius="0.05" length="0.4"/>
      </geometry>
    </collision>
    <collision>
      <geometry>
        <sphere radius="0.05"/>
      </geometry>
    </collision>
    <inertial><origin xyz="0.2 0 0"/><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="base"/>
    <child link="arm"/>
    <axis xyz="0 0 1"/>
    <!-- The limit, then what Drake does not support: -->
    <limit effort="10" lower="-3" upper="3" velocity="1"/>
    <safety_controller k_velocity="10"/>
  </joint>
</robot>
