<?xml version="1.0"?>
<!-- A four-joint test arm: revolute, prismatic (tilted axis), continuous (axis not normalised),
     revolute about -y; full inertia tensors with rotated inertial frames; a fixed link in the
     middle of the chain, one beside it and one after the last joint; a gripper finger off the
     chain (locked); damping and friction on every moving joint. -->
<robot name="slide_arm">
  <link name="world"/>
  <joint name="world_to_base" type="fixed">
    <parent link="world"/><child link="base_link"/>
    <origin xyz="0.1 -0.2 0.05" rpy="0 0 0.2"/>
  </joint>
  <link name="base_link">
    <inertial><mass value="5"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial>
    <visual><geometry><box size="0.2 0.2 0.1"/></geometry></visual>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.1" rpy="0 0 0.3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="100" velocity="2"/>
    <dynamics damping="0.5" friction="0.2"/>
  </joint>
  <link name="link1">
    <inertial>
      <origin xyz="0.02 0.01 0.1" rpy="0.1 0.2 0.3"/>
      <mass value="3"/>
      <inertia ixx="0.05" ixy="0.004" ixz="-0.003" iyy="0.04" iyz="0.002" izz="0.03"/>
    </inertial>
  </link>
  <joint name="j2" type="prismatic">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0.1 0 0.2" rpy="0.4 -0.2 0.1"/>
    <axis xyz="0.6 0 0.8"/>
    <limit lower="-0.2" upper="0.3" effort="200" velocity="0.5"/>
    <dynamics damping="2" friction="1"/>
  </joint>
  <link name="link2">
    <inertial>
      <origin xyz="0.0 0.03 0.05" rpy="-0.3 0.1 0.5"/>
      <mass value="2"/>
      <inertia ixx="0.02" ixy="0.001" ixz="0.002" iyy="0.03" iyz="-0.001" izz="0.025"/>
    </inertial>
  </link>
  <joint name="j2_mount" type="fixed">
    <parent link="link2"/><child link="link2_mount"/>
    <origin xyz="0 0.05 0.1" rpy="0 0.5 0"/>
  </joint>
  <link name="link2_mount">
    <inertial>
      <origin xyz="0.01 0 0.02" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="j3" type="continuous">
    <parent link="link2_mount"/><child link="link3"/>
    <origin xyz="0.1 0.1 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="1 1 0"/>
    <dynamics damping="0.1"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0.05 0.0 0.15" rpy="0.2 0 -0.4"/>
      <mass value="1.5"/>
      <inertia ixx="0.012" ixy="-0.001" ixz="0.0005" iyy="0.011" iyz="0.0007" izz="0.004"/>
    </inertial>
  </link>
  <joint name="sensor_mount" type="fixed">
    <parent link="link3"/><child link="sensor"/>
    <origin xyz="0.03 -0.04 0.1" rpy="0.3 0.2 0.1"/>
  </joint>
  <link name="sensor">
    <inertial>
      <origin xyz="0.0 0.01 0.0" rpy="0 0 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0003" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <joint name="j4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2" upper="2" effort="50" velocity="3"/>
    <dynamics damping="0.3" friction="0.05"/>
  </joint>
  <link name="link4">
    <inertial>
      <origin xyz="0.0 0.0 0.08" rpy="0 0 0"/>
      <mass value="0.8"/>
      <inertia ixx="0.003" ixy="0" ixz="0" iyy="0.003" iyz="0" izz="0.001"/>
    </inertial>
  </link>
  <joint name="tool_joint" type="fixed">
    <parent link="link4"/><child link="tool"/>
    <origin xyz="0 0 0.12" rpy="0 0 1.0"/>
  </joint>
  <link name="tool">
    <inertial>
      <mass value="0.2"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/>
    </inertial>
  </link>
  <joint name="gripper" type="prismatic">
    <parent link="link4"/><child link="finger"/>
    <origin xyz="0.02 0 0.1" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.2"/>
  </joint>
  <link name="finger">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.00002" ixy="0" ixz="0" iyy="0.00002" iyz="0" izz="0.00001"/>
    </inertial>
  </link>
</robot>
