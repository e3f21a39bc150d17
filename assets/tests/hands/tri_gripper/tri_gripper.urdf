<?xml version="1.0"?>
<!-- A minimal three-finger test hand for the planner tests (written for shapegrasp; MIT OR Apache-2.0). -->
<robot name="tri_gripper">
  <link name="palm"><collision><origin xyz="0 0 -0.01"/><geometry><box size="0.1 0.1 0.02"/></geometry></collision></link>
  <link name="f0_prox"><collision><origin xyz="0 0 0.025"/><geometry><cylinder radius="0.008" length="0.05"/></geometry></collision></link>
  <link name="f0_dist"><collision><origin xyz="0 0 0.02"/><geometry><cylinder radius="0.007" length="0.04"/></geometry></collision></link>
  <link name="f1_prox"><collision><origin xyz="0 0 0.025"/><geometry><cylinder radius="0.008" length="0.05"/></geometry></collision></link>
  <link name="f1_dist"><collision><origin xyz="0 0 0.02"/><geometry><cylinder radius="0.007" length="0.04"/></geometry></collision></link>
  <link name="f2_prox"><collision><origin xyz="0 0 0.025"/><geometry><cylinder radius="0.008" length="0.05"/></geometry></collision></link>
  <link name="f2_dist"><collision><origin xyz="0 0 0.02"/><geometry><cylinder radius="0.007" length="0.04"/></geometry></collision></link>
  <joint name="f0_prox_joint" type="revolute"><parent link="palm"/><child link="f0_prox"/><origin xyz="0.000000 0.040000 0" rpy="0 0 4.712389"/><axis xyz="0 1 0"/><limit lower="-0.3" upper="1.6" effort="1" velocity="1"/></joint>
  <joint name="f0_dist_joint" type="revolute"><parent link="f0_prox"/><child link="f0_dist"/><origin xyz="0 0 0.05"/><axis xyz="0 1 0"/><limit lower="0" upper="1.6" effort="1" velocity="1"/></joint>
  <joint name="f1_prox_joint" type="revolute"><parent link="palm"/><child link="f1_prox"/><origin xyz="-0.034641 -0.020000 0" rpy="0 0 6.806784"/><axis xyz="0 1 0"/><limit lower="-0.3" upper="1.6" effort="1" velocity="1"/></joint>
  <joint name="f1_dist_joint" type="revolute"><parent link="f1_prox"/><child link="f1_dist"/><origin xyz="0 0 0.05"/><axis xyz="0 1 0"/><limit lower="0" upper="1.6" effort="1" velocity="1"/></joint>
  <joint name="f2_prox_joint" type="revolute"><parent link="palm"/><child link="f2_prox"/><origin xyz="0.034641 -0.020000 0" rpy="0 0 8.901179"/><axis xyz="0 1 0"/><limit lower="-0.3" upper="1.6" effort="1" velocity="1"/></joint>
  <joint name="f2_dist_joint" type="revolute"><parent link="f2_prox"/><child link="f2_dist"/><origin xyz="0 0 0.05"/><axis xyz="0 1 0"/><limit lower="0" upper="1.6" effort="1" velocity="1"/></joint>
</robot>
