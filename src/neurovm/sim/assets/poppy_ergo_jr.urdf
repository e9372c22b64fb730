<?xml version="1.0"?>
<!--
  Poppy Ergo Jr, primitive-shape simulation model for neurovm.

  Kinematics (joint origins and axes) and link masses follow the simulation model the
  paper used (reference-facts section 2); collision and visual shapes are the same
  primitives. Six continuous joints m1..m6 (m6 opens the gripper) and two fixed
  fingertip links; PyBullet loads the joints in the order
  m1, m2, m3, m4, m5, t7f, m6, t7m, so the fingertip links are indices 5 and 7.

  Inertias (kg m^2): every link's inertial frame is put at the centre of its primitive
  shape with the shape's orientation. The diagonal entries are those of a solid body of
  that shape and the given mass (cylinder, axis z: Ixx = Iyy = m(3r^2 + L^2)/12,
  Izz = m r^2/2; box a x b x c: Ixx = m(b^2 + c^2)/12, ...); section_5 has no shape and
  counts as a solid sphere of radius 0.01 m. Each link a servo turns (long_U,
  section_1..section_5) then gets 0.003 added to all three entries: the reflected rotor
  inertia of a geared servo (an XL-320 has a 238:1 gearbox, so a rotor of about
  5e-8 kg m^2 looks like 238^2 * 5e-8 = 0.003 at the output shaft). URDF has no
  joint armature, so it is spread over all three axes. It matters: with the solid-shape
  inertias alone (1e-5 kg m^2 links carrying 1 kg fingertips) Bullet's 50 solver
  iterations do not converge and the arm sags 5-9 mm under gravity, which wrecks grasps;
  with it the joints hold their targets to about 1e-3 rad. The fingertip links are fixed
  to section_4/section_5 and get no extra term. Load with URDF_USE_INERTIA_FROM_FILE so
  that PyBullet uses these numbers.

  The fingertip link frames sit at the very tips of the fingers (the IK targets); the
  finger boxes extend 0.025 m back from there towards the wrist.
