<!-- Clearpath Husky A200: primitive-geom MJCF. Every number is sourced in README.md. -->
<mujoco model="husky">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="0.01"/>

  <default>
    <default class="husky">
      <geom condim="3" friction="1.0 0.005 0.0001" solref="0.004 1" solimp="0.95 0.99 0.001"/>
      <default class="visual">
        <geom contype="0" conaffinity="0" group="2" mass="0" density="0"/>
        <!-- What the camera and viewer show of a wheel: a tyre cylinder on the axle (y). -->
        <default class="tyre">
          <geom type="cylinder" size="0.1651 0.05715" zaxis="0 1 0" material="tyre_rubber"/>
        </default>
      </default>
      <!-- Contact bits (README, "Contact"): bit 1 is everything; bit 2 is the heightfield terrain
           (world.py gives it contype 2, conaffinity 0). The hull geoms take both; the wheels
           touch the heightfield only through their terrain spheres, everything else through
           their ellipsoids. -->
      <default class="collision">
        <geom group="3" density="0" mass="0" conaffinity="3"/>
      </default>
      <default class="wheel">
        <joint type="hinge" axis="0 1 0" damping="0.05" armature="0.3" frictionloss="0.05"/>
        <geom type="ellipsoid" size="0.1651 0.05715 0.1651" group="3"
              mass="2.637" condim="3" friction="1.0 0.005 0.0001" rgba="0.1 0.1 0.1 1"/>
        <!-- The wheel against a heightfield: a massless sphere of the wheel radius, which
             MuJoCo collides with each terrain prism as a point (GJK, no EPA). -->
        <default class="terrain_tyre">
          <geom type="sphere" size="0.1651" mass="0" contype="0" conaffinity="2"/>
        </default>
      </default>
    </default>
  </default>

  <asset>
    <material name="husky_yellow" rgba="0.98 0.78 0.05 1"/>
    <material name="husky_black" rgba="0.12 0.12 0.12 1"/>
    <material name="sensor_grey" rgba="0.35 0.35 0.38 1"/>
    <material name="tyre_rubber" rgba="0.06 0.06 0.06 1" specular="0.1" shininess="0.1"/>
  </asset>

  <worldbody>
    <!-- Body frame: origin on the ground below the chassis centre, x forward, z up. -->
    <body name="base" pos="0 0 0" childclass="husky">
      <freejoint name="root"/>
      <!-- Chassis (46.0 kg, Clearpath URDF) plus 16.75 kg of payload (top plate, sensor arch,
           computer, LiDAR, GNSS) so that the whole robot weighs 73.3 kg (thesis Table 4.1). The
           mass is concentrated near the centre (batteries, drive train): the yaw inertia is set so
           that the whole robot, wheels included, has Izz = 2.16 kg m^2 (thesis Table 5.1). -->
      <inertial pos="0 0 0.24" mass="62.752" diaginertia="0.98 1.30 0.59"/>
      <geom name="chassis" class="collision" type="box" size="0.33 0.19 0.10" pos="0 0 0.23"/>
      <geom name="front_bumper" class="collision" type="box" size="0.05 0.29 0.04" pos="0.445 0 0.20"/>
      <geom name="rear_bumper" class="collision" type="box" size="0.05 0.29 0.04" pos="-0.445 0 0.20"/>
      <geom name="top_plate" class="collision" type="box" size="0.36 0.25 0.025" pos="0 0 0.355"/>
      <geom name="chassis_visual" class="visual" type="box" size="0.33 0.19 0.10" pos="0 0 0.23"
            material="husky_yellow"/>
      <geom name="front_bumper_visual" class="visual" type="box" size="0.05 0.29 0.04"
            pos="0.445 0 0.20" material="husky_black"/>
      <geom name="rear_bumper_visual" class="visual" type="box" size="0.05 0.29 0.04"
            pos="-0.445 0 0.20" material="husky_black"/>
      <geom name="top_plate_visual" class="visual" type="box" size="0.36 0.25 0.025"
            pos="0 0 0.355" material="husky_black"/>
      <!-- Sensor mast: OS1-128 housing (Ouster datasheet: 87 mm diameter, 74 mm tall) with its
           optical centre 0.70 m above the ground, the offset the thesis removes from every cloud. -->
      <geom name="lidar_mast" class="visual" type="cylinder" size="0.015 0.13" pos="0.2 0 0.51"
            material="sensor_grey"/>
      <geom name="lidar_housing" class="collision" type="cylinder" size="0.0435 0.037" pos="0.2 0 0.70"/>
      <geom name="lidar_housing_visual" class="visual" type="cylinder" size="0.0435 0.037"
            pos="0.2 0 0.70" material="sensor_grey"/>
      <geom name="gnss_pole" class="visual" type="cylinder" size="0.01 0.2" pos="0 0 0.58"
            material="sensor_grey"/>
      <geom name="gnss_antenna_visual" class="visual" type="cylinder" size="0.07 0.02"
            pos="0 0 0.80" material="husky_black"/>
      <site name="imu" pos="0 0 0.25" size="0.02"/>
      <site name="lidar" pos="0.2 0 0.70" size="0.02"/>
      <site name="gnss_antenna" pos="0 0 0.80" size="0.02"/>
      <camera name="front_camera" pos="0.47 0 0.33" xyaxes="0 -1 0 0 0 1" fovy="60"/>
      <camera name="chase_camera" pos="-3.0 0 1.8" xyaxes="0 -1 0 0.45 0 0.89" fovy="60" mode="trackcom"/>

      <!-- Wheels: wheelbase 0.512 m, track 0.55 m, radius 0.1651 m, width 0.1143 m. Each has
           its collision ellipsoid (group 3, all of the wheel's mass), a massless terrain sphere
           of the same radius that touches only heightfields (group 3), and a massless tyre
           cylinder of the same radius and width that only the renderers see (group 2). -->
      <body name="front_left_wheel" pos="0.256 0.275 0.1651">
        <joint name="front_left_wheel" class="wheel"/>
        <geom name="front_left_wheel" class="wheel"/>
        <geom name="front_left_wheel_terrain" class="terrain_tyre"/>
        <geom name="front_left_wheel_visual" class="tyre"/>
      </body>
      <body name="front_right_wheel" pos="0.256 -0.275 0.1651">
        <joint name="front_right_wheel" class="wheel"/>
        <geom name="front_right_wheel" class="wheel"/>
        <geom name="front_right_wheel_terrain" class="terrain_tyre"/>
        <geom name="front_right_wheel_visual" class="tyre"/>
      </body>
      <body name="rear_left_wheel" pos="-0.256 0.275 0.1651">
        <joint name="rear_left_wheel" class="wheel"/>
        <geom name="rear_left_wheel" class="wheel"/>
        <geom name="rear_left_wheel_terrain" class="terrain_tyre"/>
        <geom name="rear_left_wheel_visual" class="tyre"/>
      </body>
      <body name="rear_right_wheel" pos="-0.256 -0.275 0.1651">
        <joint name="rear_right_wheel" class="wheel"/>
        <geom name="rear_right_wheel" class="wheel"/>
        <geom name="rear_right_wheel_terrain" class="terrain_tyre"/>
        <geom name="rear_right_wheel_visual" class="tyre"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <!-- One velocity servo per wheel; the drive layer commands the left pair and the right pair
         with the same speed, as each side of the real robot is one motor with a chain. -->
    <velocity name="front_left_wheel_velocity" joint="front_left_wheel" kv="300" forcerange="-80 80" ctrlrange="-8 8"/>
    <velocity name="front_right_wheel_velocity" joint="front_right_wheel" kv="300" forcerange="-80 80" ctrlrange="-8 8"/>
    <velocity name="rear_left_wheel_velocity" joint="rear_left_wheel" kv="300" forcerange="-80 80" ctrlrange="-8 8"/>
    <velocity name="rear_right_wheel_velocity" joint="rear_right_wheel" kv="300" forcerange="-80 80" ctrlrange="-8 8"/>
  </actuator>

  <sensor>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accelerometer" site="imu"/>
    <framequat name="imu_orientation" objtype="site" objname="imu"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0.001 1 0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
