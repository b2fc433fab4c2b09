<!--
  SMASV hull (Cui et al. 2023, JMSE 11:1554): L 116 m, B 18 m, T 5.4 m, 3-DOF Fossen ship.
  This file describes only the hull; scene.xml adds water, light and cameras. Where every
  number comes from: README.md beside this file. Frames: x forward, y port, z up (MuJoCo body);
  the Fossen body frame (u fwd, v stbd, r stbd) is rebuilt in smasv_mj/sim.
  smasv_mj/scene/hull.py reads this file, prefixes every name with "<ship>/" and places it.
  Classes are not used on purpose: hull.py inlines the hull into other scenes, so every
  attribute is written on its element.
-->
<mujoco model="smasv">
  <compiler angle="radian"/>
  <worldbody>
    <body name="hull" pos="0 0 0">
      <freejoint name="root"/>
      <!-- m = rho Cb L B T (Cb 0.6); Izz = m (0.25 L)^2; Ixx = m (0.35 B)^2; Iyy = Izz.
           CoG at the body origin (x_g = 0) = Fossen's CO, midships on the waterline. -->
      <inertial pos="0 0 0" mass="6934248.0" diaginertia="275220303.12 5831702568.0 5831702568.0"/>
      <!-- collision: one box, keel (-T) to deck (+4 m freeboard). contype 2 = "ship",
           conaffinity 3 = touches ships (bit 2) and static obstacles (bit 1). -->
      <geom name="hull" type="box" size="58 9 4.7" pos="0 0 -0.7" contype="2" conaffinity="3"
            condim="3" friction="0.3 0.005 0.0001" group="3" rgba="0.2 0.3 0.5 0.4" mass="0"/>
      <!-- visual only (contype 0): hull shell, bow taper, superstructure -->
      <geom name="shell" type="box" size="46 9 4.7" pos="-12 0 -0.7" contype="0" conaffinity="0"
            group="2" rgba="0.15 0.2 0.3 1" mass="0"/>
      <geom name="bow" type="cylinder" size="9 4.7" pos="34 0 -0.7" contype="0" conaffinity="0"
            group="2" rgba="0.15 0.2 0.3 1" mass="0"/>
      <geom name="bridge" type="box" size="6 7 4" pos="-42 0 8" contype="0" conaffinity="0"
            group="2" rgba="0.9 0.9 0.9 1" mass="0"/>
      <!-- 24 lidar beams (site +z is the beam): rf_00 ahead, 15 deg apart, clockwise seen from
           above (rf_06 to starboard = body -y), 2 m above the waterline. -->
      <site name="rf_00" pos="0 0 2" zaxis="1 0 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_01" pos="0 0 2" zaxis="0.965925826 -0.258819045 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_02" pos="0 0 2" zaxis="0.866025404 -0.5 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_03" pos="0 0 2" zaxis="0.707106781 -0.707106781 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_04" pos="0 0 2" zaxis="0.5 -0.866025404 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_05" pos="0 0 2" zaxis="0.258819045 -0.965925826 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_06" pos="0 0 2" zaxis="0 -1 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_07" pos="0 0 2" zaxis="-0.258819045 -0.965925826 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_08" pos="0 0 2" zaxis="-0.5 -0.866025404 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_09" pos="0 0 2" zaxis="-0.707106781 -0.707106781 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_10" pos="0 0 2" zaxis="-0.866025404 -0.5 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_11" pos="0 0 2" zaxis="-0.965925826 -0.258819045 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_12" pos="0 0 2" zaxis="-1 0 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_13" pos="0 0 2" zaxis="-0.965925826 0.258819045 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_14" pos="0 0 2" zaxis="-0.866025404 0.5 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_15" pos="0 0 2" zaxis="-0.707106781 0.707106781 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_16" pos="0 0 2" zaxis="-0.5 0.866025404 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_17" pos="0 0 2" zaxis="-0.258819045 0.965925826 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_18" pos="0 0 2" zaxis="0 1 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_19" pos="0 0 2" zaxis="0.258819045 0.965925826 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_20" pos="0 0 2" zaxis="0.5 0.866025404 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_21" pos="0 0 2" zaxis="0.707106781 0.707106781 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_22" pos="0 0 2" zaxis="0.866025404 0.5 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rf_23" pos="0 0 2" zaxis="0.965925826 0.258819045 0" size="0.5" rgba="1 0.2 0.2 0" group="4"/>
      <site name="rudder" pos="-58 0 -2.7" size="0.5" group="4" rgba="1 1 0 0"/>
    </body>
  </worldbody>
  <actuator>
    <!-- Rudder state lives in mjData: ctrl[rudder_cmd] = commanded angle (rad, +stbd);
         act[rudder] = actual angle, integrated by MuJoCo from ctrl[rudder] (a rate in rad/s)
         that the hydrodynamics callback writes (steering gear). gear 0: no force on the body. -->
    <general name="rudder_cmd" joint="root" gear="0 0 0 0 0 0" ctrllimited="true"
             ctrlrange="-0.610865238 0.610865238" gainprm="0" biasprm="0"/>
    <general name="rudder" joint="root" gear="0 0 0 0 0 0" dyntype="integrator"
             ctrllimited="true" ctrlrange="-0.0436332313 0.0436332313" actlimited="true"
             actrange="-0.610865238 0.610865238" gainprm="0" biasprm="0"/>
    <!-- Propulsion state, the same way: ctrl[speed_cmd] = commanded speed through the water
         (m/s); act[thrust] = effective propeller thrust (N), integrated from ctrl[thrust]
         (N/s) that the callback writes (speed controller + engine response). -->
    <general name="speed_cmd" joint="root" gear="0 0 0 0 0 0" ctrllimited="false"
             gainprm="0" biasprm="0"/>
    <general name="thrust" joint="root" gear="0 0 0 0 0 0" dyntype="integrator"
             ctrllimited="false" actlimited="false" gainprm="0" biasprm="0"/>
  </actuator>
  <sensor>
    <!-- cutoff = radar radius 3.5 nm = 6482 m (paper Table 3); hull.py can change it -->
    <rangefinder name="rf_00" site="rf_00" cutoff="6482"/>
    <rangefinder name="rf_01" site="rf_01" cutoff="6482"/>
    <rangefinder name="rf_02" site="rf_02" cutoff="6482"/>
    <rangefinder name="rf_03" site="rf_03" cutoff="6482"/>
    <rangefinder name="rf_04" site="rf_04" cutoff="6482"/>
    <rangefinder name="rf_05" site="rf_05" cutoff="6482"/>
    <rangefinder name="rf_06" site="rf_06" cutoff="6482"/>
    <rangefinder name="rf_07" site="rf_07" cutoff="6482"/>
    <rangefinder name="rf_08" site="rf_08" cutoff="6482"/>
    <rangefinder name="rf_09" site="rf_09" cutoff="6482"/>
    <rangefinder name="rf_10" site="rf_10" cutoff="6482"/>
    <rangefinder name="rf_11" site="rf_11" cutoff="6482"/>
    <rangefinder name="rf_12" site="rf_12" cutoff="6482"/>
    <rangefinder name="rf_13" site="rf_13" cutoff="6482"/>
    <rangefinder name="rf_14" site="rf_14" cutoff="6482"/>
    <rangefinder name="rf_15" site="rf_15" cutoff="6482"/>
    <rangefinder name="rf_16" site="rf_16" cutoff="6482"/>
    <rangefinder name="rf_17" site="rf_17" cutoff="6482"/>
    <rangefinder name="rf_18" site="rf_18" cutoff="6482"/>
    <rangefinder name="rf_19" site="rf_19" cutoff="6482"/>
    <rangefinder name="rf_20" site="rf_20" cutoff="6482"/>
    <rangefinder name="rf_21" site="rf_21" cutoff="6482"/>
    <rangefinder name="rf_22" site="rf_22" cutoff="6482"/>
    <rangefinder name="rf_23" site="rf_23" cutoff="6482"/>
  </sensor>
</mujoco>
