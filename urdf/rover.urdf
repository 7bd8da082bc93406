<?xml version="1.0"?>
<!--
  lowg rover: the arachnid-like quadruped with a reaction wheel of thesis 1.1.1 (Table 1).

  Frames: base_link x forward (the body's length), y left (its width), z up (its height).
  Sizes are full extents in metres, Table 1 (height x length x width):
    body    1    x 1   x 0.4   -> box 1.0 (x) x 0.4 (y) x 1.0 (z), 20 kg
    arm     0.32 x 0.8 x 0.32  -> box 0.8 along the leg, 1.5 kg
    forearm 0.32 x 0.8 x 0.32  -> box 0.8, pointing down at rest, 1.0 kg
    wheel   0.8  x 0.8 x 0.32  -> disc of diameter 0.8, 0.32 thick, spinning about y, 4 kg
  Total mass 34.4 kg; inertias are those of solid boxes / a solid cylinder of these sizes.
  Legs sit on the long sides (y = +-0.2) near the corners (x = +-0.4). Each leg frame is
  turned so that its x points away from the body; then, at rest:
    <leg>_shoulder_yaw   about z: the leg swings back and forth     (+-0.6 rad)
    <leg>_shoulder_pitch about y: the arm goes up and down          (+-0.8 rad, + is down)
    <leg>_elbow          about y: the forearm goes up and down      (+-1.0 rad)
  The limits keep limbs out of the body and of each other (no self-collision in the sim).
  Effort limits: 60 N m on the leg joints, 10 N m on the reaction wheel (continuous joint).
  Leg order everywhere: front_left, front_right, rear_left, rear_right.
-->
<robot name="lowg_rover">
  <mujoco>
    <compiler discardvisual="true" fusestatic="false" balanceinertia="true" strippath="false"/>
  </mujoco>
  <material name="body_grey"><color rgba="0.7 0.7 0.72 1"/></material>
  <material name="limb_orange"><color rgba="0.9 0.5 0.15 1"/></material>
  <material name="wheel_blue"><color rgba="0.2 0.35 0.8 1"/></material>
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="20"/>
      <inertia ixx="1.93333" ixy="0" ixz="0" iyy="3.33333" iyz="0" izz="1.93333"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="1.0 0.4 1.0"/></geometry>
      <material name="body_grey"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="1.0 0.4 1.0"/></geometry>
    </collision>
  </link>
  <link name="wheel">
    <inertial>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <mass value="4"/>
      <inertia ixx="0.194133" ixy="0" ixz="0" iyy="0.194133" iyz="0" izz="0.32"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.4" length="0.32"/></geometry>
      <material name="wheel_blue"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="1.5708 0 0"/>
      <geometry><cylinder radius="0.4" length="0.32"/></geometry>
    </collision>
  </link>
  <joint name="wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="wheel"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="10" velocity="60"/>
    <dynamics damping="0.01"/>
  </joint>
  <link name="front_left_shoulder">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="front_left_shoulder_yaw" type="revolute">
    <parent link="base_link"/>
    <child link="front_left_shoulder"/>
    <origin xyz="0.4 0.2 0" rpy="0 0 1.5708"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6" effort="60" velocity="8"/>
    <dynamics damping="1"/>
  </joint>
  <link name="front_left_arm">
    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0256" ixy="0" ixz="0" iyy="0.0928" iyz="0" izz="0.0928"/>
    </inertial>
    <visual>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <geometry><box size="0.8 0.32 0.32"/></geometry>
      <material name="limb_orange"/>
    </visual>
    <collision>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <geometry><box size="0.8 0.32 0.32"/></geometry>
    </collision>
  </link>
  <joint name="front_left_shoulder_pitch" type="revolute">
    <parent link="front_left_shoulder"/>
    <child link="front_left_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.8" effort="60" velocity="8"/>
    <dynamics damping="1"/>
  </joint>
  <link name="front_left_forearm">
    <inertial>
      <origin xyz="0 0 -0.4" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.0618667" ixy="0" ixz="0" iyy="0.0618667" iyz="0" izz="0.0170667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.4" rpy="0 0 0"/>
      <geometry><box size="0.32 0.32 0.8"/></geometry>
      <material name="limb_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.4" rpy="0 0 0"/>
      <geometry><box size="0.32 0.32 0.8"/></geometry>
    </collision>
  </link>
  <joint name="front_left_elbow" type="revolute">
    <parent link="front_left_arm"/>
    <child link="front_left_forearm"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="60" velocity="8"/>
    <dynamics damping="1"/>
  </joint>
  <link name="front_right_shoulder">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="front_right_shoulder_yaw" type="revolute">
    <parent link="base_link"/>
    <child link="front_right_shoulder"/>
    <origin xyz="0.4 -0.2 0" rpy="0 0 -1.5708"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6" effort="60" velocity="8"/>
    <dynamics damping="1"/>
  </joint>
  <link name="front_right_arm">
    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0256" ixy="0" ixz="0" iyy="0.0928" iyz="0" izz="0.0928"/>
    </inertial>
    <visual>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <geometry><box size="0.8 0.32 0.32"/></geometry>
      <material name="limb_orange"/>
    </visual>
    <collision>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <geometry><box size="0.8 0.32 0.32"/></geometry>
    </collision>
  </link>
  <joint name="front_right_shoulder_pitch" type="revolute">
    <parent link="front_right_shoulder"/>
    <child link="front_right_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.8" effort="60" velocity="8"/>
    <dynamics damping="1"/>
  </joint>
  <link name="front_right_forearm">
    <inertial>
      <origin xyz="0 0 -0.4" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.0618667" ixy="0" ixz="0" iyy="0.0618667" iyz="0" izz="0.0170667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.4" rpy="0 0 0"/>
      <geometry><box size="0.32 0.32 0.8"/></geometry>
      <material name="limb_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.4" rpy="0 0 0"/>
      <geometry><box size="0.32 0.32 0.8"/></geometry>
    </collision>
  </link>
  <joint name="front_right_elbow" type="revolute">
    <parent link="front_right_arm"/>
    <child link="front_right_forearm"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="60" velocity="8"/>
    <dynamics damping="1"/>
  </joint>
  <link name="rear_left_shoulder">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="rear_left_shoulder_yaw" type="revolute">
    <parent link="base_link"/>
    <child link="rear_left_shoulder"/>
    <origin xyz="-0.4 0.2 0" rpy="0 0 1.5708"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6" effort="60" velocity="8"/>
    <dynamics damping="1"/>
  </joint>
  <link name="rear_left_arm">
    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0256" ixy="0" ixz="0" iyy="0.0928" iyz="0" izz="0.0928"/>
    </inertial>
    <visual>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <geometry><box size="0.8 0.32 0.32"/></geometry>
      <material name="limb_orange"/>
    </visual>
    <collision>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <geometry><box size="0.8 0.32 0.32"/></geometry>
    </collision>
  </link>
  <joint name="rear_left_shoulder_pitch" type="revolute">
    <parent link="rear_left_shoulder"/>
    <child link="rear_left_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.8" effort="60" velocity="8"/>
    <dynamics damping="1"/>
  </joint>
  <link name="rear_left_forearm">
    <inertial>
      <origin xyz="0 0 -0.4" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.0618667" ixy="0" ixz="0" iyy="0.0618667" iyz="0" izz="0.0170667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.4" rpy="0 0 0"/>
      <geometry><box size="0.32 0.32 0.8"/></geometry>
      <material name="limb_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.4" rpy="0 0 0"/>
      <geometry><box size="0.32 0.32 0.8"/></geometry>
    </collision>
  </link>
  <joint name="rear_left_elbow" type="revolute">
    <parent link="rear_left_arm"/>
    <child link="rear_left_forearm"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="60" velocity="8"/>
    <dynamics damping="1"/>
  </joint>
  <link name="rear_right_shoulder">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="rear_right_shoulder_yaw" type="revolute">
    <parent link="base_link"/>
    <child link="rear_right_shoulder"/>
    <origin xyz="-0.4 -0.2 0" rpy="0 0 -1.5708"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6" upper="0.6" effort="60" velocity="8"/>
    <dynamics damping="1"/>
  </joint>
  <link name="rear_right_arm">
    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0256" ixy="0" ixz="0" iyy="0.0928" iyz="0" izz="0.0928"/>
    </inertial>
    <visual>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <geometry><box size="0.8 0.32 0.32"/></geometry>
      <material name="limb_orange"/>
    </visual>
    <collision>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <geometry><box size="0.8 0.32 0.32"/></geometry>
    </collision>
  </link>
  <joint name="rear_right_shoulder_pitch" type="revolute">
    <parent link="rear_right_shoulder"/>
    <child link="rear_right_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.8" upper="0.8" effort="60" velocity="8"/>
    <dynamics damping="1"/>
  </joint>
  <link name="rear_right_forearm">
    <inertial>
      <origin xyz="0 0 -0.4" rpy="0 0 0"/>
      <mass value="1"/>
      <inertia ixx="0.0618667" ixy="0" ixz="0" iyy="0.0618667" iyz="0" izz="0.0170667"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.4" rpy="0 0 0"/>
      <geometry><box size="0.32 0.32 0.8"/></geometry>
      <material name="limb_orange"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.4" rpy="0 0 0"/>
      <geometry><box size="0.32 0.32 0.8"/></geometry>
    </collision>
  </link>
  <joint name="rear_right_elbow" type="revolute">
    <parent link="rear_right_arm"/>
    <child link="rear_right_forearm"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" effort="60" velocity="8"/>
    <dynamics damping="1"/>
  </joint>
</robot>
