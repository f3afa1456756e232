<?xml version="1.0"?>
<!-- 6-DoF wire manipulator: six 0.5 m cylinder links, 5 kg each; joint axes z, x, z, x, z, x.
     Joint effort limits: the paper's actuator limit tau_max = 320 N m (eq. 43), which its controller
     applies (its Appendix E URDF says 1000). Position limits: wide (the paper gives none). -->
<robot name="myrobot">
  <link name="base">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.4 0.4 0.2"/></geometry>
    </visual>
  </link>
  <joint name="joint01" type="revolute">
    <origin xyz="0 0 0.1" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="link01"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000" upper="1000" effort="320" velocity="100"/>
  </joint>
  <link name="link01">
    <inertial>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.1073" ixy="0" ixz="0" iyy="0.1073" iyz="0" izz="0.0063"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.5"/></geometry>
    </visual>
  </link>
  <joint name="joint02" type="revolute">
    <origin xyz="0 0 0.5" rpy="0 0 0"/>
    <parent link="link01"/>
    <child link="link02"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1000" upper="1000" effort="320" velocity="100"/>
  </joint>
  <link name="link02">
    <inertial>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.1073" ixy="0" ixz="0" iyy="0.1073" iyz="0" izz="0.0063"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.5"/></geometry>
    </visual>
  </link>
  <joint name="joint03" type="revolute">
    <origin xyz="0 0 0.5" rpy="0 0 0"/>
    <parent link="link02"/>
    <child link="link03"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000" upper="1000" effort="320" velocity="100"/>
  </joint>
  <link name="link03">
    <inertial>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.1073" ixy="0" ixz="0" iyy="0.1073" iyz="0" izz="0.0063"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.5"/></geometry>
    </visual>
  </link>
  <joint name="joint04" type="revolute">
    <origin xyz="0 0 0.5" rpy="0 0 0"/>
    <parent link="link03"/>
    <child link="link04"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1000" upper="1000" effort="320" velocity="100"/>
  </joint>
  <link name="link04">
    <inertial>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.1073" ixy="0" ixz="0" iyy="0.1073" iyz="0" izz="0.0063"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.5"/></geometry>
    </visual>
  </link>
  <joint name="joint05" type="revolute">
    <origin xyz="0 0 0.5" rpy="0 0 0"/>
    <parent link="link04"/>
    <child link="link05"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1000" upper="1000" effort="320" velocity="100"/>
  </joint>
  <link name="link05">
    <inertial>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.1073" ixy="0" ixz="0" iyy="0.1073" iyz="0" izz="0.0063"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.5"/></geometry>
    </visual>
  </link>
  <joint name="joint06" type="revolute">
    <origin xyz="0 0 0.5" rpy="0 0 0"/>
    <parent link="link05"/>
    <child link="link06"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1000" upper="1000" effort="320" velocity="100"/>
  </joint>
  <link name="link06">
    <inertial>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.1073" ixy="0" ixz="0" iyy="0.1073" iyz="0" izz="0.0063"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.5"/></geometry>
    </visual>
  </link>
  <joint name="jointEE" type="fixed">
    <origin xyz="0 0 0.5" rpy="0 0 0"/>
    <parent link="link06"/>
    <child link="endeffector"/>
  </joint>
  <link name="endeffector"/>
</robot>
