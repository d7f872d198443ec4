<!--
  The servo with a load arm under gravity: a horizontal hinge and the load's centre of mass at a
  distance l below it, so the load torque depends on the angle (a hanging arm at x = 0):

    J x'' = u - F(x') - T_L0 - m g l sin x.

  MuJoCo's own gravity does the configuration-dependent part; the inertia about the hinge stays J
  (the inertia about the centre of mass is J - m l^2). As written: m = 2 kg, l = 0.1 m
  (m g l = 1.962 N m), J = 0.2 kg m^2.
-->
<mujoco model="servo_gravity">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="4e-5" integrator="RK4" gravity="0 0 -9.81">
    <flag contact="disable" constraint="disable"/>
  </option>
  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1"/>
    <body name="load">
      <inertial pos="0 0 -0.1" mass="2" diaginertia="0.18 0.18 0.18"/>
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <geom name="arm" type="capsule" fromto="0 0 0 0 0 -0.25" size="0.012" rgba="0.9 0.6 0.2 1"
            contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="motor" joint="hinge" gear="1"/>
  </actuator>
</mujoco>
