<?xml version="1.0"?>
<package format="2">
  <name>drake_control</name>
  <version>0.1.0</version>
  <description>Robot and scene models of drake_control: a UR5-class 6-DOF arm, the
    chapter's two-segment planar arm, and a compliant wall.</description>
  <maintainer email="drake-control@example.com">drake_control</maintainer>
  <license>BSD-3-Clause</license>
</package>
