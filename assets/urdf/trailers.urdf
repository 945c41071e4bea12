<?xml version="1.0"?>
<robot name="trailers">
  <link name="chassis">
    <inertial><origin xyz="0.25 0 0.02"/><mass value="3.5"/><inertia ixx="0.0123958" iyy="0.105729" izz="0.116667" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0.25 0 0.02"/><geometry><box size="0.6 0.2 0.05"/></geometry><material name="chassis_m"><color rgba="0.2 0.4 0.8 1"/></material></visual>
    <collision><origin xyz="0.25 0 0.02"/><geometry><box size="0.6 0.2 0.05"/></geometry></collision>
  </link>
  <link name="rear_left_wheel">
    <inertial><mass value="0.1"/><inertia ixx="7.58333e-05" iyy="0.000125" izz="7.58333e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry><material name="rear_left_wheel_m"><color rgba="0.1 0.1 0.1 1"/></material></visual>
    <collision><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry></collision>
  </link>
  <joint name="rear_left_drive" type="continuous">
    <parent link="chassis"/><child link="rear_left_wheel"/><origin xyz="0 0.12 0"/><axis xyz="0 1 0"/>
  </joint>
  <link name="front_left_knuckle">
    <inertial><origin xyz="0 0 0"/><mass value="0.05"/><inertia ixx="3.33333e-06" iyy="3.33333e-06" izz="3.33333e-06" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.02 0.02 0.02"/></geometry><material name="front_left_knuckle_m"><color rgba="0.2 0.4 0.8 1"/></material></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.02 0.02 0.02"/></geometry></collision>
  </link>
  <joint name="front_left_steer" type="revolute">
    <parent link="chassis"/><child link="front_left_knuckle"/><origin xyz="0.5 0.12 0"/><axis xyz="0 0 1"/><limit lower="-1.4" upper="1.4" effort="20" velocity="10"/>
  </joint>
  <link name="front_left_wheel">
    <inertial><mass value="0.1"/><inertia ixx="7.58333e-05" iyy="0.000125" izz="7.58333e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry><material name="front_left_wheel_m"><color rgba="0.1 0.1 0.1 1"/></material></visual>
    <collision><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry></collision>
  </link>
  <joint name="front_left_roll" type="continuous">
    <parent link="front_left_knuckle"/><child link="front_left_wheel"/><origin xyz="0 0 0"/><axis xyz="0 1 0"/>
  </joint>
  <link name="rear_right_wheel">
    <inertial><mass value="0.1"/><inertia ixx="7.58333e-05" iyy="0.000125" izz="7.58333e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry><material name="rear_right_wheel_m"><color rgba="0.1 0.1 0.1 1"/></material></visual>
    <collision><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry></collision>
  </link>
  <joint name="rear_right_drive" type="continuous">
    <parent link="chassis"/><child link="rear_right_wheel"/><origin xyz="0 -0.12 0"/><axis xyz="0 1 0"/>
  </joint>
  <link name="front_right_knuckle">
    <inertial><origin xyz="0 0 0"/><mass value="0.05"/><inertia ixx="3.33333e-06" iyy="3.33333e-06" izz="3.33333e-06" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><box size="0.02 0.02 0.02"/></geometry><material name="front_right_knuckle_m"><color rgba="0.2 0.4 0.8 1"/></material></visual>
    <collision><origin xyz="0 0 0"/><geometry><box size="0.02 0.02 0.02"/></geometry></collision>
  </link>
  <joint name="front_right_steer" type="revolute">
    <parent link="chassis"/><child link="front_right_knuckle"/><origin xyz="0.5 -0.12 0"/><axis xyz="0 0 1"/><limit lower="-1.4" upper="1.4" effort="20" velocity="10"/>
  </joint>
  <link name="front_right_wheel">
    <inertial><mass value="0.1"/><inertia ixx="7.58333e-05" iyy="0.000125" izz="7.58333e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry><material name="front_right_wheel_m"><color rgba="0.1 0.1 0.1 1"/></material></visual>
    <collision><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry></collision>
  </link>
  <joint name="front_right_roll" type="continuous">
    <parent link="front_right_knuckle"/><child link="front_right_wheel"/><origin xyz="0 0 0"/><axis xyz="0 1 0"/>
  </joint>
  <link name="trailer1">
    <inertial><origin xyz="-0.5 0 0.02"/><mass value="1.0"/><inertia ixx="0.00226667" iyy="0.0834667" izz="0.0854667" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="-0.5 0 0.02"/><geometry><box size="1 0.16 0.04"/></geometry><material name="trailer1_m"><color rgba="0.8 0.5 0.2 1"/></material></visual>
    <collision><origin xyz="-0.5 0 0.02"/><geometry><box size="1 0.16 0.04"/></geometry></collision>
  </link>
  <link name="hitch1_yoke">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="hitch1" type="continuous">
    <parent link="chassis"/><child link="hitch1_yoke"/><origin xyz="0 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="hitch1_pitch" type="continuous">
    <parent link="hitch1_yoke"/><child link="trailer1"/><origin xyz="0 0 0"/><axis xyz="0 1 0"/>
  </joint>
  <link name="trailer1_left_wheel">
    <inertial><mass value="0.1"/><inertia ixx="7.58333e-05" iyy="0.000125" izz="7.58333e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry><material name="trailer1_left_wheel_m"><color rgba="0.1 0.1 0.1 1"/></material></visual>
    <collision><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry></collision>
  </link>
  <joint name="trailer1_left_roll" type="continuous">
    <parent link="trailer1"/><child link="trailer1_left_wheel"/><origin xyz="-1 0.12 0"/><axis xyz="0 1 0"/>
  </joint>
  <link name="trailer1_right_wheel">
    <inertial><mass value="0.1"/><inertia ixx="7.58333e-05" iyy="0.000125" izz="7.58333e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry><material name="trailer1_right_wheel_m"><color rgba="0.1 0.1 0.1 1"/></material></visual>
    <collision><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry></collision>
  </link>
  <joint name="trailer1_right_roll" type="continuous">
    <parent link="trailer1"/><child link="trailer1_right_wheel"/><origin xyz="-1 -0.12 0"/><axis xyz="0 1 0"/>
  </joint>
  <link name="trailer2">
    <inertial><origin xyz="-0.5 0 0.02"/><mass value="1.0"/><inertia ixx="0.00226667" iyy="0.0834667" izz="0.0854667" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin xyz="-0.5 0 0.02"/><geometry><box size="1 0.16 0.04"/></geometry><material name="trailer2_m"><color rgba="0.8 0.5 0.2 1"/></material></visual>
    <collision><origin xyz="-0.5 0 0.02"/><geometry><box size="1 0.16 0.04"/></geometry></collision>
  </link>
  <link name="hitch2_yoke">
    <inertial><mass value="0.01"/><inertia ixx="1e-06" iyy="1e-06" izz="1e-06" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="hitch2" type="continuous">
    <parent link="trailer1"/><child link="hitch2_yoke"/><origin xyz="-1 0 0"/><axis xyz="0 0 1"/>
  </joint>
  <joint name="hitch2_pitch" type="continuous">
    <parent link="hitch2_yoke"/><child link="trailer2"/><origin xyz="0 0 0"/><axis xyz="0 1 0"/>
  </joint>
  <link name="trailer2_left_wheel">
    <inertial><mass value="0.1"/><inertia ixx="7.58333e-05" iyy="0.000125" izz="7.58333e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry><material name="trailer2_left_wheel_m"><color rgba="0.1 0.1 0.1 1"/></material></visual>
    <collision><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry></collision>
  </link>
  <joint name="trailer2_left_roll" type="continuous">
    <parent link="trailer2"/><child link="trailer2_left_wheel"/><origin xyz="-1 0.12 0"/><axis xyz="0 1 0"/>
  </joint>
  <link name="trailer2_right_wheel">
    <inertial><mass value="0.1"/><inertia ixx="7.58333e-05" iyy="0.000125" izz="7.58333e-05" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry><material name="trailer2_right_wheel_m"><color rgba="0.1 0.1 0.1 1"/></material></visual>
    <collision><origin rpy="1.5708 0 0"/><geometry><cylinder radius="0.05" length="0.04"/></geometry></collision>
  </link>
  <joint name="trailer2_right_roll" type="continuous">
    <parent link="trailer2"/><child link="trailer2_right_wheel"/><origin xyz="-1 -0.12 0"/><axis xyz="0 1 0"/>
  </joint>
</robot>
