<?xml version="1.0"?>
<robot name="quadrotor">
  <link name="body">
    <inertial><mass value="1.477"/><inertia ixx="0.01152" iyy="0.01152" izz="0.0218" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><box size="0.18 0.18 0.05"/></geometry><material name="body_m"><color rgba="0.3 0.3 0.3 1"/></material></visual>
    <collision><geometry><box size="0.18 0.18 0.16"/></geometry></collision>
  </link>
  <link name="rotor0">
    <inertial><mass value="0"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><cylinder radius="0.1" length="0.01"/></geometry><material name="rotor0_m"><color rgba="0.9 0.2 0.2 0.6"/></material></visual>
  </link>
  <joint name="rotor0_mount" type="fixed">
    <parent link="body"/><child link="rotor0"/><origin xyz="0.18 0 0.03"/><axis xyz="0 1 0"/>
  </joint>
  <link name="rotor1">
    <inertial><mass value="0"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><cylinder radius="0.1" length="0.01"/></geometry><material name="rotor1_m"><color rgba="0.9 0.2 0.2 0.6"/></material></visual>
  </link>
  <joint name="rotor1_mount" type="fixed">
    <parent link="body"/><child link="rotor1"/><origin xyz="0 0.18 0.03"/><axis xyz="0 1 0"/>
  </joint>
  <link name="rotor2">
    <inertial><mass value="0"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><cylinder radius="0.1" length="0.01"/></geometry><material name="rotor2_m"><color rgba="0.9 0.2 0.2 0.6"/></material></visual>
  </link>
  <joint name="rotor2_mount" type="fixed">
    <parent link="body"/><child link="rotor2"/><origin xyz="-0.18 0 0.03"/><axis xyz="0 1 0"/>
  </joint>
  <link name="rotor3">
    <inertial><mass value="0"/><inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><cylinder radius="0.1" length="0.01"/></geometry><material name="rotor3_m"><color rgba="0.9 0.2 0.2 0.6"/></material></visual>
  </link>
  <joint name="rotor3_mount" type="fixed">
    <parent link="body"/><child link="rotor3"/><origin xyz="0 -0.18 0.03"/><axis xyz="0 1 0"/>
  </joint>
</robot>
