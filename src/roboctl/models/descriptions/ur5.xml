<!--
  Universal Robots UR5 (CB series), 6 DOF, for roboctl.

  Source: UniversalRobots/Universal_Robots_ROS2_Description, commit 2221ec0f,
  config/ur5/physical_parameters.yaml and config/ur5/joint_limits.yaml.
  Kinematics: UR's standard DH table, d1 = 0.089159, a2 = -0.425, a3 = -0.39225, d4 = 0.10915,
  d5 = 0.09465, d6 = 0.0823 m, alpha = [pi/2, 0, 0, pi/2, -pi/2, 0].
  Masses [3.7, 8.393, 2.33, 1.219, 1.219, 0.1879] kg and centres of mass in UR's DH frames
  [0, -0.02561, 0.00193], [0.2125, 0, 0.11336], [0.15, 0, 0.0265], [0, -0.0018, 0.01634],
  [0, 0.0018, 0.01634], [0, 0, -0.001159] m.
  APPROXIMATION: UR publishes no identified inertia tensors (the yaml's are cylinder
  approximations). roboctl models each link as a solid cylinder about its CoM, axis in DH frame
  i along y, x, x, y, y, z, radius [0.06, 0.06, 0.05, 0.045, 0.045, 0.0375] m and length
  [0.15, 0.425, 0.39225, 0.12, 0.12, 0.0345] m.
  No armature is published; it is zero here.

  Body i's frame is the joint-i frame, i.e. DH frame i-1 turned by q_i: body i sits at
  Tz(d(i-1)) Tx(a(i-1)) Rx(alpha(i-1)) in body i-1, and link i's inertial data (given in DH
  frame i) are placed by Tz(d_i) Tx(a_i) Rx(alpha_i): pos = (a_i, 0, d_i) + Rx(alpha_i) c_i.
-->
<mujoco model="ur5">
  <compiler angle="radian" autolimits="true"/>
  <option gravity="0 0 -9.81" timestep="0.001" integrator="implicitfast"/>
  <default>
    <joint type="hinge" axis="0 0 1" range="-6.283185307179586 6.283185307179586" damping="0"/>
  </default>
  <worldbody>
    <body name="shoulder_link">
      <inertial mass="3.7" pos="0 -0.00193 0.063549" quat="1 1 0 0"
          diaginertia="0.0102675 0.00666 0.0102675"/>
      <joint name="shoulder_pan_joint"/>
      <body name="upper_arm_link" pos="0 0 0.089159" quat="1 1 0 0">
        <inertial mass="8.393" pos="-0.2125 0 0.11336"
            diaginertia="0.0151074 0.133886 0.133886"/>
        <joint name="shoulder_lift_joint"/>
        <body name="forearm_link" pos="-0.425 0 0">
          <inertial mass="2.33" pos="-0.24225 0 0.0265"
              diaginertia="0.0029125 0.0313307 0.0313307"/>
          <joint name="elbow_joint"/>
          <body name="wrist_1_link" pos="-0.39225 0 0">
            <inertial mass="1.219" pos="0 -0.01634 0.10735" quat="1 1 0 0"
                diaginertia="0.00207992 0.00123424 0.00207992"/>
            <joint name="wrist_1_joint"/>
            <body name="wrist_2_link" pos="0 0 0.10915" quat="1 1 0 0">
              <inertial mass="1.219" pos="0 0.01634 0.09285" quat="1 -1 0 0"
                  diaginertia="0.00207992 0.00123424 0.00207992"/>
              <joint name="wrist_2_joint"/>
              <body name="wrist_3_link" pos="0 0 0.09465" quat="1 -1 0 0">
                <inertial mass="0.1879" pos="0 0 0.081141"
                    diaginertia="8.46959e-05 8.46959e-05 0.000132117"/>
                <joint name="wrist_3_joint"/>
                <!-- Flange: DH frame 6. -->
                <site name="tool" pos="0 0 0.0823"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
