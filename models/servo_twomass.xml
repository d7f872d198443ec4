<!--
  A two-mass drive: the motor body and the load body on coaxial hinges joined by a torsional
  spring-damper (the shaft):

    J_m x_m'' = T - K (x_m - x) - D (x_m' - x'),   J_l x'' = K (x_m - x) + D (x_m' - x') - F(x') - T_L.

  The hinge "hinge" turns the motor body "rotor" against the world (x_m); the hinge "shaft" turns
  the load body "load" against the motor (x - x_m), and MuJoCo's own joint stiffness (K, N m/rad)
  and damping (D, N m s/rad) on it are the shaft. The motor acts on "hinge". As written:
  J_m = J_l = 0.1 kg m^2, K = 2000 N m/rad, D = 0.5 N m s/rad.
-->
<mujoco model="servo_twomass">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="4e-5" integrator="RK4" gravity="0 0 0">
    <flag contact="disable" constraint="disable"/>
  </option>
  <worldbody>
    <light pos="0 0 1.5" dir="0 0 -1"/>
    <body name="rotor">
      <inertial pos="0 0 0" mass="1" diaginertia="0.1 0.1 0.1"/>
      <joint name="hinge" type="hinge" axis="0 1 0"/>
      <geom name="hub" type="cylinder" size="0.03 0.015" zaxis="0 1 0" rgba="0.3 0.5 0.8 1"
            contype="0" conaffinity="0"/>
      <body name="load" pos="0 0.1 0">
        <inertial pos="0 0 0" mass="1" diaginertia="0.1 0.1 0.1"/>
        <joint name="shaft" type="hinge" axis="0 1 0" stiffness="2000" damping="0.5"/>
        <geom name="arm" type="capsule" fromto="0 0 0 0 0 -0.25" size="0.012" rgba="0.9 0.6 0.2 1"
              contype="0" conaffinity="0"/>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="motor" joint="hinge" gear="1"/>
  </actuator>
</mujoco>
