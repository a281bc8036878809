<?xml version="1.0"?>
<!-- KUKA KR 6 R900 sixx, kinematics from the public ros-industrial table in NOTES-apis.md.
     Collision shapes are the axis-aligned boxes bounding each link mesh (centre = box origin).
     Limits in radians, velocities in rad/s; effort is a placeholder (pinocchio needs a number). -->
<robot name="kuka_kr6r900sixx">
  <link name="base_link">
    <collision name="base_link">
      <origin xyz="-0.057 0 0.1305" rpy="0 0 0"/>
      <geometry><box size="0.328 0.214 0.261"/></geometry>
    </collision>
  </link>
  <link name="link_1">
    <collision name="link_1">
      <origin xyz="0.0115 -0.001 -0.0485" rpy="0 0 0"/>
      <geometry><box size="0.243 0.276 0.269"/></geometry>
    </collision>
  </link>
  <link name="link_2">
    <collision name="link_2">
      <origin xyz="0.2275 -0.005 0" rpy="0 0 0"/>
      <geometry><box size="0.633 0.25 0.178"/></geometry>
    </collision>
  </link>
  <link name="link_3">
    <collision name="link_3">
      <origin xyz="0.0205 0 0.0075" rpy="0 0 0"/>
      <geometry><box size="0.193 0.134 0.169"/></geometry>
    </collision>
  </link>
  <link name="link_4">
    <collision name="link_4">
      <origin xyz="0.286 -0.0005 0.009" rpy="0 0 0"/>
      <geometry><box size="0.362 0.119 0.13"/></geometry>
    </collision>
  </link>
  <link name="link_5">
    <collision name="link_5">
      <origin xyz="0.0195 0 0" rpy="0 0 0"/>
      <geometry><box size="0.119 0.078 0.08"/></geometry>
    </collision>
  </link>
  <link name="link_6">
    <collision name="link_6">
      <origin xyz="-0.007 0 0" rpy="0 0 0"/>
      <geometry><box size="0.014 0.04 0.04"/></geometry>
    </collision>
  </link>
  <link name="flange"/>
  <link name="tool0"/>
  <joint name="joint_a1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.4" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-2.967059728" upper="2.967059728" effort="0" velocity="6.283185307"/>
  </joint>
  <joint name="joint_a2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0.025 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.316125579" upper="0.785398163" effort="0" velocity="5.235987756"/>
  </joint>
  <joint name="joint_a3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.455 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094395102" upper="2.722713633" effort="0" velocity="6.283185307"/>
  </joint>
  <joint name="joint_a4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 0 0.035" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-3.228859116" upper="3.228859116" effort="0" velocity="6.649704450"/>
  </joint>
  <joint name="joint_a5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0.42 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.094395102" upper="2.094395102" effort="0" velocity="6.771877498"/>
  </joint>
  <joint name="joint_a6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0.08 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.108652382" upper="6.108652382" effort="0" velocity="10.733774900"/>
  </joint>
  <joint name="joint_a6-flange" type="fixed">
    <parent link="link_6"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
  <!-- tool0: the ROS-Industrial tool frame, z along the flange normal (x of link_6). -->
  <joint name="flange-tool0" type="fixed">
    <parent link="flange"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 1.570796327 0"/>
  </joint>
</robot>
