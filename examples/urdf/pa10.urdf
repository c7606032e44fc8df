<?xml version="1.0"?>
<!-- Mitsubishi PA10 (7 revolute joints) written from ndso's DH table (src/ndso/data/pa10.yaml, standard DH:
     A_i = Rot_z(q_i) Trans_z(d_i) Trans_x(a_i) Rot_x(alpha_i)). Joint i's origin is the previous row's
     Trans_z(d) Rot_x(alpha) (a = 0, offsets 0 on the PA10); the tool frame is the last row's. The shoulder
     stands on the 0.315 m pedestal of ndso's dual-arm layout. Limits: Table 1 of Zhang, Zhou and Fan,
     Frontiers in Neurorobotics 12:73 (2018), left arm (angles [rad]) and 1.5 rad/s; not the real PA10's.
     Kinematics only (no geometry or inertia). Part of ndso (BSD-3-Clause). -->
<robot name="pa10">
  <link name="world"/>
  <link name="base"/>
  <link name="link1"/>
  <link name="link2"/>
  <link name="link3"/>
  <link name="link4"/>
  <link name="link5"/>
  <link name="link6"/>
  <link name="link7"/>
  <link name="tool"/>
  <joint name="pedestal" type="fixed"><parent link="world"/><child link="base"/><origin xyz="0 0 0.315" rpy="0 0 0"/></joint>
  <joint name="S1" type="revolute">
    <parent link="base"/><child link="link1"/>
    <origin xyz="0 0 0.0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="1.5" effort="100"/>
  </joint>
  <joint name="S2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" velocity="1.5" effort="100"/>
  </joint>
  <joint name="S3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="1.5" effort="100"/>
  </joint>
  <joint name="E1" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0 0 0.45" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="1" upper="3" velocity="1.5" effort="100"/>
  </joint>
  <joint name="E2" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="1.5" effort="100"/>
  </joint>
  <joint name="W1" type="revolute">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0 0 0.5" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2" upper="0" velocity="1.5" effort="100"/>
  </joint>
  <joint name="W2" type="revolute">
    <parent link="link6"/><child link="link7"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="1.5" effort="100"/>
  </joint>
  <joint name="tool" type="fixed"><parent link="link7"/><child link="tool"/><origin xyz="0 0 0.08" rpy="0 0 0"/></joint>
</robot>
