<!--
  A three-finger adaptive hand after the Robotiq 3-Finger Adaptive Gripper (the hand of the
  seed's chapter 3), written for garla: floating on a mocap body (`hand`), as the seed's Drake
  labelling set-up floats it.

  Hand frame (the mocap body): origin at the centre of the palm's surface (the seed's p,
  Figure 3.10), z the approach direction out of the palm, x the closing direction: the thumb
  (finger A) on -x closes towards +x, fingers B (+y) and C (-y) on +x close towards -x.

  Kinematics from the articulated URDF of robotiq_3finger_description (a-price, ROS): the
  proximal joints 9.5 mm behind the palm surface (palm surface 92.075 mm, proximal joints
  82.65 mm above the palm base), the thumb's at x = 44.5 mm from the axis, B's and C's at
  x = 44.6 mm, y = ±36.5 mm; proximal link 57.15 mm, medial 38.1 mm; the proximal joint's rest
  35° outward and its range 70°; the medial joint's range 0–90°; the distal joint's rest 25°
  inward of the medial link and its range 0–73°; B's and C's spread range -16°..+10°.
  The distal link's length (22 mm), the phalanges' radius (13 mm proximal, 11 mm outer), the
  springs' preload (0.6 N·m), the grip torque (1.5 N·m per joint, DEFAULT_GRIP) and the
  joints' damping (0.3 N·m·s/rad) are garla's estimates (the URDF gives the links as meshes
  only), chosen so that the hand's tests pass (envs/src/adaptive_hand_tests.rs): with a
  proximal radius of 11 mm its links stopped 1 mm short of a 6 cm can.
  Departure, pincher mode: B's spread is +34° (0.6 rad; joint limit 0.6109), not the URDF's +10°.
  Measured (issue 25): at +10° B's and C's fingertips close 27-32 mm off the hand's centre line
  and a 1.5-3 cm cube under the palm is pushed by the thumb alone and drops for every palm
  distance tried (8.2-11 cm); at 0.6 rad the three tips meet it and hold it after the plane is
  removed, from the seed's d_f = 8.22 cm for cubes of 2-4 cm (1.5 cm from 9 cm).
  What made fingertip grips work at all (each measured on the 2 cm cube): a servo with a rate
  instead of an integrated torque (with the torque ramp the fingertips stalled on the plane
  until the springs' preload gave, then the fingers snapped shut in 50 ms and threw the cube
  half a metre); damping 0.3 instead of 0.02 (the snap again, smaller); the phalanges' contact
  parameters used against every object (priority 2: mixed with an object's default solref the
  tips sank 3.4 mm and the grip crept away in a second); and a ratchet in the controller (B
  and C together push twice what the thumb does, and a finger that gives way lost the cube).

  Underactuation (no linkage in MuJoCo): one actuator per finger pulls a fixed tendon over its
  three joints; the medial and distal joints are held against their open stops by preloaded
  springs (springref past the stop), so the proximal link closes first and the outer links
  bend only once the actuator's force passes the preload: when the proximal link is stopped by
  the object, the rest wrap around it. The actuator is a servo on the tendon whose target
  moves at the command's rate (the motors' comment below). The spread actuator sets B's angle; C mirrors it by an equality.
  Collision classes as jaco_like.xml: the hand (contype 1, conaffinity 2) touches objects
  (contype 2, conaffinity 1) and the plane, never itself.
