<?xml version="1.0"?>
<!-- A small mobile manipulator for tmpc: a square base, a mast and a 3-joint arm
     (shoulder yaw, shoulder pitch, elbow) with a gripper block. Collision geometry only:
     tmpc checks it against the workspace's obstacles (boxes from the floor to `height`). -->
<robot name="arm3">
  <link name="base_link">
    <collision>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <geometry><box size="0.5 0.5 0.3"/></geometry>
    </collision>
  </link>
  <link name="mast">
    <collision>
      <origin xyz="0 0 0.25" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.5"/></geometry>
    </collision>
  </link>
  <link name="shoulder">
    <collision>
      <geometry><sphere radius="0.08"/></geometry>
    </collision>
  </link>
  <link name="upper_arm">
    <collision>
      <origin xyz="0.2 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="0.4"/></geometry>
    </collision>
  </link>
  <link name="forearm">
    <collision>
      <origin xyz="0.175 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="0.35"/></geometry>
    </collision>
  </link>
  <link name="gripper">
    <collision>
      <origin xyz="0.05 0 0" rpy="0 0 0"/>
      <geometry><box size="0.1 0.12 0.06"/></geometry>
    </collision>
  </link>

  <joint name="mast_mount" type="fixed">
    <parent link="base_link"/>
    <child link="mast"/>
    <origin xyz="-0.1 0 0.3" rpy="0 0 0"/>
  </joint>
  <joint name="shoulder_yaw" type="revolute">
    <parent link="mast"/>
    <child link="shoulder"/>
    <origin xyz="0 0 0.55" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="20" velocity="1.5"/>
  </joint>
  <joint name="shoulder_pitch" type="revolute">
    <parent link="shoulder"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.2" upper="1.2" effort="20" velocity="1.5"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.2" upper="2.2" effort="15" velocity="1.5"/>
  </joint>
  <joint name="wrist_mount" type="fixed">
    <parent link="forearm"/>
    <child link="gripper"/>
    <origin xyz="0.35 0 0" rpy="0 0 0"/>
  </joint>
</robot>
