<!--
  The servo behind a gearbox: the motor's rotor (inertia J_r on the motor shaft) drives the load
  through a gear N, so the load sees the reflected inertia N^2 J_r and N times the motor torque:

    (J + N^2 J_r) x'' = N T - F(x') - T_L.

  MuJoCo's own elements do the work: the joint's armature (= N^2 J_r, kg m^2) adds to the mass
  matrix, the actuator's gear (= N) multiplies the motor torque. smc_mujoco.sim.variants.mujoco sets
  them at run time (as written: N = 10, J_r = 2e-4 kg m^2).
-->
<mujoco model="servo_geared">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="4e-5" integrator="RK4" gravity="0 0 0">
    <flag contact="disable" constraint="disable"/>
  </option>
  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1"/>
    <body name="load">
      <inertial pos="0 0 0" mass="1" diaginertia="0.2 0.2 0.2"/>
      <joint name="hinge" type="hinge" axis="0 1 0" armature="0.02"/>
      <geom name="arm" type="capsule" fromto="0 0 0 0 0 -0.25" size="0.012" rgba="0.9 0.6 0.2 1"
            contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <motor name="motor" joint="hinge" gear="10"/>
  </actuator>
</mujoco>
