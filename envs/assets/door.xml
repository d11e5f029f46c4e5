<!--
  Door task: a door on a vertical hinge that opens towards the robot (positive angle), with a
  lever handle on a horizontal hinge along the door normal. The latch (an equality constraint
  that pins the door shut, switched by the environment) holds until the handle is turned
  about 90 degrees either way; a spring returns the handle to rest. Geom group 1 holds the
  graspable part (the handle bar) only.
-->
<mujoco model="door">
  <include file="jaco_like.xml"/>

  <default>
    <default class="object">
      <geom contype="2" conaffinity="1" condim="4" friction="1.2 0.02 0.001" group="2" rgba="0.55 0.4 0.25 1"/>
    </default>
  </default>

  <visual>
    <global offwidth="1280" offheight="960"/>
  </visual>

  <worldbody>
    <light pos="0.3 0 2.5" dir="0 0 -1"/>
    <!-- Cameras for `garla render` (no effect on the physics): the task, and the grasp up close. -->
    <camera name="task" pos="-0.45 -0.95 1.05" xyaxes="0.629 -0.777 0.000 0.329 0.266 0.906" fovy="45"/>
    <camera name="grasp" pos="0.15 -0.55 0.7" xyaxes="0.794 -0.608 0.000 0.191 0.249 0.949" fovy="40"/>
    <geom name="floor" type="plane" size="2 2 0.05" contype="0" conaffinity="0" rgba="0.85 0.85 0.85 1"/>
    <geom name="frame_post" type="box" size="0.03 0.03 0.45" pos="0.70 -0.44 0.45" contype="0" conaffinity="0" rgba="0.3 0.3 0.3 1"/>
    <body name="door" pos="0.70 -0.40 0.45" childclass="object">
      <joint name="door_hinge" type="hinge" axis="0 0 1" range="0 1.6" damping="2" frictionloss="1"/>
      <geom name="door_panel" type="box" size="0.02 0.28 0.35" pos="0 0.29 0" mass="5"/>
      <body name="handle" pos="-0.09 0.50 0">
        <joint name="handle_hinge" type="hinge" axis="1 0 0" range="-1.7 1.7" damping="0.05" stiffness="1.0" springref="0"/>
        <geom name="handle_hub" type="cylinder" fromto="0.07 0 0 0 0 0" size="0.016" mass="0.1" rgba="0.6 0.6 0.6 1"/>
        <geom name="handle_bar" type="capsule" fromto="0 0 0 0 -0.13 0" size="0.012" mass="0.15" group="1" rgba="0.75 0.75 0.8 1"/>
      </body>
    </body>
  </worldbody>

  <equality>
    <joint name="latch" joint1="door_hinge" polycoef="0 0 0 0 0" solref="0.005 1"/>
  </equality>
</mujoco>
