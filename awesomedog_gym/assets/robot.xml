<!--
  AwesomeDog: the course's quadruped (course.md), written for this project.

  Body frame: x forward, y left, z up, origin at the trunk centre.
  Trunk 0.50 x 0.29 x 0.13 m; hips at x = +-0.175 m, legs swing in sagittal
  planes y = +-0.165 m; thigh 0.141 m, shank 0.140 m, foot sphere r = 0.02 m.
  8 driven pitch joints (no abduction), all hinge axes along body +y:
  a positive angle swings the distal part backwards (towards -x).
  Knees bend backwards (negative knee angles), as on most small quadrupeds.
  Geom groups: 1 = robot (ignored by the depth camera), 0 = world, 2 = cones.
-->
<mujoco model="awesomedog">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="pyramidal"/>

  <default>
    <default class="dog">
      <geom group="1" contype="1" conaffinity="1" friction="0.9 0.02 0.01" solref="0.004 1"/>
      <joint type="hinge" axis="0 1 0" damping="0.3" armature="0.01" frictionloss="0.05"/>
      <position kp="90" kv="2.0" forcerange="-30 30"/>
      <default class="hip">
        <joint range="-1.6 1.6"/>
        <position ctrlrange="-1.6 1.6"/>
      </default>
      <default class="knee">
        <joint range="-2.7 -0.1"/>
        <position ctrlrange="-2.7 -0.1"/>
      </default>
      <default class="thigh">
        <geom type="capsule" size="0.016" fromto="0 0 0 0 0 -0.141" mass="0.6" rgba="0.85 0.45 0.1 1"/>
      </default>
      <default class="shank">
        <geom type="capsule" size="0.012" fromto="0 0 0 0 0 -0.140" mass="0.18" rgba="0.2 0.2 0.22 1"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="0.02" pos="0 0 -0.140" mass="0.05" friction="1.0 0.02 0.01" condim="3" rgba="0.1 0.1 0.1 1"/>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="trunk" pos="0 0 0.285" childclass="dog">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="8.5" diaginertia="0.072 0.195 0.237"/>
      <geom name="trunk" type="box" size="0.25 0.145 0.065" mass="0" rgba="0.92 0.92 0.95 1"/>
      <geom name="head" type="box" size="0.03 0.06 0.04" pos="0.25 0 0.02" mass="0" rgba="0.15 0.15 0.18 1"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <camera name="depth_camera" pos="0.25 0 0.02" xyaxes="0 -1 0 0.17364818 0 0.98480775" fovy="90"/>
      <camera name="follow" mode="trackcom" pos="-1.6 -1.2 1.2" xyaxes="0.6 -0.8 0 0.35 0.26 0.9" fovy="60"/>

      <body name="FL_thigh" pos="0.175 0.165 0">
        <joint name="FL_hip" class="hip"/>
        <geom name="FL_thigh" class="thigh"/>
        <body name="FL_shank" pos="0 0 -0.141">
          <joint name="FL_knee" class="knee"/>
          <geom name="FL_shank" class="shank"/>
          <geom name="FL_foot" class="foot"/>
          <site name="FL_foot" pos="0 0 -0.140" size="0.021"/>
        </body>
      </body>
      <body name="FR_thigh" pos="0.175 -0.165 0">
        <joint name="FR_hip" class="hip"/>
        <geom name="FR_thigh" class="thigh"/>
        <body name="FR_shank" pos="0 0 -0.141">
          <joint name="FR_knee" class="knee"/>
          <geom name="FR_shank" class="shank"/>
          <geom name="FR_foot" class="foot"/>
          <site name="FR_foot" pos="0 0 -0.140" size="0.021"/>
        </body>
      </body>
      <body name="RL_thigh" pos="-0.175 0.165 0">
        <joint name="RL_hip" class="hip"/>
        <geom name="RL_thigh" class="thigh"/>
        <body name="RL_shank" pos="0 0 -0.141">
          <joint name="RL_knee" class="knee"/>
          <geom name="RL_shank" class="shank"/>
          <geom name="RL_foot" class="foot"/>
          <site name="RL_foot" pos="0 0 -0.140" size="0.021"/>
        </body>
      </body>
      <body name="RR_thigh" pos="-0.175 -0.165 0">
        <joint name="RR_hip" class="hip"/>
        <geom name="RR_thigh" class="thigh"/>
        <body name="RR_shank" pos="0 0 -0.141">
          <joint name="RR_knee" class="knee"/>
          <geom name="RR_shank" class="shank"/>
          <geom name="RR_foot" class="foot"/>
          <site name="RR_foot" pos="0 0 -0.140" size="0.021"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="FL_hip" joint="FL_hip" class="hip"/>
    <position name="FL_knee" joint="FL_knee" class="knee"/>
    <position name="FR_hip" joint="FR_hip" class="hip"/>
    <position name="FR_knee" joint="FR_knee" class="knee"/>
    <position name="RL_hip" joint="RL_hip" class="hip"/>
    <position name="RL_knee" joint="RL_knee" class="knee"/>
    <position name="RR_hip" joint="RR_hip" class="hip"/>
    <position name="RR_knee" joint="RR_knee" class="knee"/>
  </actuator>

  <sensor>
    <gyro name="gyro" site="imu"/>
    <framezaxis name="upvector" objtype="site" objname="imu"/>
    <touch name="FL_touch" site="FL_foot"/>
    <touch name="FR_touch" site="FR_foot"/>
    <touch name="RL_touch" site="RL_foot"/>
    <touch name="RR_touch" site="RR_foot"/>
  </sensor>
</mujoco>
