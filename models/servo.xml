<!--
  The servo of the paper (Table 1, Eq. 26): a rotor on a hinge, driven by a motor torque u.

    J x'' = u - F(x') - T_L,   F = Stribeck friction of Eq. 27.

  As written, this file is the engine's "native" friction mode with the nominal plant:
  damping = sigma, frictionloss = Fc with a stiff friction solver (solreffriction at the
  smallest time constant MuJoCo allows, 2 timesteps; solimpfriction close to 1), so the rotor
  sticks instead of creeping. Open it in MuJoCo's viewer (python -m mujoco.viewer, or the
  simulate app) and drag the arm: it sticks until the torque exceeds Fc.

  smc_mujoco.mujoco_engine loads it with MjSpec and sets the physics of each plant at run
  time (J, sigma, friction, T_L, timestep, integrator); the file supplies the structure and the
  names it looks for: one hinge joint called "hinge" and one motor actuator called "motor"
  on it with gear 1.
-->
<mujoco model="servo">
  <compiler angle="radian" autolimits="true"/>

  <!-- RK4 with the callbacks evaluated at every stage is classical RK4 of the ODE; no gravity:
       the rotor turns about its own centre of mass. -->
  <option timestep="1e-5" integrator="RK4" gravity="0 0 0">
    <flag contact="disable"/>
  </option>

  <visual>
    <global azimuth="90" elevation="-60"/>
  </visual>

  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1"/>
    <geom name="base" type="cylinder" size="0.06 0.01" pos="0 0 -0.03" rgba="0.3 0.3 0.35 1"
          contype="0" conaffinity="0"/>
    <body name="rotor">
      <!-- Explicit inertial: J = 0.2 kg m^2 about every axis through the hinge (so about the hinge
           axis exactly); the geoms below are for the eye only and add no inertia. -->
      <inertial pos="0 0 0" mass="1" diaginertia="0.2 0.2 0.2"/>
      <joint name="hinge" type="hinge" axis="0 0 1" damping="0.65" frictionloss="16.69"
             solreffriction="0.00002 1" solimpfriction="0.9999 0.9999 0.001 0.5 2"/>
      <geom name="hub" type="cylinder" size="0.03 0.015" rgba="0.8 0.5 0.1 1" contype="0" conaffinity="0"/>
      <geom name="arm" type="capsule" fromto="0 0 0 0.25 0 0" size="0.012" rgba="0.9 0.6 0.2 1"
            contype="0" conaffinity="0"/>
    </body>
  </worldbody>

  <actuator>
    <motor name="motor" joint="hinge" gear="1"/>
  </actuator>
</mujoco>
