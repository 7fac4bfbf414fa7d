<?xml version="1.0"?>
<!-- A small two-finger gripper for ductile's robot demo (data/robots/NOTICE.md): a hand with a
     palm (a fixed joint: /tf_static) and two fingers on prismatic joints (/tf). The left finger
     is a box; the right one is the finger surface of data/surfaces/l_finger.stl, scaled to 30 %
     and pointing down, which becomes its convex hull. The mesh path is relative to the parameter
     file's folder (config/), so it is found from a checkout and from an install alike. -->
<robot name="two_finger_gripper">
  <link name="hand"/>
  <link name="palm">
    <collision>
      <geometry><box size="0.09 0.04 0.01"/></geometry>
    </collision>
  </link>
  <link name="left_finger">
    <collision>
      <geometry><box size="0.02 0.03 0.03"/></geometry>
    </collision>
  </link>
  <link name="right_finger">
    <collision>
      <origin xyz="0 -0.0055 0.0129" rpy="0 1.5707963267948966 0"/>
      <geometry><mesh filename="../data/surfaces/l_finger.stl" scale="0.3 0.3 0.3"/></geometry>
    </collision>
  </link>
  <joint name="palm_joint" type="fixed">
    <parent link="hand"/>
    <child link="palm"/>
    <origin xyz="0 0 0.03"/>
  </joint>
  <joint name="left_finger_joint" type="prismatic">
    <parent link="hand"/>
    <child link="left_finger"/>
    <axis xyz="-1 0 0"/>
    <limit lower="0" upper="0.05" effort="20" velocity="0.1"/>
  </joint>
  <joint name="right_finger_joint" type="prismatic">
    <parent link="hand"/>
    <child link="right_finger"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0.05" effort="20" velocity="0.1"/>
  </joint>
</robot>
