<?xml version="1.0"?>
<!-- drake_control test model: comments and collision geometry before the
     line Drake refuses, the mimic of a joint that does not exist (line 31). -->
<robot name="shifted_error">
  <link name="base">
    <collision>
      <geometry>
        <box size="0.1 0.1 0.1"/>
      </geometry>
    </collision>
    <inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <!--
    A comment of
    four lines.
  -->
  <link name="arm">
    <collision>
      <geometry>
        <sphere radius="0.05"/>
      </geometry>
    </collision>
    <inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="base"/>
    <child link="arm"/>
    <axis xyz="0 0 1"/>
    <limit effort="10" lower="-3" upper="3" velocity="1"/>
    <!-- It follows a joint the file does not have: -->
    <mimic joint="no_such_joint" multiplier="1"/>
  </joint>
</robot>
