<?xml version="1.0"?>
<!-- A DLR-Hand-II-like hand (shapegrasp). Written from the kinematic facts in
     shared/hands/dlr_hand2_spec.md; see README.md. Metres and radians. Palm frame = link "palm":
     the palm faces -x, y runs along the fingers, z across the palm. -->
<robot name="dlr_hand2">
  <link name="palm">
    <!-- palm block 73 x 146 x 135 mm; palmar face at x = -0.028 -->
    <collision><origin xyz="0.0085 0.047 0" rpy="0 0 0"/><geometry><box size="0.073 0.146 0.135"/></geometry></collision>
    <!-- mount of the thumb base on the palmar face -->
    <collision><origin xyz="-0.036 0.0265 0.01985" rpy="0 0 0"/><geometry><box size="0.016 0.03 0.03"/></geometry></collision>
  </link>
  <!-- index finger -->
  <link name="index_base">
    <!-- base joint housing: cylinder of 29 mm diameter along the lateral axis -->
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.0145" length="0.04"/></geometry></collision>
  </link>
  <joint name="index_j0" type="revolute">
    <parent link="palm"/><child link="index_base"/>
    <origin xyz="-0.00192 0.1345 0.03907" rpy="0.10472 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.523599" upper="0.174533" effort="5" velocity="1"/>
  </joint>
  <link name="index_proximal">
    <collision><origin xyz="0 0.054 0" rpy="-1.5707963 0 0"/><geometry><capsule radius="0.0135" length="0.0927"/></geometry></collision>
  </link>
  <joint name="index_j1" type="revolute">
    <parent link="index_base"/><child link="index_proximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.349066" upper="1.500983" effort="5" velocity="1"/>
  </joint>
  <link name="index_medial">
    <collision><origin xyz="0 0.02 0" rpy="-1.5707963 0 0"/><geometry><capsule radius="0.0115" length="0.04"/></geometry></collision>
  </link>
  <joint name="index_j2" type="revolute">
    <parent link="index_proximal"/><child link="index_medial"/>
    <origin xyz="0 0.10035 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.745329" effort="5" velocity="1"/>
  </joint>
  <link name="index_distal">
    <collision><origin xyz="0 0.0178 0" rpy="-1.5707963 0 0"/><geometry><capsule radius="0.011" length="0.0356"/></geometry></collision>
  </link>
  <joint name="index_j3" type="revolute">
    <parent link="index_medial"/><child link="index_distal"/>
    <origin xyz="0 0.04 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.828407" effort="5" velocity="1"/>
    <mimic joint="index_j2" multiplier="1.0476" offset="0"/>
  </joint>
  <!-- middle finger -->
  <link name="middle_base">
    <!-- base joint housing: cylinder of 29 mm diameter along the lateral axis -->
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.0145" length="0.04"/></geometry></collision>
  </link>
  <joint name="middle_j0" type="revolute">
    <parent link="palm"/><child link="middle_base"/>
    <origin xyz="0 0.1345 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.523599" upper="0.523599" effort="5" velocity="1"/>
  </joint>
  <link name="middle_proximal">
    <collision><origin xyz="0 0.054 0" rpy="-1.5707963 0 0"/><geometry><capsule radius="0.0135" length="0.0927"/></geometry></collision>
  </link>
  <joint name="middle_j1" type="revolute">
    <parent link="middle_base"/><child link="middle_proximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.349066" upper="1.500983" effort="5" velocity="1"/>
  </joint>
  <link name="middle_medial">
    <collision><origin xyz="0 0.02 0" rpy="-1.5707963 0 0"/><geometry><capsule radius="0.0115" length="0.04"/></geometry></collision>
  </link>
  <joint name="middle_j2" type="revolute">
    <parent link="middle_proximal"/><child link="middle_medial"/>
    <origin xyz="0 0.10035 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.745329" effort="5" velocity="1"/>
  </joint>
  <link name="middle_distal">
    <collision><origin xyz="0 0.0178 0" rpy="-1.5707963 0 0"/><geometry><capsule radius="0.011" length="0.0356"/></geometry></collision>
  </link>
  <joint name="middle_j3" type="revolute">
    <parent link="middle_medial"/><child link="middle_distal"/>
    <origin xyz="0 0.04 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.828407" effort="5" velocity="1"/>
    <mimic joint="middle_j2" multiplier="1.0476" offset="0"/>
  </joint>
  <!-- ring finger -->
  <link name="ring_base">
    <!-- base joint housing: cylinder of 29 mm diameter along the lateral axis -->
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.0145" length="0.04"/></geometry></collision>
  </link>
  <joint name="ring_j0" type="revolute">
    <parent link="palm"/><child link="ring_base"/>
    <origin xyz="-0.00217 0.1345 -0.03907" rpy="-0.10472 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.174533" upper="0.523599" effort="5" velocity="1"/>
  </joint>
  <link name="ring_proximal">
    <collision><origin xyz="0 0.054 0" rpy="-1.5707963 0 0"/><geometry><capsule radius="0.0135" length="0.0927"/></geometry></collision>
  </link>
  <joint name="ring_j1" type="revolute">
    <parent link="ring_base"/><child link="ring_proximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.349066" upper="1.500983" effort="5" velocity="1"/>
  </joint>
  <link name="ring_medial">
    <collision><origin xyz="0 0.02 0" rpy="-1.5707963 0 0"/><geometry><capsule radius="0.0115" length="0.04"/></geometry></collision>
  </link>
  <joint name="ring_j2" type="revolute">
    <parent link="ring_proximal"/><child link="ring_medial"/>
    <origin xyz="0 0.10035 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.745329" effort="5" velocity="1"/>
  </joint>
  <link name="ring_distal">
    <collision><origin xyz="0 0.0178 0" rpy="-1.5707963 0 0"/><geometry><capsule radius="0.011" length="0.0356"/></geometry></collision>
  </link>
  <joint name="ring_j3" type="revolute">
    <parent link="ring_medial"/><child link="ring_distal"/>
    <origin xyz="0 0.04 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.828407" effort="5" velocity="1"/>
    <mimic joint="ring_j2" multiplier="1.0476" offset="0"/>
  </joint>
  <!-- thumb finger -->
  <link name="thumb_base">
    <!-- base joint housing: cylinder of 29 mm diameter along the lateral axis -->
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.0145" length="0.04"/></geometry></collision>
  </link>
  <joint name="thumb_j0" type="revolute">
    <parent link="palm"/><child link="thumb_base"/>
    <origin xyz="-0.04455 0.0265 0.01985" rpy="3.14159 0 -1.5708"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.523599" upper="0.523599" effort="5" velocity="1"/>
  </joint>
  <link name="thumb_proximal">
    <collision><origin xyz="0 0.054 0" rpy="-1.5707963 0 0"/><geometry><capsule radius="0.0135" length="0.0927"/></geometry></collision>
  </link>
  <joint name="thumb_j1" type="revolute">
    <parent link="thumb_base"/><child link="thumb_proximal"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.349066" upper="1.500983" effort="5" velocity="1"/>
  </joint>
  <link name="thumb_medial">
    <collision><origin xyz="0 0.02 0" rpy="-1.5707963 0 0"/><geometry><capsule radius="0.0115" length="0.04"/></geometry></collision>
  </link>
  <joint name="thumb_j2" type="revolute">
    <parent link="thumb_proximal"/><child link="thumb_medial"/>
    <origin xyz="0 0.10035 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.745329" effort="5" velocity="1"/>
  </joint>
  <link name="thumb_distal">
    <collision><origin xyz="0 0.0178 0" rpy="-1.5707963 0 0"/><geometry><capsule radius="0.011" length="0.0356"/></geometry></collision>
  </link>
  <joint name="thumb_j3" type="revolute">
    <parent link="thumb_medial"/><child link="thumb_distal"/>
    <origin xyz="0 0.04 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.828407" effort="5" velocity="1"/>
    <mimic joint="thumb_j2" multiplier="1.0476" offset="0"/>
  </joint>
</robot>
