<!--
  The servo with motor electrical lag (the electrical state of the paper's Eq. 1 kept):

    tau_e T' = u - T,   J x'' = T - F(x') - T_L.

  MuJoCo's own element does the lag: a general actuator with dyntype="filter" whose activation is
  the motor torque T (dynprm = tau_e = L / R, s) and whose force is that activation (gain 1).
  smc_mujoco.sim.variants.mujoco sets tau_e, J and the friction at run time; the file supplies the
  structure and the names it looks for: the hinge "hinge" on the body "load" and the actuator "motor".
-->
<mujoco model="servo_lag">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="4e-5" integrator="RK4" gravity="0 0 0">
    <flag contact="disable" constraint="disable"/>
  </option>
  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1"/>
    <body name="load">
      <inertial pos="0 0 0" mass="1" diaginertia="0.2 0.2 0.2"/>
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <geom name="arm" type="capsule" fromto="0 0 0 0 0 -0.25" size="0.012" rgba="0.9 0.6 0.2 1"
            contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <general name="motor" joint="hinge" dyntype="filter" dynprm="0.002" gainprm="1" biastype="none"/>
  </actuator>
</mujoco>
