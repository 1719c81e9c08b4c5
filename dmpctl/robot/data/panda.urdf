<?xml version="1.0" encoding="utf-8"?>
<!-- Franka Emika Panda, kinematics and limits only (no meshes): dmpctl's own model.
     Joint frames: Franka's published kinematics (Craig's modified Denavit-Hartenberg
     parameters a, d, alpha of the Panda's documentation, as franka_description places
     its joint origins); position, velocity and effort limits: Franka's published joint
     limits. Frames as in franka_description: panda_link0 ... panda_link8, panda_hand,
     and panda_hand_tcp 0.1034 m ahead of the hand (the fingertip centre). Visuals are
     primitive shapes along the links, for a viewer; there are no meshes. -->
<robot name="panda">
  <material name="white"><color rgba="0.9 0.9 0.9 1"/></material>
  <material name="grey"><color rgba="0.4 0.4 0.4 1"/></material>
  <link name="panda_link0">
    <visual>
      <origin xyz="0 0 0.1665" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.333"/></geometry>
      <material name="white"/>
    </visual>
  </link>
  <joint name="panda_joint1" type="revolute">
    <origin xyz="0 0 0.333" rpy="0 0 0"/>
    <parent link="panda_link0"/>
    <child link="panda_link1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.175" effort="87.0"/>
  </joint>
  <link name="panda_link1">
    <visual>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
  <joint name="panda_joint2" type="revolute">
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <parent link="panda_link1"/>
    <child link="panda_link2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.7628" upper="1.7628" velocity="2.175" effort="87.0"/>
  </joint>
  <link name="panda_link2">
    <visual>
      <origin xyz="0 -0.158 0" rpy="0 1.570796326794897 -1.570796326794897"/>
      <geometry><cylinder radius="0.06" length="0.316"/></geometry>
      <material name="white"/>
    </visual>
    <visual>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
  <joint name="panda_joint3" type="revolute">
    <origin xyz="0 -0.316 0" rpy="1.5707963267948966 0 0"/>
    <parent link="panda_link2"/>
    <child link="panda_link3"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.175" effort="87.0"/>
  </joint>
  <link name="panda_link3">
    <visual>
      <origin xyz="0.04125 0 0" rpy="0 1.570796326794897 0"/>
      <geometry><cylinder radius="0.06" length="0.0825"/></geometry>
      <material name="white"/>
    </visual>
    <visual>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
  <joint name="panda_joint4" type="revolute">
    <origin xyz="0.0825 0 0" rpy="1.5707963267948966 0 0"/>
    <parent link="panda_link3"/>
    <child link="panda_link4"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.0718" upper="-0.0698" velocity="2.175" effort="87.0"/>
  </joint>
  <link name="panda_link4">
    <visual>
      <origin xyz="-0.04125 0.192 0" rpy="0 1.570796326794897 1.782423135560526"/>
      <geometry><cylinder radius="0.06" length="0.3927623327153458"/></geometry>
      <material name="white"/>
    </visual>
    <visual>
      <geometry><sphere radius="0.07"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
  <joint name="panda_joint5" type="revolute">
    <origin xyz="-0.0825 0.384 0" rpy="-1.5707963267948966 0 0"/>
    <parent link="panda_link4"/>
    <child link="panda_link5"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.61" effort="12.0"/>
  </joint>
  <link name="panda_link5">
    <visual>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
  <joint name="panda_joint6" type="revolute">
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <parent link="panda_link5"/>
    <child link="panda_link6"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.0175" upper="3.7525" velocity="2.61" effort="12.0"/>
  </joint>
  <link name="panda_link6">
    <visual>
      <origin xyz="0.044 0 0" rpy="0 1.570796326794897 0"/>
      <geometry><cylinder radius="0.045" length="0.08799999999999999"/></geometry>
      <material name="white"/>
    </visual>
    <visual>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
  <joint name="panda_joint7" type="revolute">
    <origin xyz="0.088 0 0" rpy="1.5707963267948966 0 0"/>
    <parent link="panda_link6"/>
    <child link="panda_link7"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.8973" upper="2.8973" velocity="2.61" effort="12.0"/>
  </joint>
  <link name="panda_link7">
    <visual>
      <origin xyz="0 0 0.0535" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.107"/></geometry>
      <material name="white"/>
    </visual>
    <visual>
      <geometry><sphere radius="0.055"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
  <link name="panda_link8"/>
  <joint name="panda_joint8" type="fixed">
    <origin xyz="0 0 0.107" rpy="0 0 0"/>
    <parent link="panda_link7"/>
    <child link="panda_link8"/>
  </joint>
  <link name="panda_hand">
    <visual>
      <origin xyz="0 0 0.03" rpy="0 0 0"/>
      <geometry><box size="0.05 0.2 0.06"/></geometry>
      <material name="white"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.08" rpy="0 0 0"/>
      <geometry><box size="0.02 0.06 0.05"/></geometry>
      <material name="grey"/>
    </visual>
  </link>
  <joint name="panda_hand_joint" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 -0.7853981633974483"/>
    <parent link="panda_link8"/>
    <child link="panda_hand"/>
  </joint>
  <link name="panda_hand_tcp"/>
  <joint name="panda_hand_tcp_joint" type="fixed">
    <origin xyz="0 0 0.1034" rpy="0 0 0"/>
    <parent link="panda_hand"/>
    <child link="panda_hand_tcp"/>
  </joint>
</robot>
