<!--
  Switch task: a large lever on a horizontal hinge along +x (pointing at the robot's side of a
  panel). At rest it hangs straight down; positive angles turn it upwards through the +y side.
  Geom group 1 holds the graspable part (the lever bar) only.
-->
<mujoco model="switch">
  <include file="jaco_like.xml"/>

  <default>
    <default class="object">
      <geom contype="2" conaffinity="1" condim="4" friction="1.2 0.02 0.001" group="2" rgba="0.3 0.35 0.5 1"/>
    </default>
  </default>

  <visual>
    <global offwidth="1280" offheight="960"/>
  </visual>

  <worldbody>
    <light pos="0.3 0 2.5" dir="0 0 -1"/>
    <!-- Cameras for `garla render` (no effect on the physics): the task, and the grasp up close. -->
    <camera name="task" pos="-0.45 -0.55 1.05" xyaxes="0.482 -0.876 0.000 0.444 0.244 0.862" fovy="45"/>
    <camera name="grasp" pos="0.2 -0.35 0.62" xyaxes="0.640 -0.768 0.000 0.330 0.275 0.903" fovy="40"/>
    <camera name="front" pos="0.2 -1.2 0.6" xyaxes="0.960 -0.280 0.000 0.044 0.152 0.987" fovy="45"/>
    <geom name="floor" type="plane" size="2 2 0.05" contype="0" conaffinity="0" rgba="0.85 0.85 0.85 1"/>
    <geom name="panel" type="box" size="0.02 0.3 0.3" pos="0.74 0 0.48" class="object"/>
    <body name="lever" pos="0.62 0 0.48" childclass="object">
      <joint name="lever_hinge" type="hinge" axis="1 0 0" range="-0.3 3.3" damping="0.3" frictionloss="0.2"/>
      <geom name="lever_hub" type="cylinder" fromto="0.1 0 0 0 0 0" size="0.022" mass="0.2" rgba="0.6 0.6 0.6 1"/>
      <geom name="lever_bar" type="capsule" fromto="0 0 0 0 0 -0.24" size="0.014" mass="0.2" group="1" rgba="0.8 0.3 0.2 1"/>
    </body>
  </worldbody>
</mujoco>