-->
<mujoco model="adaptive_hand">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <default>
    <default class="palm">
      <geom type="box" contype="1" conaffinity="2" group="2" density="600" rgba="0.2 0.2 0.22 1"/>
    </default>
    <default class="phalanx">
      <joint damping="0.3" armature="0.002" solreflimit="0.004 1"/>
      <geom type="capsule" size="0.011" contype="1" conaffinity="2" group="2" condim="4" priority="2" density="700"
            friction="1.2 0.02 0.001" solref="0.005 1" solimp="0.95 0.99 0.001" rgba="0.35 0.35 0.38 1"/>
      <!-- Nested, so that they keep the phalanx's armature and stiff limits: a joint stop's
           stiffness scales with the joint's inertia, and without the armature the preload
           pushed the bare links 0.7-1.4 rad through their stops. -->
      <default class="medial_joint">
        <joint range="0 1.5708" stiffness="0.6" springref="-1.0"/>
      </default>
      <default class="distal_joint">
        <joint range="0 1.274" stiffness="0.6" springref="-1.0"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="hand" mocap="true" pos="0 0 0.3">
      <geom name="palm" class="palm" size="0.065 0.06 0.03" pos="0 0 -0.03"/>
      <site name="palm_centre" size="0.004" rgba="1 1 0 1"/>

      <!-- Finger A, the thumb: local x towards the hand's centre (+x). -->
      <body name="a_base" pos="-0.0445 0 -0.0095">
        <body name="a_proximal" euler="0 -0.6109 0" childclass="phalanx">
          <joint name="a_proximal" axis="0 1 0" range="0 1.2217"/>
          <geom name="a_proximal" fromto="0 0 0 0 0 0.05715" size="0.013"/>
          <body name="a_medial" pos="0 0 0.05715">
            <joint name="a_medial" axis="0 1 0" class="medial_joint"/>
            <geom name="a_medial" fromto="0 0 0 0 0 0.0381"/>
            <body name="a_distal" pos="0 0 0.0381" euler="0 0.4363 0">
              <joint name="a_distal" axis="0 1 0" class="distal_joint"/>
              <geom name="a_distal" fromto="0 0 0 0 0 0.022"/>
            </body>
          </body>
        </body>
      </body>

      <!-- Finger B (+y): turned half a turn about z so that local x points to -x; its spread
           joint turns its closing plane about the palm normal. -->
      <body name="b_base" pos="0.0446 0.0365 -0.0095" quat="0 0 0 1">
        <joint name="b_spread" axis="0 0 1" range="-0.2793 0.6109" damping="0.05" armature="0.001"/>
        <geom name="b_knuckle" class="palm" size="0.012 0.012 0.008" pos="0 0 0"/>
        <body name="b_proximal" euler="0 -0.6109 0" childclass="phalanx">
          <joint name="b_proximal" axis="0 1 0" range="0 1.2217"/>
          <geom name="b_proximal" fromto="0 0 0 0 0 0.05715" size="0.013"/>
          <body name="b_medial" pos="0 0 0.05715">
            <joint name="b_medial" axis="0 1 0" class="medial_joint"/>
            <geom name="b_medial" fromto="0 0 0 0 0 0.0381"/>
            <body name="b_distal" pos="0 0 0.0381" euler="0 0.4363 0">
              <joint name="b_distal" axis="0 1 0" class="distal_joint"/>
              <geom name="b_distal" fromto="0 0 0 0 0 0.022"/>
            </body>
          </body>
        </body>
      </body>

      <!-- Finger C (-y): as B, its spread mirrored. -->
      <body name="c_base" pos="0.0446 -0.0365 -0.0095" quat="0 0 0 1">
        <joint name="c_spread" axis="0 0 1" range="-0.6109 0.2793" damping="0.05" armature="0.001"/>
        <geom name="c_knuckle" class="palm" size="0.012 0.012 0.008" pos="0 0 0"/>
        <body name="c_proximal" euler="0 -0.6109 0" childclass="phalanx">
          <joint name="c_proximal" axis="0 1 0" range="0 1.2217"/>
          <geom name="c_proximal" fromto="0 0 0 0 0 0.05715" size="0.013"/>
          <body name="c_medial" pos="0 0 0.05715">
            <joint name="c_medial" axis="0 1 0" class="medial_joint"/>
            <geom name="c_medial" fromto="0 0 0 0 0 0.0381"/>
            <body name="c_distal" pos="0 0 0.0381" euler="0 0.4363 0">
              <joint name="c_distal" axis="0 1 0" class="distal_joint"/>
              <geom name="c_distal" fromto="0 0 0 0 0 0.022"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <tendon>
    <fixed name="a_close"><joint joint="a_proximal" coef="1"/><joint joint="a_medial" coef="1"/><joint joint="a_distal" coef="1"/></fixed>
    <fixed name="b_close"><joint joint="b_proximal" coef="1"/><joint joint="b_medial" coef="1"/><joint joint="b_distal" coef="1"/></fixed>
    <fixed name="c_close"><joint joint="c_proximal" coef="1"/><joint joint="c_medial" coef="1"/><joint joint="c_distal" coef="1"/></fixed>
  </tendon>

  <equality>
    <joint name="spread_mirror" joint1="c_spread" joint2="b_spread" polycoef="0 -1 0 0 0"/>
  </equality>

  <actuator>
    <!-- The finger motors: a servo on the finger's tendon whose target (act, radians of tendon
         length) moves at the command's rate, ctrl in [-1, 1] rad/s; forcerange is what a held
         finger resists before it gives (the real gripper's worm drive does not back-drive), and
         the grip force while closing is set by the controller (HandGrip in
         envs/src/adaptive_hand.rs), which keeps the target at most grip/kp ahead of the tendon
         and never lets it fall back while closing. -->
    <general name="a_close" tendon="a_close" dyntype="integrator" gainprm="300" biastype="affine" biasprm="0 -300 -0.3"
             ctrlrange="-1 1" actlimited="true" actrange="-0.1 4.2" forcelimited="true" forcerange="-4 4"/>
    <general name="b_close" tendon="b_close" dyntype="integrator" gainprm="300" biastype="affine" biasprm="0 -300 -0.3"
             ctrlrange="-1 1" actlimited="true" actrange="-0.1 4.2" forcelimited="true" forcerange="-4 4"/>
    <general name="c_close" tendon="c_close" dyntype="integrator" gainprm="300" biastype="affine" biasprm="0 -300 -0.3"
             ctrlrange="-1 1" actlimited="true" actrange="-0.1 4.2" forcelimited="true" forcerange="-4 4"/>
    <position name="spread" joint="b_spread" kp="4" ctrlrange="-0.2793 0.6109"/>
  </actuator>
</mujoco>
