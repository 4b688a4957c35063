<!--
  Horizontal two-link arm of Slotine and Li's adaptive-control example, for roboctl.

  Source: J.-J. E. Slotine and W. Li, "On the Adaptive Control of Robot Manipulators",
  IJRR 6(3), 1987; also Applied Nonlinear Control, Prentice Hall, 1991, Example 9.2:
  m1 = 1 kg, l1 = 1 m, lc1 = 0.5 m, I1 = 0.12 kg m^2 (link 1); the second link with its load
  is one rigid body of me = 2 kg, Ie = 0.25 kg m^2, whose CoM lies lce = 0.6 m from joint 2 at
  an angle delta_e = 30 deg below the link axis. The arm moves in a horizontal plane: no gravity.
  The closed form is H11 = a1 + 2 a3 cos q2 + 2 a4 sin q2, H12 = a2 + a3 cos q2 + a4 sin q2,
  H22 = a2, with a3 = me l1 lce cos(delta_e) and a4 = me l1 lce sin(delta_e).
  Only Izz enters the planar dynamics; Ixx = Iyy = 0.6 Izz are placeholders that keep the
  tensors physical. The tool frame 1 m along link 2 is roboctl's choice (not in the source).
-->
<mujoco model="planar2">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 0" timestep="0.001" integrator="implicitfast"/>
  <default>
    <joint type="hinge" axis="0 0 1" damping="0"/>
  </default>
  <worldbody>
    <body name="link1">
      <inertial mass="1" pos="0.5 0 0" diaginertia="0.072 0.072 0.12"/>
      <joint name="joint1"/>
      <body name="link2" pos="1 0 0">
        <inertial mass="2" pos="0.5196152422706632 -0.3 0" diaginertia="0.15 0.15 0.25"/>
        <joint name="joint2"/>
        <site name="tool" pos="1 0 0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
