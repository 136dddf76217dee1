<?xml version="1.0"?>
<!-- WidowX 250 6-DOF ("wx250s"): joint tree, joint origins, axes and limits of the Interbotix
     description (interbotix_xsarm_descriptions, wx250s.urdf.xacro). Link geometry is a light
     approximation with primitive shapes (boxes and cylinders) so that the PyBullet TinyRenderer
     stays fast; the kinematics are exact. Masses follow the published link masses, rounded. -->
<robot name="wx250s">
  <material name="black"><color rgba="0.12 0.12 0.12 1"/></material>
  <material name="grey"><color rgba="0.45 0.45 0.48 1"/></material>
  <material name="pad"><color rgba="0.8 0.8 0.82 1"/></material>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.54"/>
      <inertia ixx="7.778e-04" ixy="0" ixz="0" iyy="7.778e-04" iyz="0" izz="1.089e-03"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.036" rpy="0 0 0"/>
      <geometry><box size="0.11 0.11 0.072"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.036" rpy="0 0 0"/>
      <geometry><box size="0.11 0.11 0.072"/></geometry>
    </collision>
  </link>
  <joint name="waist" type="revolute">
    <parent link="base_link"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.072" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592654" upper="3.141592654" effort="10" velocity="3.14159"/>
  </joint>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="0.48"/>
      <inertia ixx="2.682e-04" ixy="0" ixz="0" iyy="2.682e-04" iyz="0" izz="4.147e-04"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.0195" rpy="0 0 0"/>
      <geometry><cylinder radius="0.036" length="0.039"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.0195" rpy="0 0 0"/>
      <geometry><cylinder radius="0.036" length="0.039"/></geometry>
    </collision>
  </link>
  <joint name="shoulder" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0.03865" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.884955592" upper="1.989675347" effort="20" velocity="3.14159"/>
  </joint>
  <link name="upper_arm_link">
    <inertial>
      <origin xyz="0.02 0 0.13" rpy="0 0 0"/>
      <mass value="0.43"/>
      <inertia ixx="2.386e-03" ixy="0" ixz="0" iyy="2.372e-03" iyz="0" izz="1.012e-04"/>
    </inertial>
    <visual>
      <origin xyz="0.024875 0 0.125" rpy="0 0.196434 0"/>
      <geometry><box size="0.035 0.04 0.254902"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0.024875 0 0.125" rpy="0 0.196434 0"/>
      <geometry><box size="0.035 0.04 0.254902"/></geometry>
    </collision>
  </link>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="upper_forearm_link"/>
    <origin xyz="0.04975 0 0.25" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.146754980" upper="1.605702912" effort="15" velocity="3.14159"/>
  </joint>
  <link name="upper_forearm_link">
    <inertial>
      <origin xyz="0.09 0 0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="6.125e-05" ixy="0" ixz="0" iyy="7.962e-04" iyz="0" izz="7.962e-04"/>
    </inertial>
    <visual>
      <origin xyz="0.0875 0 0" rpy="0 0 0"/>
      <geometry><box size="0.175 0.035 0.035"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0.0875 0 0" rpy="0 0 0"/>
      <geometry><box size="0.175 0.035 0.035"/></geometry>
    </collision>
  </link>
  <joint name="forearm_roll" type="revolute">
    <parent link="upper_forearm_link"/>
    <child link="lower_forearm_link"/>
    <origin xyz="0.175 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.141592654" upper="3.141592654" effort="2" velocity="3.14159"/>
  </joint>
  <link name="lower_forearm_link">
    <inertial>
      <origin xyz="0.04 0 0" rpy="0 0 0"/>
      <mass value="0.17"/>
      <inertia ixx="2.901e-05" ixy="0" ixz="0" iyy="9.419e-05" iyz="0" izz="9.419e-05"/>
    </inertial>
    <visual>
      <origin xyz="0.0375 0 0" rpy="0 0 0"/>
      <geometry><box size="0.075 0.032 0.032"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0.0375 0 0" rpy="0 0 0"/>
      <geometry><box size="0.075 0.032 0.032"/></geometry>
    </collision>
  </link>
  <joint name="wrist_angle" type="revolute">
    <parent link="lower_forearm_link"/>
    <child link="wrist_link"/>
    <origin xyz="0.075 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.745329252" upper="2.146754980" effort="5" velocity="3.14159"/>
  </joint>
  <link name="wrist_link">
    <inertial>
      <origin xyz="0.04 0 0" rpy="0 0 0"/>
      <mass value="0.085"/>
      <inertia ixx="1.275e-05" ixy="0" ixz="0" iyy="3.630e-05" iyz="0" izz="3.630e-05"/>
    </inertial>
    <visual>
      <origin xyz="0.0325 0 0" rpy="0 0 0"/>
      <geometry><box size="0.065 0.03 0.03"/></geometry>
      <material name="grey"/>
    </visual>
    <collision>
      <origin xyz="0.0325 0 0" rpy="0 0 0"/>
      <geometry><box size="0.065 0.03 0.03"/></geometry>
    </collision>
  </link>
  <joint name="wrist_rotate" type="revolute">
    <parent link="wrist_link"/>
    <child link="gripper_link"/>
    <origin xyz="0.065 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.141592654" upper="3.141592654" effort="1" velocity="3.14159"/>
  </joint>
  <link name="gripper_link">
    <inertial>
      <origin xyz="0.02 0 0" rpy="0 0 0"/>
      <mass value="0.098"/>
      <inertia ixx="2.389e-05" ixy="0" ixz="0" iyy="2.245e-05" iyz="0" izz="3.164e-05"/>
    </inertial>
    <visual>
      <origin xyz="0.0215 0 0" rpy="0 0 0"/>
      <geometry><box size="0.043 0.045 0.03"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0.0215 0 0" rpy="0 0 0"/>
      <geometry><box size="0.043 0.045 0.03"/></geometry>
    </collision>
  </link>
  <joint name="ee_arm" type="fixed">
    <parent link="gripper_link"/>
    <child link="ee_arm_link"/>
    <origin xyz="0.043 0 0" rpy="0 0 0"/>
  </joint>
  <link name="ee_arm_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1.667e-10" ixy="0" ixz="0" iyy="1.667e-10" iyz="0" izz="1.667e-10"/>
    </inertial>
  </link>
  <joint name="gripper" type="continuous">
    <parent link="ee_arm_link"/>
    <child link="gripper_prop_link"/>
    <origin xyz="0.0055 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0.000000000" upper="0.000000000" effort="1" velocity="3.14159"/>
  </joint>
  <link name="gripper_prop_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.004"/>
      <inertia ixx="1.387e-07" ixy="0" ixz="0" iyy="1.387e-07" iyz="0" izz="2.667e-07"/>
    </inertial>
  </link>
  <joint name="gripper_bar" type="fixed">
    <parent link="ee_arm_link"/>
    <child link="gripper_bar_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="gripper_bar_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.034"/>
      <inertia ixx="2.408e-05" ixy="0" ixz="0" iyy="2.267e-06" iyz="0" izz="2.408e-05"/>
    </inertial>
    <visual>
      <origin xyz="0.01 0 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.09 0.02"/></geometry>
      <material name="black"/>
    </visual>
    <collision>
      <origin xyz="0.01 0 0" rpy="0 0 0"/>
      <geometry><box size="0.02 0.09 0.02"/></geometry>
    </collision>
  </link>
  <joint name="ee_bar" type="fixed">
    <parent link="gripper_bar_link"/>
    <child link="fingers_link"/>
    <origin xyz="0.023 0 0" rpy="0 0 0"/>
  </joint>
  <link name="fingers_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1.667e-10" ixy="0" ixz="0" iyy="1.667e-10" iyz="0" izz="1.667e-10"/>
    </inertial>
  </link>
  <joint name="left_finger" type="prismatic">
    <parent link="fingers_link"/>
    <child link="left_finger_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="0.015000000" upper="0.037000000" effort="20" velocity="0.3"/>
  </joint>
  <link name="left_finger_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.016"/>
      <inertia ixx="7.787e-07" ixy="0" ixz="0" iyy="3.345e-06" iyz="0" izz="2.833e-06"/>
    </inertial>
    <visual>
      <origin xyz="0.0175 -0.007 0" rpy="0 0 0"/>
      <geometry><box size="0.035 0.01 0.022"/></geometry>
      <material name="pad"/>
    </visual>
    <collision>
      <origin xyz="0.0175 -0.007 0" rpy="0 0 0"/>
      <geometry><box size="0.035 0.01 0.022"/></geometry>
    </collision>
  </link>
  <joint name="right_finger" type="prismatic">
    <parent link="fingers_link"/>
    <child link="right_finger_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.037000000" upper="-0.015000000" effort="20" velocity="0.3"/>
  </joint>
  <link name="right_finger_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.016"/>
      <inertia ixx="7.787e-07" ixy="0" ixz="0" iyy="3.345e-06" iyz="0" izz="2.833e-06"/>
    </inertial>
    <visual>
      <origin xyz="0.0175 0.007 0" rpy="0 0 0"/>
      <geometry><box size="0.035 0.01 0.022"/></geometry>
      <material name="pad"/>
    </visual>
    <collision>
      <origin xyz="0.0175 0.007 0" rpy="0 0 0"/>
      <geometry><box size="0.035 0.01 0.022"/></geometry>
    </collision>
  </link>
  <joint name="ee_gripper" type="fixed">
    <parent link="fingers_link"/>
    <child link="ee_gripper_link"/>
    <origin xyz="0.027575 0 0" rpy="0 0 0"/>
  </joint>
  <link name="ee_gripper_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1.667e-10" ixy="0" ixz="0" iyy="1.667e-10" iyz="0" izz="1.667e-10"/>
    </inertial>
  </link>
</robot>
