<!--
  A Kinova-Jaco-like arm, written for garla.
  6 revolute arm joints (yaw, shoulder pitch, elbow pitch, wrist roll, wrist pitch, wrist roll),
  reach about 0.94 m from the shoulder, and a 3-finger gripper (a thumb facing two fingers),
  2 joints per finger, a touch sensor on each of the 6 finger links. All joints are torque
  (motor) actuated. Contacts: elliptic friction cones, torsional friction (condim 4) on the
  fingers, so a closed hand holds a cylinder handle under load.

  Collision classes: robot geoms have contype 1 / conaffinity 2, object geoms contype 2 /
  conaffinity 1, so the robot touches the task objects but never itself.
  The site `ee` is the grasp centre between the fingers; its z axis is the approach axis and
  its x axis the closing direction (thumb on -x, fingers on +x).
-->
<mujoco model="jaco_like">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <default>
    <default class="arm">
      <joint damping="0.6" armature="0.08" frictionloss="0.05"/>
      <geom type="capsule" contype="1" conaffinity="2" group="2" density="800" rgba="0.25 0.25 0.3 1"/>
    </default>
    <default class="finger">
      <joint damping="0.02" armature="0.002"/>
      <geom type="capsule" contype="1" conaffinity="2" group="2" condim="4" density="1000"
            friction="1.5 0.02 0.001" solref="0.01 1" solimp="0.95 0.99 0.001" rgba="0.7 0.7 0.72 1"/>
      <site type="capsule" group="4" rgba="1 0.2 0.2 0.3"/>
    </default>
  </default>

  <worldbody>
    <body name="base" childclass="arm">
      <geom name="base_link" type="cylinder" size="0.06 0.075" pos="0 0 0.075"/>
      <body name="link1" pos="0 0 0.15">
        <joint name="j1" axis="0 0 1" range="-3.14 3.14"/>
        <geom name="link1" fromto="0 0 0 0 0 0.13" size="0.045"/>
        <body name="link2" pos="0 0 0.13">
          <joint name="j2" axis="0 1 0" range="-2.35 2.35"/>
          <geom name="link2" fromto="0 0 0 0 0 0.41" size="0.04"/>
          <body name="link3" pos="0 0 0.41">
            <joint name="j3" axis="0 1 0" range="-2.6 2.6"/>
            <geom name="link3" fromto="0 0 0 0 0 0.2" size="0.035"/>
            <body name="link4" pos="0 0 0.2">
              <joint name="j4" axis="0 0 1" range="-2.9 2.9"/>
              <geom name="link4" fromto="0 0 0 0 0 0.15" size="0.032"/>
              <body name="link5" pos="0 0 0.15">
                <joint name="j5" axis="0 1 0" range="-2.3 2.3"/>
                <geom name="link5" fromto="0 0 0 0 0 0.08" size="0.03"/>
                <body name="hand" pos="0 0 0.08">
                  <joint name="j6" axis="0 0 1" range="-2.9 2.9"/>
                  <geom name="wrist" type="cylinder" size="0.035 0.015" pos="0 0 0.015"/>
                  <geom name="palm" type="box" size="0.045 0.04 0.012" pos="0 0 0.042"/>
                  <site name="ee" pos="0 0 0.09" size="0.005" group="4" rgba="0 1 0 1"/>

                  <body name="thumb_proximal" pos="-0.035 0 0.054" childclass="finger">
                    <joint name="thumb_j1" axis="0 1 0" range="-0.4 1.6"/>
                    <geom name="thumb_proximal" fromto="0 0 0 0 0 0.05" size="0.01"/>
                    <site name="thumb_proximal_touch" fromto="0 0 0.004 0 0 0.05" size="0.013"/>
                    <body name="thumb_distal" pos="0 0 0.05">
                      <joint name="thumb_j2" axis="0 1 0" range="0 1.6"/>
                      <geom name="thumb_distal" fromto="0 0 0 0 0 0.04" size="0.009"/>
                      <site name="thumb_distal_touch" fromto="0 0 0.003 0 0 0.04" size="0.012"/>
                    </body>
                  </body>

                  <body name="finger1_proximal" pos="0.035 0.025 0.054" childclass="finger">
                    <joint name="finger1_j1" axis="0 -1 0" range="-0.4 1.6"/>
                    <geom name="finger1_proximal" fromto="0 0 0 0 0 0.05" size="0.01"/>
                    <site name="finger1_proximal_touch" fromto="0 0 0.004 0 0 0.05" size="0.013"/>
                    <body name="finger1_distal" pos="0 0 0.05">
                      <joint name="finger1_j2" axis="0 -1 0" range="0 1.6"/>
                      <geom name="finger1_distal" fromto="0 0 0 0 0 0.04" size="0.009"/>
                      <site name="finger1_distal_touch" fromto="0 0 0.003 0 0 0.04" size="0.012"/>
                    </body>
                  </body>

                  <body name="finger2_proximal" pos="0.035 -0.025 0.054" childclass="finger">
                    <joint name="finger2_j1" axis="0 -1 0" range="-0.4 1.6"/>
                    <geom name="finger2_proximal" fromto="0 0 0 0 0 0.05" size="0.01"/>
                    <site name="finger2_proximal_touch" fromto="0 0 0.004 0 0 0.05" size="0.013"/>
                    <body name="finger2_distal" pos="0 0 0.05">
                      <joint name="finger2_j2" axis="0 -1 0" range="0 1.6"/>
                      <geom name="finger2_distal" fromto="0 0 0 0 0 0.04" size="0.009"/>
                      <site name="finger2_distal_touch" fromto="0 0 0.003 0 0 0.04" size="0.012"/>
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

  <!-- Torque motors. Arm: newton-metres. Fingers: a command in [-1, 1] (1 closes). -->
  <actuator>
    <motor name="j1" joint="j1" ctrlrange="-40 40"/>
    <motor name="j2" joint="j2" ctrlrange="-80 80"/>
    <motor name="j3" joint="j3" ctrlrange="-40 40"/>
    <motor name="j4" joint="j4" ctrlrange="-15 15"/>
    <motor name="j5" joint="j5" ctrlrange="-15 15"/>
    <motor name="j6" joint="j6" ctrlrange="-15 15"/>
    <motor name="thumb_j1" joint="thumb_j1" gear="0.8" ctrlrange="-1 1"/>
    <motor name="thumb_j2" joint="thumb_j2" gear="0.4" ctrlrange="-1 1"/>
    <motor name="finger1_j1" joint="finger1_j1" gear="0.8" ctrlrange="-1 1"/>
    <motor name="finger1_j2" joint="finger1_j2" gear="0.4" ctrlrange="-1 1"/>
    <motor name="finger2_j1" joint="finger2_j1" gear="0.8" ctrlrange="-1 1"/>
    <motor name="finger2_j2" joint="finger2_j2" gear="0.4" ctrlrange="-1 1"/>
  </actuator>

  <sensor>
    <touch name="thumb_proximal_touch" site="thumb_proximal_touch"/>
    <touch name="thumb_distal_touch" site="thumb_distal_touch"/>
    <touch name="finger1_proximal_touch" site="finger1_proximal_touch"/>
    <touch name="finger1_distal_touch" site="finger1_distal_touch"/>
    <touch name="finger2_proximal_touch" site="finger2_proximal_touch"/>
    <touch name="finger2_distal_touch" site="finger2_distal_touch"/>
  </sensor>
</mujoco>
