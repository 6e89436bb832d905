<?xml version="1.0"?>
<!-- Adept Viper 850 as ViSP 3.5 vpViper850 (arm.md section 2): the standard DH table of
     robots/viper850.toml written as URDF joint origins (joint i origin = Tz(d)Tx(a)Rx(alpha) of row i-1
     times Rz(theta_offset) of row i), the flange e and the PTGrey Flea2 camera c as fixed links.
     Limits: ViSP tutorial-ibvs-4pts-wireframe-robot-viper; velocity = the default 0.7 rad/s. -->
<robot name="viper850">
  <link name="base_link"/>
  <link name="link1"/>
  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0.0 0.0 0.0" rpy="0.0 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="0" velocity="0.7"/>
  </joint>
  <link name="link2"/>
  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.075 0.0 0.335" rpy="-1.5707963267948966 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.356194490192345" upper="0.0" effort="0" velocity="0.7"/>
  </joint>
  <link name="link3"/>
  <joint name="joint3" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.365 0.0 0.0" rpy="0.0 0.0 -3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.6981317007977318" upper="4.71238898038469" effort="0" velocity="0.7"/>
  </joint>
  <link name="link4"/>
  <joint name="joint4" type="revolute">
    <parent link="link3"/>
    <child link="link4"/>
    <origin xyz="0.09 0.0 0.0" rpy="-1.5707963267948966 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.3161255787892263" upper="3.3161255787892263" effort="0" velocity="0.7"/>
  </joint>
  <link name="link5"/>
  <joint name="joint5" type="revolute">
    <parent link="link4"/>
    <child link="link5"/>
    <origin xyz="0.0 0.0 0.405" rpy="1.5707963267948966 0.0 0.0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="0" velocity="0.7"/>
  </joint>
  <link name="link6"/>
  <joint name="joint6" type="revolute">
    <parent link="link5"/>
    <child link="link6"/>
    <origin xyz="0.0 0.0 0.0" rpy="1.5707963267948966 0.0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.2114058236695664" upper="3.2114058236695664" effort="0" velocity="0.7"/>
  </joint>
  <link name="flange"/>
  <joint name="flange_joint" type="fixed">
    <parent link="link6"/>
    <child link="flange"/>
    <origin xyz="0.0 0.0 0.1816" rpy="0.0 0.0 0.0"/>
  </joint>
  <link name="camera"/>
  <joint name="camera_joint" type="fixed">
    <parent link="flange"/>
    <child link="camera"/>
    <origin xyz="-0.04558630174 -0.00134326752 0.001000828017" rpy="-0.022462389499959663 0.002369610944631922 -1.5840187666456815"/>
  </joint>
</robot>
