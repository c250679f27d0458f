<?xml version="1.0"?>
<!-- drake_control test model: a mesh in a package that is nowhere. -->
<robot name="lost">
  <link name="base"><visual><geometry><mesh filename="package://nowhere_pkg/base.obj"/></geometry></visual>
    <inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
</robot>
