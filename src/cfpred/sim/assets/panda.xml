<!--
  Franka Emika Panda arm with hand, written for cfpred in primitive geometry (capsules, cylinders, boxes).

  The robot knows nothing of the task: a scene includes it (see cfpred.sim.scene) and attaches the tool.

  Sources of the figures:
  * Joint origins: franka_ros, franka_description/robots/panda_arm.xacro (equivalently the modified
    DH table of the Franka Control Interface documentation): d1 = 0.333, d3 = 0.316, a4 = 0.0825,
    a5 = -0.0825, d5 = 0.384, a7 = 0.088, flange d = 0.107; hand rotated -45 deg about the flange z axis;
    TCP 0.1034 m from the flange along z (FCI documentation, "NE_T_EE" default).
  * Joint position limits: Franka Control Interface documentation, "Robot and interface specifications".
  * Link masses, centres of mass and inertias: franka_ros franka_description/robots/common/inertial.yaml,
    identified by Gaz, Cognetti, Oliva, Robuffo Giordano and De Luca, "Dynamic Identification of the
    Franka Emika Panda Robot With Retrieval of Feasible Parameters Using Penalty-Based Optimization",
    IEEE RA-L 2019. fullinertia is Ixx Iyy Izz Ixy Ixz Iyz (MuJoCo's order).
  * Joint velocity limits (2.175 / 2.61 rad/s) and torque limits (87 / 12 Nm) are enforced by the env
    and the actuators below, from the same FCI specification page.

  Fingers are fixed: the hand is always closed on the grasped peg; the gap between the finger pads is
  set by the scene (cfpred.sim.scene) to the peg's width.
-->
<mujoco model="panda">
  <compiler angle="radian" autolimits="true"/>

  <default>
    <default class="panda">
      <joint axis="0 0 1" armature="0.1" damping="1" range="-2.8973 2.8973"/>
      <geom type="capsule" size="0.055" rgba="0.93 0.93 0.93 1" contype="2" conaffinity="1"
            solref="0.005 1" solimp="0.95 0.99 0.001"/>
      <default class="housing">
        <geom type="cylinder" size="0.06 0.055" rgba="0.25 0.25 0.25 1"/>
      </default>
      <!-- Velocity servo: force = kv * (ctrl - qvel), gravity compensation routed through the actuator
           so that both together respect the torque limit, as the robot's own joint controller does. -->
      <velocity kv="200" forcerange="-87 87" ctrlrange="-2.175 2.175"/>
      <default class="wrist">
        <joint armature="0.05" damping="0.5"/>
        <velocity kv="20" forcerange="-12 12" ctrlrange="-2.61 2.61"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="link0" childclass="panda" gravcomp="1">
      <inertial mass="0.629769" pos="-0.041018 -0.00014 0.049974"
                fullinertia="0.00315 0.00388 0.004285 8.2904e-7 0.00015 8.2299e-6"/>
      <geom name="link0_base" type="cylinder" size="0.09 0.05" pos="0 0 0.05" rgba="0.25 0.25 0.25 1"/>
      <geom name="link0_column" fromto="0 0 0.05 0 0 0.2"/>
      <body name="link1" pos="0 0 0.333" gravcomp="1">
        <inertial mass="4.970684" pos="0.003875 0.002081 -0.04762"
                  fullinertia="0.70337 0.70661 0.0091170 -0.00013900 0.0067720 0.019169"/>
        <joint name="joint1" actuatorgravcomp="true"/>
        <geom name="link1_housing" class="housing"/>
        <geom name="link1_body" fromto="0 0 -0.13 0 0 0"/>
        <body name="link2" quat="1 -1 0 0" gravcomp="1">
          <inertial mass="0.646926" pos="-0.003141 -0.02872 0.003495"
                    fullinertia="0.0079620 2.8110e-2 2.5995e-2 -3.925e-3 1.0254e-2 7.04e-4"/>
          <joint name="joint2" range="-1.7628 1.7628" actuatorgravcomp="true"/>
          <geom name="link2_housing" class="housing"/>
          <geom name="link2_body" fromto="0 0 0 0 -0.316 0"/>
          <body name="link3" pos="0 -0.316 0" quat="1 1 0 0" gravcomp="1">
            <inertial mass="3.228604" pos="2.7518e-2 3.9252e-2 -6.6502e-2"
                      fullinertia="3.7242e-2 3.6155e-2 1.083e-2 -4.761e-3 -1.1396e-2 -1.2805e-2"/>
            <joint name="joint3" actuatorgravcomp="true"/>
            <geom name="link3_housing" class="housing"/>
            <geom name="link3_body" fromto="0 0 0 0.0825 0 0"/>
            <body name="link4" pos="0.0825 0 0" quat="1 1 0 0" gravcomp="1">
              <inertial mass="3.587895" pos="-5.317e-2 1.04419e-1 2.7454e-2"
                        fullinertia="2.5853e-2 1.9552e-2 2.8323e-2 7.796e-3 -1.332e-3 8.641e-3"/>
              <joint name="joint4" range="-3.0718 -0.0698" actuatorgravcomp="true"/>
              <geom name="link4_housing" class="housing"/>
              <geom name="link4_body" fromto="0 0 0 -0.0825 0.384 0" size="0.05"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="1 -1 0 0" gravcomp="1">
                <inertial mass="1.225946" pos="-1.1953e-2 4.1065e-2 -3.8437e-2"
                          fullinertia="3.5549e-2 2.9474e-2 8.627e-3 -2.117e-3 -4.037e-3 2.29e-4"/>
                <joint name="joint5" class="wrist" actuatorgravcomp="true"/>
                <geom name="link5_housing" class="housing" size="0.05 0.05"/>
                <body name="link6" quat="1 1 0 0" gravcomp="1">
                  <inertial mass="1.666555" pos="6.0149e-2 -1.4117e-2 -1.0517e-2"
                            fullinertia="1.964e-3 4.354e-3 5.433e-3 1.09e-4 -1.158e-3 3.41e-4"/>
                  <joint name="joint6" class="wrist" range="-0.0175 3.7525" actuatorgravcomp="true"/>
                  <geom name="link6_housing" class="housing" size="0.05 0.05"/>
                  <geom name="link6_body" fromto="0 0 0 0.088 0 0" size="0.045"/>
                  <body name="link7" pos="0.088 0 0" quat="1 1 0 0" gravcomp="1">
                    <inertial mass="7.35522e-01" pos="1.0517e-2 -4.252e-3 6.1597e-2"
                              fullinertia="1.2516e-2 1.0027e-2 4.815e-3 -4.28e-4 -1.196e-3 -7.41e-4"/>
                    <joint name="joint7" class="wrist" actuatorgravcomp="true"/>
                    <geom name="link7_flange" type="cylinder" size="0.045 0.03" pos="0 0 0.077"
                          rgba="0.25 0.25 0.25 1"/>
                    <body name="hand" pos="0 0 0.107" quat="0.9238795 0 0 -0.3826834" gravcomp="1">
                      <inertial mass="0.73" pos="-0.01 0 0.03" diaginertia="0.001 0.0025 0.0017"/>
                      <geom name="hand_palm" type="box" size="0.03 0.1 0.025" pos="0 0 0.033"/>
                      <geom name="left_finger" type="box" size="0.01 0.008 0.0225" pos="0 0.018 0.0809"
                            rgba="0.25 0.25 0.25 1"/>
                      <geom name="right_finger" type="box" size="0.01 0.008 0.0225" pos="0 -0.018 0.0809"
                            rgba="0.25 0.25 0.25 1"/>
                      <geom name="camera_mount" type="box" size="0.012 0.03 0.012" pos="0.045 0 0.05"
                            rgba="0.1 0.1 0.1 1"/>
                      <!-- Eye-in-hand camera beside the palm, looking along the approach axis (+z of the
                           hand) and tilted 23.4 deg toward it, at the point 0.2 m ahead of the flange
                           where the peg tip and the hole meet. MuJoCo cameras look along their -z. -->
                      <camera name="eye_in_hand" pos="0.065 0 0.05" xyaxes="0 1 0 0.9175 0 0.3976"
                              fovy="75"/>
                      <!-- Franka's default end-effector frame (TCP), 0.1034 m from the flange. -->
                      <site name="ee" pos="0 0 0.1034" size="0.005" rgba="1 0 0 1" group="4"/>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <velocity name="joint1" joint="joint1" class="panda"/>
    <velocity name="joint2" joint="joint2" class="panda"/>
    <velocity name="joint3" joint="joint3" class="panda"/>
    <velocity name="joint4" joint="joint4" class="panda"/>
    <velocity name="joint5" joint="joint5" class="wrist"/>
    <velocity name="joint6" joint="joint6" class="wrist"/>
    <velocity name="joint7" joint="joint7" class="wrist"/>
  </actuator>

  <keyframe>
    <!-- Franka's "ready" pose (franka_ros move_to_start): hand pointing down above the table. -->
    <key name="ready" qpos="0 -0.785398 0 -2.356194 0 1.570796 0.785398"/>
  </keyframe>
</mujoco>
