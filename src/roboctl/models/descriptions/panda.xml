<!--
  Franka Emika Panda arm (7 DOF, no hand), for roboctl.

  Source (inertial parameters): Gaz, Cognetti, Oliva, Robuffo Giordano, De Luca, "Dynamic Identification
  of the Franka Emika Panda Robot With Retrieval of Feasible Parameters Using
  Penalty-Based Optimization", IEEE RA-L 4(4), 2019, Tables VIII (mass, CoM) and IX (inertia
  about the CoM in link-frame orientation); repository marcocognetti/FrankaEmikaPandaDynModel
  at commit 24d85ce4. Link 1's CoM z does not enter the dynamics ("don't care" in the paper);
  -0.04762 m is taken from MuJoCo Menagerie.
  Kinematics: Craig modified DH (matlab/utils/Load_Franka_DH.m); body frames are the DH frames,
  written as in MuJoCo Menagerie franka_emika_panda/panda.xml (commit 1b428b08).
  Joint position limits: Gaz et al. (as in libfranka).
  Armature 0.1 kg·m² per joint: MuJoCo Menagerie's value (reflected rotor inertia); it is not
  identified by Gaz et al. Menagerie's joint damping is replaced by roboctl's friction models.
  fullinertia order is MuJoCo's: Ixx Iyy Izz Ixy Ixz Iyz.
-->
<mujoco model="panda">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 -9.81" timestep="0.001" integrator="implicitfast"/>
  <default>
    <joint type="hinge" axis="0 0 1" armature="0.1" damping="0"/>
  </default>
  <worldbody>
    <body name="link1" pos="0 0 0.333">
      <inertial mass="4.970684" pos="3.875e-3 2.081e-3 -0.04762"
          fullinertia="0.70337 0.70661 9.117e-3 -1.39e-4 6.772e-3 1.9169e-2"/>
      <joint name="joint1" range="-2.8973 2.8973"/>
      <body name="link2" quat="1 -1 0 0">
        <inertial mass="0.646926" pos="-3.141e-3 -2.872e-2 3.495e-3"
            fullinertia="7.962e-3 2.811e-2 2.5995e-2 -3.925e-3 1.0254e-2 7.04e-4"/>
        <joint name="joint2" range="-1.7628 1.7628"/>
        <body name="link3" pos="0 -0.316 0" quat="1 1 0 0">
          <inertial mass="3.228604" pos="2.7518e-2 3.9252e-2 -6.6502e-2"
              fullinertia="3.7242e-2 3.6155e-2 1.083e-2 -4.761e-3 -1.1396e-2 -1.2805e-2"/>
          <joint name="joint3" range="-2.8973 2.8973"/>
          <body name="link4" pos="0.0825 0 0" quat="1 1 0 0">
            <inertial mass="3.587895" pos="-5.317e-2 1.04419e-1 2.7454e-2"
                fullinertia="2.5853e-2 1.9552e-2 2.8323e-2 7.796e-3 -1.332e-3 8.641e-3"/>
            <joint name="joint4" range="-3.0718 -0.0698"/>
            <body name="link5" pos="-0.0825 0.384 0" quat="1 -1 0 0">
              <inertial mass="1.225946" pos="-1.1953e-2 4.1065e-2 -3.8437e-2"
                  fullinertia="3.5549e-2 2.9474e-2 8.627e-3 -2.117e-3 -4.037e-3 2.29e-4"/>
              <joint name="joint5" range="-2.8973 2.8973"/>
              <body name="link6" quat="1 1 0 0">
                <inertial mass="1.666555" pos="6.0149e-2 -1.4117e-2 -1.0517e-2"
                    fullinertia="1.964e-3 4.354e-3 5.433e-3 1.09e-4 -1.158e-3 3.41e-4"/>
                <joint name="joint6" range="-0.0175 3.7525"/>
                <body name="link7" pos="0.088 0 0" quat="1 1 0 0">
                  <inertial mass="0.735522" pos="1.0517e-2 -4.252e-3 6.1597e-2"
                      fullinertia="1.2516e-2 1.0027e-2 4.815e-3 -4.28e-4 -1.196e-3 -7.41e-4"/>
                  <joint name="joint7" range="-2.8973 2.8973"/>
                  <!-- Flange: modified-DH frame 8, d = 0.107 m. -->
                  <site name="tool" pos="0 0 0.107"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
