<?xml version="1.0"?>
<!-- KUKA LWR4+ for RViz / robot_state_publisher. Link i is the standard DH frame i of
     lwr4_fri_bridge.kinematics (d = 0.310, 0, 0.400, 0, 0.390, 0, 0.078 m; alpha = +90, -90,
     -90, +90, +90, -90, 0 deg; a = 0). Joint i: origin Tz(d_i) Rx(alpha_i), axis Rx(-alpha_i) z,
     so that link_i = link_(i-1) Rz(q_i) Tz(d_i) Rx(alpha_i) exactly; test/test_urdf.py checks
     every frame against the kinematics module to 1e-9 m. lwr_flange is link 7. -->
<robot name="kuka_lwr4">
  <link name="lwr_base_link"/>
  <link name="lwr_link_1">
    <visual><origin xyz="0 0 0.0000" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.1000"/></geometry><material name="lwr_orange"><color rgba="1.0 0.45 0.0 1.0"/></material></visual>
  </link>
  <link name="lwr_link_2">
    <visual><origin xyz="0 0 0.2000" rpy="0 0 0"/><geometry><cylinder radius="0.07" length="0.4000"/></geometry><material name="lwr_orange"><color rgba="1.0 0.45 0.0 1.0"/></material></visual>
  </link>
  <link name="lwr_link_3">
    <visual><origin xyz="0 0 0.0000" rpy="0 0 0"/><geometry><cylinder radius="0.065" length="0.1000"/></geometry><material name="lwr_orange"><color rgba="1.0 0.45 0.0 1.0"/></material></visual>
  </link>
  <link name="lwr_link_4">
    <visual><origin xyz="0 0 0.1950" rpy="0 0 0"/><geometry><cylinder radius="0.065" length="0.3900"/></geometry><material name="lwr_orange"><color rgba="1.0 0.45 0.0 1.0"/></material></visual>
  </link>
  <link name="lwr_link_5">
    <visual><origin xyz="0 0 0.0000" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.1000"/></geometry><material name="lwr_orange"><color rgba="1.0 0.45 0.0 1.0"/></material></visual>
  </link>
  <link name="lwr_link_6">
    <visual><origin xyz="0 0 0.0390" rpy="0 0 0"/><geometry><cylinder radius="0.055" length="0.1000"/></geometry><material name="lwr_orange"><color rgba="1.0 0.45 0.0 1.0"/></material></visual>
  </link>
  <link name="lwr_link_7">
    <visual><origin xyz="0 0 0.0000" rpy="0 0 0"/><geometry><cylinder radius="0.04" length="0.1000"/></geometry><material name="lwr_orange"><color rgba="1.0 0.45 0.0 1.0"/></material></visual>
  </link>
  <joint name="lwr_a1_joint" type="revolute">
    <parent link="lwr_base_link"/><child link="lwr_link_1"/>
    <origin xyz="0 0 0.31" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 1.0 0"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" velocity="1.9634954084936207" effort="200.0"/>
  </joint>
  <joint name="lwr_a2_joint" type="revolute">
    <parent link="lwr_link_1"/><child link="lwr_link_2"/>
    <origin xyz="0 0 0.0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 -1.0 0"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" velocity="1.9634954084936207" effort="200.0"/>
  </joint>
  <joint name="lwr_e1_joint" type="revolute">
    <parent link="lwr_link_2"/><child link="lwr_link_3"/>
    <origin xyz="0 0 0.4" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 -1.0 0"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" velocity="1.9634954084936207" effort="100.0"/>
  </joint>
  <joint name="lwr_a3_joint" type="revolute">
    <parent link="lwr_link_3"/><child link="lwr_link_4"/>
    <origin xyz="0 0 0.0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 1.0 0"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" velocity="1.9634954084936207" effort="100.0"/>
  </joint>
  <joint name="lwr_a4_joint" type="revolute">
    <parent link="lwr_link_4"/><child link="lwr_link_5"/>
    <origin xyz="0 0 0.39" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 1.0 0"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" velocity="3.141592653589793" effort="100.0"/>
  </joint>
  <joint name="lwr_a5_joint" type="revolute">
    <parent link="lwr_link_5"/><child link="lwr_link_6"/>
    <origin xyz="0 0 0.0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 -1.0 0"/>
    <limit lower="-2.0943951023931953" upper="2.0943951023931953" velocity="1.9634954084936207" effort="30.0"/>
  </joint>
  <joint name="lwr_a6_joint" type="revolute">
    <parent link="lwr_link_6"/><child link="lwr_link_7"/>
    <origin xyz="0 0 0.078" rpy="0.0 0 0"/>
    <axis xyz="0 0 1.0"/>
    <limit lower="-2.9670597283903604" upper="2.9670597283903604" velocity="1.9634954084936207" effort="30.0"/>
  </joint>
  <link name="lwr_flange"/>
  <joint name="lwr_flange_joint" type="fixed">
    <parent link="lwr_link_7"/><child link="lwr_flange"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
