<!--
  Rethink Robotics Baxter for MuJoCo (and Pinocchio's MJCF reader), written for taskctl.

  Kinematic and inertial values from the Rethink Robotics baxter_description URDF, BSD
  (Copyright (c) 2013-2015, Rethink Robotics, all rights reserved; redistribution permitted under the
  BSD 3-clause licence, see the LICENSE next to the official URDF).

  Bodies carry the URDF link names and frames; joints carry the URDF joint names, axes, limits and damping.
  Inertials are the URDF's: mass, centre of mass, and the inertia tensor rotated from the URDF inertial frame
  into the body frame (fullinertia); the zero-inertia left/right_gripper tip links get 1e-10 kg·m².
  Not carried over: the 0.1 g placeholder links (itb, camera, range, accelerometer, visual and collision helper
  links; their geometry is merged into the parent body), head_pan (fixed at 0 here), the gripper finger slides
  (fixed at 0) and meshes (primitive shapes stand in). Velocity limits live in robots/baxter/limits.py.
  The base frame (URDF "base", identical to "torso") is the world frame; the floor is 0.93 m below it.

  Simulation choices (not in the URDF): arm bodies are gravity compensated (gravcomp, as Baxter's own controller
  does); position servos on the 14 arm joints, force-limited to the URDF efforts, with gains that give a damping
  ratio near 1 at the neutral pose (kp/kv: shoulders 2000/150, elbows 1200/60, w0 w1 400/12, w2 200/6); 0.01
  kg·m² armature stands in for rotor inertia.
  Collisions (contype = a group bit, conaffinity = the groups it collides with): base bodies (torso, head,
  screen, pedestal) 1; per arm, upper arm (upper/lower shoulder, upper elbow) 2 | 16, forearm (lower elbow,
  upper/lower forearm) 4 | 32, hand (wrist to finger tips) 8 | 64 for left | right. Every arm geom collides
  with the floor (127), the base bodies and the other arm; the hand also with its own upper arm. The other
  pairs within an arm are left out: their primitive shapes overlap at the joints (e.g. lower elbow and lower
  forearm by 46 mm at every configuration), which the URDF's meshes do not, and so are the shoulders on the
  torso they stand on (the contact excludes). These are the pairs of robots/baxter/collision.py.
-->
<mujoco model="baxter">
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.002" integrator="implicitfast"/>

  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.4 0.4 0.4" specular="0 0 0"/>
  </visual>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.65 0.8" rgb2="0.95 0.95 0.97" width="256"
             height="256"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.82 0.8" rgb2="0.7 0.7 0.68" width="512"
             height="512"/>
    <material name="floor" texture="grid" texrepeat="8 8" reflectance="0.05"/>
  </asset>

  <default>
    <default class="arm">
      <joint armature="0.01"/>
    </default>
    <geom group="1"/>
    <default class="red">
      <geom rgba="0.62 0.08 0.08 1"/>
    </default>
    <default class="black">
      <geom rgba="0.12 0.12 0.12 1"/>
    </default>
    <default class="grey">
      <geom rgba="0.45 0.45 0.47 1"/>
    </default>
    <default class="steel">
      <geom rgba="0.7 0.7 0.72 1"/>
    </default>
    <default class="screen">
      <geom rgba="0.85 0.55 0.1 1"/>
    </default>
  </default>

  <worldbody>
    <light name="key" pos="2 -1.5 3" dir="-0.55 0.4 -0.75" diffuse="0.7 0.7 0.7"/>
    <light name="fill" pos="-1.5 1.5 2.5" dir="0.45 -0.45 -0.75" diffuse="0.35 0.35 0.35"/>
    <geom name="floor" type="plane" size="4 4 0.05" pos="0 0 -0.93" material="floor" contype="0" conaffinity="127"
          group="0"/>
    <camera name="front" pos="3.0 -1.3 0.75" xyaxes="0.397 0.918 0 -0.173 0.075 0.982"/>
    <body name="torso">
      <inertial mass="35.336455" pos="0 0 0" fullinertia="1.849155 1.662671 0.802239 -0.000354 -0.154188 0.003292"/>
      <geom contype="1" conaffinity="126" class="black" type="box" size="0.15 0.165 0.33" pos="-0.075 0 0.29"/>
      <geom contype="1" conaffinity="126" class="red" type="box" size="0.02 0.14 0.22" pos="0.08 0 0.27"/>
      <geom contype="1" conaffinity="126" class="black" type="cylinder" size="0.045 0.04" pos="0.06 0 0.65"/>
      <geom contype="1" conaffinity="126" class="black" type="cylinder" size="0.085 0.005" pos="0.06 0 0.82653"/>
      <body name="head" pos="0.06 0 0.686">
        <inertial mass="0.547767" pos="0 0 0" fullinertia="0.004641 0.003295 0.003415 0.000159 0.000242 -0.001324"/>
        <geom contype="1" conaffinity="126" class="black" type="sphere" size="0.075" pos="0.02 0 0.06"/>
        <body name="screen" pos="0.1227 0 0" quat="0.453098527186 0.542864370414 0.542864370411 0.453098527183">
          <inertial mass="0.440171" pos="0 0 0" fullinertia="0.004006 0.0028 0.001509 0.00023 2e-06 2.9e-05"/>
          <geom contype="1" conaffinity="126" class="screen" type="box" size="0.109 0.08 0.012" pos="0 -0.016 0" quat="0.991444861374 0.13052619222 0 0"/>
        </body>
      </body>
      <body name="left_arm_mount" pos="0.024645 0.219645 0.118588" quat="0.923879181092 0 0 0.382684280765">
        <inertial mass="0.0001" pos="0 0 0" fullinertia="1e-08 1e-08 1e-08 0 0 0"/>
        <body name="left_upper_shoulder" pos="0.055695 0 0.011038" gravcomp="1">
          <inertial mass="5.70044" pos="0.01783 0.00086 0.19127" fullinertia="0.04709102262 0.03766976455 0.03595988478 0.00012787556 0.00614870039 0.00078086899"/>
          <joint name="left_s0" class="arm" axis="0 0 1" range="-1.70167993878 1.70167993878" damping="0.7"/>
          <geom contype="2" conaffinity="121" class="red" type="cylinder" size="0.06 0.1361" pos="0 0 0.1361"/>
          <body name="left_lower_shoulder" pos="0.069 0 0.27035" quat="0.707106781188 -0.707106781185 0 0" gravcomp="1">
            <inertial mass="3.22698" pos="0.06845 0.00269 -0.00529" fullinertia="0.01175209419 0.0278859752 0.02078749298 -0.00030096398 0.00207675762 -0.00018821993"/>
            <joint name="left_s1" class="arm" axis="0 0 1" range="-2.147 1.047" damping="0.7"/>
            <geom contype="2" conaffinity="121" class="black" type="cylinder" size="0.06 0.06"/>
            <geom contype="2" conaffinity="121" class="red" type="cylinder" size="0.06 0.1365" pos="0.2435 0 0" quat="0.500000000002 0.5 0.499999999998 0.5"/>
            <body name="left_upper_elbow" pos="0.102 0 0" quat="0.500000000002 0.5 0.499999999998 0.5" gravcomp="1">
              <inertial mass="4.31272" pos="-0.00276 0.00132 0.18086" fullinertia="0.02661733557 0.02844355207 0.01248008322 0.00029270634 0.00392189887 0.0010838933"/>
              <joint name="left_e0" class="arm" axis="0 0 1" range="-3.05417993878 3.05417993878" damping="0.7"/>
              <geom contype="2" conaffinity="121" class="red" type="cylinder" size="0.06 0.0535" pos="0 0 -0.0535"/>
              <body name="left_lower_elbow" pos="0.069 0 0.26242" quat="0.500000000002 -0.5 -0.5 -0.499999999998" gravcomp="1">
                <inertial mass="2.07206" pos="0.02611 0.00159 -0.01117" fullinertia="0.00711582686 0.01318227876 0.00926852064 0.00036036173 0.0007459496 -0.00019663418"/>
                <joint name="left_e1" class="arm" axis="0 0 1" range="-0.05 2.618" damping="0.7"/>
                <geom contype="4" conaffinity="113" class="black" type="cylinder" size="0.06 0.05"/>
                <geom contype="4" conaffinity="113" class="red" type="cylinder" size="0.06 0.136" pos="0.224 0 0" quat="0.500000000002 0.5 0.499999999998 0.5"/>
                <body name="left_upper_forearm" pos="0.10359 0 0" quat="0.500000000002 0.5 0.499999999998 0.5" gravcomp="1">
                  <inertial mass="2.24665" pos="-0.00168 0.0046 0.13952" fullinertia="0.01667742825 0.01675457264 0.0037463115 0.00018403705 0.00018657629 -0.00064732352"/>
                  <joint name="left_w0" class="arm" axis="0 0 1" range="-3.059 3.059" damping="0.7"/>
                  <geom contype="4" conaffinity="113" class="red" type="cylinder" size="0.06 0.044" pos="0 0 -0.044"/>
                  <body name="left_lower_forearm" pos="0.01 0 0.2707" quat="0.500000000002 -0.5 -0.5 -0.499999999998" gravcomp="1">
                    <inertial mass="1.60979" pos="0.06041 0.00697 0.006" fullinertia="0.00387607152 0.00700537914 0.0055275524 -0.00044384784 -0.00021115038 0.00015348067"/>
                    <joint name="left_w1" class="arm" axis="0 0 1" range="-1.57079632679 2.094" damping="0.7"/>
                    <geom contype="4" conaffinity="113" class="black" type="cylinder" size="0.06 0.05"/>
                    <body name="left_wrist" pos="0.115975 0 0" quat="0.500000000002 0.5 0.499999999998 0.5" gravcomp="1">
                      <inertial mass="0.35093" pos="0.00198 0.00125 0.01855" fullinertia="0.00025289155 0.0002688601 0.0003074118 5.75311e-06 -1.59345e-06 -5.19818e-06"/>
                      <joint name="left_w2" class="arm" axis="0 0 1" range="-3.059 3.059" damping="0.7"/>
                      <geom contype="8" conaffinity="115" class="black" type="cylinder" size="0.06 0.0825"/>
                      <body name="left_hand_link" pos="0 0 0.11355" gravcomp="1">
                        <inertial mass="0.19125" pos="0.01093 0.00042 -0.01532" fullinertia="0.00017588 0.00021166377 0.00023745397 1.47073e-06 2.43633e-05 1.72689e-06"/>
                        <geom contype="8" conaffinity="115" class="grey" type="cylinder" size="0.04 0.0232" pos="0 0 -0.0232"/>
                        <body name="left_gripper_base_link" pos="0 0 0.025" gravcomp="1">
                          <inertial mass="0.3" pos="0 0 0" fullinertia="2e-08 2e-08 3e-08 0 0 0"/>
                          <geom contype="8" conaffinity="115" class="steel" type="cylinder" size="0.029 0.05" quat="0 0 -0.707106781188 -0.707106781185"/>
                          <body name="left_gripper" pos="0 0 0.1327" gravcomp="1">
                            <inertial mass="0.0001" pos="0 0 0" diaginertia="1e-10 1e-10 1e-10"/>
                            <site name="left_gripper" size="0.01" rgba="0 1 0 0.6"/>
                          </body>
                          <body name="l_gripper_l_finger" pos="0 -0.0015 0.02" gravcomp="1">
                            <inertial mass="0.02" pos="0 0 0" fullinertia="0.01 0.01 0.01 0 0 0"/>
                            <geom contype="8" conaffinity="115" class="steel" type="box" size="0.005 0.00675 0.05635" pos="0 0.01725 0.0615" quat="0 0 0 1"/>
                            <geom contype="8" conaffinity="115" class="steel" type="box" size="0.005 0.025 0.0085" pos="-0.005 -0.003 0.0083" quat="0 0 0 1"/>
                            <body name="l_gripper_l_finger_tip" pos="0 0.01725 0.1127" gravcomp="1">
                              <inertial mass="0.01" pos="0 0 0" fullinertia="0.01 0.01 0.01 0 0 0"/>
                              <geom contype="8" conaffinity="115" class="steel" type="box" size="0.021 0.00325 0.0185" pos="0 -0.0045 -0.015" quat="0 0 0 -1"/>
                            </body>
                          </body>
                          <body name="l_gripper_r_finger" pos="0 0.0015 0.02" gravcomp="1">
                            <inertial mass="0.02" pos="0 0 0" fullinertia="0.01 0.01 0.01 0 0 0"/>
                            <geom contype="8" conaffinity="115" class="steel" type="box" size="0.005 0.00675 0.05635" pos="0 -0.01725 0.0615"/>
                            <geom contype="8" conaffinity="115" class="steel" type="box" size="0.005 0.025 0.0085" pos="0.005 0.003 0.0083"/>
                            <body name="l_gripper_r_finger_tip" pos="0 -0.01725 0.1127" gravcomp="1">
                              <inertial mass="0.01" pos="0 0 0" fullinertia="0.01 0.01 0.01 0 0 0"/>
                              <geom contype="8" conaffinity="115" class="steel" type="box" size="0.021 0.00325 0.0185" pos="0 0.0045 -0.015"/>
                            </body>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="right_arm_mount" pos="0.024645 -0.219645 0.118588" quat="0.923879181092 0 0 -0.382684280765">
        <inertial mass="0.0001" pos="0 0 0" fullinertia="1e-08 1e-08 1e-08 0 0 0"/>
        <body name="right_upper_shoulder" pos="0.055695 0 0.011038" gravcomp="1">
          <inertial mass="5.70044" pos="0.01783 0.00086 0.19127" fullinertia="0.04709102262 0.03766976455 0.03595988478 0.00012787556 0.00614870039 0.00078086899"/>
          <joint name="right_s0" class="arm" axis="0 0 1" range="-1.70167993878 1.70167993878" damping="0.7"/>
          <geom contype="16" conaffinity="79" class="red" type="cylinder" size="0.06 0.1361" pos="0 0 0.1361"/>
          <body name="right_lower_shoulder" pos="0.069 0 0.27035" quat="0.707106781188 -0.707106781185 0 0" gravcomp="1">
            <inertial mass="3.22698" pos="0.06845 0.00269 -0.00529" fullinertia="0.01175209419 0.0278859752 0.02078749298 -0.00030096398 0.00207675762 -0.00018821993"/>
            <joint name="right_s1" class="arm" axis="0 0 1" range="-2.147 1.047" damping="0.7"/>
            <geom contype="16" conaffinity="79" class="black" type="cylinder" size="0.06 0.06"/>
            <geom contype="16" conaffinity="79" class="red" type="cylinder" size="0.06 0.1365" pos="0.2435 0 0" quat="0.500000000002 0.5 0.499999999998 0.5"/>
            <body name="right_upper_elbow" pos="0.102 0 0" quat="0.500000000002 0.5 0.499999999998 0.5" gravcomp="1">
              <inertial mass="4.31272" pos="-0.00276 0.00132 0.18086" fullinertia="0.02661733557 0.02844355207 0.01248008322 0.00029270634 0.00392189887 0.0010838933"/>
              <joint name="right_e0" class="arm" axis="0 0 1" range="-3.05417993878 3.05417993878" damping="0.7"/>
              <geom contype="16" conaffinity="79" class="red" type="cylinder" size="0.06 0.0535" pos="0 0 -0.0535"/>
              <body name="right_lower_elbow" pos="0.069 0 0.26242" quat="0.500000000002 -0.5 -0.5 -0.499999999998" gravcomp="1">
                <inertial mass="2.07206" pos="0.02611 0.00159 -0.01117" fullinertia="0.00711582686 0.01318227876 0.00926852064 0.00036036173 0.0007459496 -0.00019663418"/>
                <joint name="right_e1" class="arm" axis="0 0 1" range="-0.05 2.618" damping="0.7"/>
                <geom contype="32" conaffinity="15" class="black" type="cylinder" size="0.06 0.05"/>
                <geom contype="32" conaffinity="15" class="red" type="cylinder" size="0.06 0.136" pos="0.224 0 0" quat="0.500000000002 0.5 0.499999999998 0.5"/>
                <body name="right_upper_forearm" pos="0.10359 0 0" quat="0.500000000002 0.5 0.499999999998 0.5" gravcomp="1">
                  <inertial mass="2.24665" pos="-0.00168 0.0046 0.13952" fullinertia="0.01667742825 0.01675457264 0.0037463115 0.00018403705 0.00018657629 -0.00064732352"/>
                  <joint name="right_w0" class="arm" axis="0 0 1" range="-3.059 3.059" damping="0.7"/>
                  <geom contype="32" conaffinity="15" class="red" type="cylinder" size="0.06 0.044" pos="0 0 -0.044"/>
                  <body name="right_lower_forearm" pos="0.01 0 0.2707" quat="0.500000000002 -0.5 -0.5 -0.499999999998" gravcomp="1">
                    <inertial mass="1.60979" pos="0.06041 0.00697 0.006" fullinertia="0.00387607152 0.00700537914 0.0055275524 -0.00044384784 -0.00021115038 0.00015348067"/>
                    <joint name="right_w1" class="arm" axis="0 0 1" range="-1.57079632679 2.094" damping="0.7"/>
                    <geom contype="32" conaffinity="15" class="black" type="cylinder" size="0.06 0.05"/>
                    <body name="right_wrist" pos="0.115975 0 0" quat="0.500000000002 0.5 0.499999999998 0.5" gravcomp="1">
                      <inertial mass="0.35093" pos="0.00198 0.00125 0.01855" fullinertia="0.00025289155 0.0002688601 0.0003074118 5.75311e-06 -1.59345e-06 -5.19818e-06"/>
                      <joint name="right_w2" class="arm" axis="0 0 1" range="-3.059 3.059" damping="0.7"/>
                      <geom contype="64" conaffinity="31" class="black" type="cylinder" size="0.06 0.0825"/>
                      <body name="right_hand_link" pos="0 0 0.11355" gravcomp="1">
                        <inertial mass="0.19125" pos="0.01093 0.00042 -0.01532" fullinertia="0.00017588 0.00021166377 0.00023745397 1.47073e-06 2.43633e-05 1.72689e-06"/>
                        <geom contype="64" conaffinity="31" class="grey" type="cylinder" size="0.04 0.0232" pos="0 0 -0.0232"/>
                        <body name="right_gripper_base_link" pos="0 0 0.025" gravcomp="1">
                          <inertial mass="0.3" pos="0 0 0" fullinertia="2e-08 2e-08 3e-08 0 0 0"/>
                          <geom contype="64" conaffinity="31" class="steel" type="cylinder" size="0.029 0.05" quat="0 0 -0.707106781188 -0.707106781185"/>
                          <body name="right_gripper" pos="0 0 0.1327" gravcomp="1">
                            <inertial mass="0.0001" pos="0 0 0" diaginertia="1e-10 1e-10 1e-10"/>
                            <site name="right_gripper" size="0.01" rgba="0 1 0 0.6"/>
                          </body>
                          <body name="r_gripper_l_finger" pos="0 -0.0015 0.02" gravcomp="1">
                            <inertial mass="0.02" pos="0 0 0" fullinertia="0.01 0.01 0.01 0 0 0"/>
                            <geom contype="64" conaffinity="31" class="steel" type="box" size="0.005 0.00675 0.05635" pos="0 0.01725 0.0615" quat="0 0 0 1"/>
                            <geom contype="64" conaffinity="31" class="steel" type="box" size="0.005 0.025 0.0085" pos="-0.005 -0.003 0.0083" quat="0 0 0 1"/>
                            <body name="r_gripper_l_finger_tip" pos="0 0.01725 0.1127" gravcomp="1">
                              <inertial mass="0.01" pos="0 0 0" fullinertia="0.01 0.01 0.01 0 0 0"/>
                              <geom contype="64" conaffinity="31" class="steel" type="cylinder" size="0.008 0.0185" pos="0 -0.0045 -0.015" quat="0 0 0 -1"/>
                            </body>
                          </body>
                          <body name="r_gripper_r_finger" pos="0 0.0015 0.02" gravcomp="1">
                            <inertial mass="0.02" pos="0 0 0" fullinertia="0.01 0.01 0.01 0 0 0"/>
                            <geom contype="64" conaffinity="31" class="steel" type="box" size="0.005 0.00675 0.05635" pos="0 -0.01725 0.0615"/>
                            <geom contype="64" conaffinity="31" class="steel" type="box" size="0.005 0.025 0.0085" pos="0.005 0.003 0.0083"/>
                            <body name="r_gripper_r_finger_tip" pos="0 -0.01725 0.1127" gravcomp="1">
                              <inertial mass="0.01" pos="0 0 0" fullinertia="0.01 0.01 0.01 0 0 0"/>
                              <geom contype="64" conaffinity="31" class="steel" type="cylinder" size="0.008 0.0185" pos="0 0.0045 -0.015"/>
                            </body>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="pedestal">
        <inertial mass="60.86397744" pos="0 0 0" fullinertia="5.0635929 6.08689388 4.96191932 0.00103417 0.80199628 0.00105311"/>
        <geom contype="1" conaffinity="126" class="black" type="cylinder" size="0.11 0.42" pos="-0.04 0 -0.47"/>
        <geom contype="1" conaffinity="126" class="grey" type="box" size="0.2 0.2 0.045" pos="-0.04 0 -0.075"/>
        <geom contype="1" conaffinity="126" class="grey" type="box" size="0.36 0.06 0.03" pos="-0.04 0 -0.88" quat="0.9238795 0 0 0.3826834"/>
        <geom contype="1" conaffinity="126" class="grey" type="box" size="0.36 0.06 0.03" pos="-0.04 0 -0.88" quat="0.9238795 0 0 -0.3826834"/>
      </body>
    </body>
  </worldbody>

  <contact>
    <!-- each shoulder stands on the torso (through the massless arm mount): adjacent, never in contact -->
    <exclude body1="torso" body2="left_upper_shoulder"/>
    <exclude body1="torso" body2="right_upper_shoulder"/>
  </contact>

  <actuator>
    <position name="left_s0" joint="left_s0" kp="2000" kv="150" ctrlrange="-1.70167993878 1.70167993878" forcerange="-50 50"/>
    <position name="left_s1" joint="left_s1" kp="2000" kv="150" ctrlrange="-2.147 1.047" forcerange="-50 50"/>
    <position name="left_e0" joint="left_e0" kp="1200" kv="60" ctrlrange="-3.05417993878 3.05417993878" forcerange="-50 50"/>
    <position name="left_e1" joint="left_e1" kp="1200" kv="60" ctrlrange="-0.05 2.618" forcerange="-50 50"/>
    <position name="left_w0" joint="left_w0" kp="400" kv="12" ctrlrange="-3.059 3.059" forcerange="-15 15"/>
    <position name="left_w1" joint="left_w1" kp="400" kv="12" ctrlrange="-1.57079632679 2.094" forcerange="-15 15"/>
    <position name="left_w2" joint="left_w2" kp="200" kv="6" ctrlrange="-3.059 3.059" forcerange="-15 15"/>
    <position name="right_s0" joint="right_s0" kp="2000" kv="150" ctrlrange="-1.70167993878 1.70167993878" forcerange="-50 50"/>
    <position name="right_s1" joint="right_s1" kp="2000" kv="150" ctrlrange="-2.147 1.047" forcerange="-50 50"/>
    <position name="right_e0" joint="right_e0" kp="1200" kv="60" ctrlrange="-3.05417993878 3.05417993878" forcerange="-50 50"/>
    <position name="right_e1" joint="right_e1" kp="1200" kv="60" ctrlrange="-0.05 2.618" forcerange="-50 50"/>
    <position name="right_w0" joint="right_w0" kp="400" kv="12" ctrlrange="-3.059 3.059" forcerange="-15 15"/>
    <position name="right_w1" joint="right_w1" kp="400" kv="12" ctrlrange="-1.57079632679 2.094" forcerange="-15 15"/>
    <position name="right_w2" joint="right_w2" kp="200" kv="6" ctrlrange="-3.059 3.059" forcerange="-15 15"/>
  </actuator>
</mujoco>
