<!--
  InvertedPendulum-v4: a cart on a rail carrying a hinged pole, written for the sindy toolkit from
  the model facts in docs/ENVS.md (compiled by MuJoCo 2.2.2).

  DOF 0 "slider": the cart slides along x on [-1, 1] m.
  DOF 1 "hinge":  the pole turns about y on [-90, 90] deg; positive angles tip it toward +x.
  Masses and inertias follow from the capsule geoms at the default density (1000 kg/m^3).
  No geom collides (contype 0), so the only constraints are the two joint limits.
  The motor pushes the cart with 100 N per unit of control, control clamped to [-3, 3].
-->
<mujoco model="inverted_pendulum">
  <compiler inertiafromgeom="true"/>
  <option timestep="0.02" integrator="RK4" gravity="0 0 -9.81"/>
  <size nstack="3000"/>

  <default>
    <joint damping="1" armature="0" limited="true"/>
    <geom contype="0" rgba="0.7 0.7 0 1"/>
    <motor ctrlrange="-3 3"/>
  </default>

  <worldbody>
    <!-- The rail is fixed to the world and has no effect on the dynamics. -->
    <geom name="rail" type="capsule" size="0.02 1" pos="0 0 0" quat="0.707 0 0.707 0"
          rgba="0.3 0.3 0.7 1"/>
    <body name="cart" pos="0 0 0">
      <joint name="slider" type="slide" axis="1 0 0" pos="0 0 0" range="-1 1"/>
      <!-- A capsule of radius 0.1 and half-length 0.1 turned onto the x axis. -->
      <geom name="cart" type="capsule" size="0.1 0.1" pos="0 0 0" quat="0.707 0 0.707 0"/>
      <body name="pole" pos="0 0 0">
        <joint name="hinge" type="hinge" axis="0 1 0" pos="0 0 0" range="-90 90"/>
        <!-- The 1 mm offset of the tip puts the centre of mass 0.5 mm off the hinge axis. -->
        <geom name="cpole" type="capsule" size="0.049 0.3" fromto="0 0 0 0.001 0 0.6"
              rgba="0 0.7 0.7 1"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="slide" joint="slider" gear="100" ctrllimited="true" ctrlrange="-3 3"/>
  </actuator>
</mujoco>
