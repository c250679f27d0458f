<?xml version="1.0"?>
<!-- drake_control test model: Drake's own extensions (drake: names) without
     the xmlns:drake declaration, which Drake reads and other XML tools refuse. -->
<robot name="drake_extensions">
  <link name="base">
    <inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="arm">
    <inertial><origin xyz="0.2 0 0"/><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="flange"/>
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="arm"/>
    <axis xyz="0 0 1"/>
    <limit effort="10" lower="-3" upper="3" velocity="1" drake:acceleration="4"/>
  </joint>
  <joint name="tool_mount" type="fixed">
    <parent link="arm"/>
    <child link="flange"/>
    <origin xyz="0.4 0 0"/>
  </joint>
  <transmission name="shoulder_transmission">
    <type>SimpleTransmission</type>
    <joint name="shoulder"/>
    <actuator name="shoulder_motor">
      <drake:rotor_inertia value="0.25"/>
      <drake:gear_ratio value="3"/>
    </actuator>
  </transmission>
</robot>
