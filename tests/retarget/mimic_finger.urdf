<?xml version="1.0"?>
<!-- A tiny test robot: a prismatic slide, an unaligned revolute joint, and a finger whose distal
     joint mimics the proximal one (multiplier 0.7, offset 0.1). Hand-written for the kinematics tests. -->
<robot name="mimic_finger">
  <link name="base"/>
  <link name="slider"/>
  <link name="palm"/>
  <link name="proximal"/>
  <link name="distal"/>
  <link name="tip"/>
  <joint name="slide" type="prismatic">
    <parent link="base"/><child link="slider"/>
    <origin xyz="0.1 0 0.05" rpy="0.1 0.2 0.3"/>
    <axis xyz="0.6 0 0.8"/>
    <limit lower="-0.2" upper="0.2" effort="1" velocity="1"/>
  </joint>
  <joint name="twist" type="revolute">
    <parent link="slider"/><child link="palm"/>
    <origin xyz="0 0.02 0.1" rpy="0 0 0"/>
    <axis xyz="0.48 0.6 0.64"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="proximal_joint" type="revolute">
    <parent link="palm"/><child link="proximal"/>
    <origin xyz="0 0 0.08" rpy="0 0.3 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0" upper="1.5" effort="1" velocity="1"/>
  </joint>
  <joint name="distal_joint" type="revolute">
    <parent link="proximal"/><child link="distal"/>
    <origin xyz="0 0 0.04" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0" upper="1.5" effort="1" velocity="1"/>
    <mimic joint="proximal_joint" multiplier="0.7" offset="0.1"/>
  </joint>
  <joint name="tip_joint" type="fixed">
    <parent link="distal"/><child link="tip"/>
    <origin xyz="0.005 0 0.03" rpy="0.5 0 0"/>
  </joint>
</robot>