-->
<robot name="poppy_ergo_jr">

  <material name="base_grey"><color rgba="0.35 0.35 0.38 1"/></material>
  <material name="motor_black"><color rgba="0.12 0.12 0.12 1"/></material>
  <material name="shell_white"><color rgba="0.92 0.92 0.90 1"/></material>
  <material name="tip_orange"><color rgba="0.95 0.55 0.15 1"/></material>

  <link name="base_link">
    <inertial>
      <origin xyz="0 0.038 0.015" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.001675" ixy="0" ixz="0" iyy="0.001675" iyz="0" izz="0.0032"/>
    </inertial>
    <visual>
      <origin xyz="0 0.038 0.015" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.03"/></geometry>
      <material name="base_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0.038 0.015" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.03"/></geometry>
    </collision>
  </link>

  <link name="long_U">
    <inertial>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <mass value="10"/>
      <inertia ixx="0.0043333" ixy="0" ixz="0" iyy="0.0043333" iyz="0" izz="0.005"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.02"/></geometry>
      <material name="motor_black"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.01" rpy="0 0 0"/>
      <geometry><cylinder radius="0.02" length="0.02"/></geometry>
    </collision>
  </link>

  <link name="section_1">
    <inertial>
      <origin xyz="0.025 0 0" rpy="0 1.5707963267948966 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.003030833" ixy="0" ixz="0" iyy="0.003030833" iyz="0" izz="0.00302"/>
    </inertial>
    <visual>
      <origin xyz="0.025 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.05"/></geometry>
      <material name="shell_white"/>
    </visual>
    <collision>
      <origin xyz="0.025 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.05"/></geometry>
    </collision>
  </link>

  <link name="section_2">
    <inertial>
      <origin xyz="0.025 0 0" rpy="0 1.5707963267948966 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.003030833" ixy="0" ixz="0" iyy="0.003030833" iyz="0" izz="0.00302"/>
    </inertial>
    <visual>
      <origin xyz="0.025 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.05"/></geometry>
      <material name="motor_black"/>
    </visual>
    <collision>
      <origin xyz="0.025 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.02" length="0.05"/></geometry>
    </collision>
  </link>

  <link name="section_3">
    <inertial>
      <origin xyz="0 -0.025 0" rpy="1.5707963267948966 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.003030833" ixy="0" ixz="0" iyy="0.003030833" iyz="0" izz="0.00302"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.025 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.02" length="0.05"/></geometry>
      <material name="shell_white"/>
    </visual>
    <collision>
      <origin xyz="0 -0.025 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.02" length="0.05"/></geometry>
    </collision>
  </link>

  <link name="section_4">
    <inertial>
      <origin xyz="0 -0.035 0" rpy="1.5707963267948966 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.0030175" ixy="0" ixz="0" iyy="0.0030175" iyz="0" izz="0.00302"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.035 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.02" length="0.03"/></geometry>
      <material name="motor_black"/>
    </visual>
    <collision>
      <origin xyz="0 -0.035 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.02" length="0.03"/></geometry>
    </collision>
  </link>

  <link name="fixed_tip">
    <inertial>
      <origin xyz="0 0.0125 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="5.2833e-05" ixy="0" ixz="0" iyy="3.4083e-05" iyz="0" izz="8.5417e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0.0125 0" rpy="0 0 0"/>
      <geometry><box size="0.020 0.025 0.003"/></geometry>
      <material name="tip_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0.0125 0" rpy="0 0 0"/>
      <geometry><box size="0.020 0.025 0.003"/></geometry>
    </collision>
  </link>

  <link name="section_5">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.003004" ixy="0" ixz="0" iyy="0.003004" iyz="0" izz="0.003004"/>
    </inertial>
  </link>

  <link name="moving_tip">
    <inertial>
      <origin xyz="0 0.0125 0" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="8.5417e-05" ixy="0" ixz="0" iyy="3.4083e-05" iyz="0" izz="5.2833e-05"/>
    </inertial>
    <visual>
      <origin xyz="0 0.0125 0" rpy="0 0 0"/>
      <geometry><box size="0.003 0.025 0.020"/></geometry>
      <material name="tip_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0.0125 0" rpy="0 0 0"/>
      <geometry><box size="0.003 0.025 0.020"/></geometry>
    </collision>
  </link>

  <joint name="m1" type="continuous">
    <parent link="base_link"/>
    <child link="long_U"/>
    <origin xyz="0 0 0.0327993216120967" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <joint name="m2" type="continuous">
    <parent link="long_U"/>
    <child link="section_1"/>
    <origin xyz="0 0 0.0240006783879033" rpy="0 -1.5707963267948966 0"/>
    <axis xyz="0 0 -1"/>
  </joint>

  <joint name="m3" type="continuous">
    <parent link="section_1"/>
    <child link="section_2"/>
    <origin xyz="0.054 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
  </joint>

  <joint name="m4" type="continuous">
    <parent link="section_2"/>
    <child link="section_3"/>
    <origin xyz="0.045 0 0" rpy="0 -1.5707963267948966 0"/>
    <axis xyz="0 0 -1"/>
  </joint>

  <joint name="m5" type="continuous">
    <parent link="section_3"/>
    <child link="section_4"/>
    <origin xyz="0 -0.048 0" rpy="0 -1.5707963267948966 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <joint name="t7f" type="fixed">
    <parent link="section_4"/>
    <child link="fixed_tip"/>
    <origin xyz="0 -0.125 0.0155" rpy="0 0 0"/>
  </joint>

  <joint name="m6" type="continuous">
    <parent link="section_4"/>
    <child link="section_5"/>
    <origin xyz="0 -0.058 0" rpy="0 -1.5707963267948966 0"/>
    <axis xyz="0 0 -1"/>
  </joint>

  <joint name="t7m" type="fixed">
    <parent link="section_5"/>
    <child link="moving_tip"/>
    <origin xyz="-0.0155 -0.0675 0" rpy="0 0 0"/>
  </joint>

</robot>
