<!--
  Canny: Festo Robotino 3 base, mounting tower, 6-DoF force-torque sensor and a solid hexagonal
  shell (thesis Kollmitz, ch. 3.3). Every number is derived in assets/README.md and mirrored in
  canny_twin/constants.py (tests/test_model.py checks the compiled model against both).

  Frames: body "base" has its origin on the floor below the base centre, x forward, z up. The
  site "ft_sensor" is the sensor's measuring frame 0.522 m above the floor.
-->
<mujoco model="canny">
  <compiler angle="radian" meshdir="meshes" autolimits="true"/>

  <option timestep="0.002" integrator="implicitfast"/>

  <default>
    <default class="canny">
      <default class="visual">
        <geom group="2" contype="0" conaffinity="0" density="0"/>
      </default>
      <!-- Body and shell collide with the world (bit 1) but never with the floor (contype and
           conaffinity 0), so a textured height field costs only the three wheel contacts. -->
      <default class="collision">
        <geom group="3" contype="1" conaffinity="1" density="0" friction="0.4 0.005 0.0001"/>
      </default>
      <!-- Wheels touch only the floor, through explicit frictionless contact pairs that the scene
           declares: they carry the weight and the roller ripple; traction is the drive
           actuators' job, because an omni wheel's rollers make its friction anisotropic, which
           MuJoCo's isotropic contact friction cannot express. -->
      <default class="wheel">
        <geom type="mesh" mesh="wheel" group="3" contype="0" conaffinity="0" condim="1"
          density="0"/>
        <joint type="hinge" axis="0 0 1" damping="0.001"/>
      </default>
      <!-- The chassis' bumper ring, just above the floor: it touches the floor only when a push
           tilts the robot over its small wheel triangle, as the real base's bumper would. -->
      <default class="bumper">
        <geom type="sphere" size="0.01" group="3" contype="0" conaffinity="0" density="0"/>
      </default>
      <default class="led">
        <geom type="sphere" size="0.008" group="2" contype="0" conaffinity="0" density="0"
          rgba="0.1 0.1 0.1 1"/>
      </default>
      <default class="drive">
        <!-- Wheel motor as a velocity servo at the wheel's floor contact: ctrl is the rim speed
             along the rolling tangent (gear), force limited to the motor's traction. -->
        <velocity kv="1500" forcerange="-120 120"/>
      </default>
      <default class="spin">
        <velocity kv="100" gear="-0.06"/>
      </default>
    </default>
  </default>

  <asset>
    <mesh name="shell" file="shell.stl"/>
    <mesh name="wheel" file="wheel.stl"/>
    <material name="shell_acrylic" rgba="0.85 0.9 0.95 0.35"/>
    <material name="aluminium" rgba="0.7 0.72 0.75 1"/>
    <material name="chassis" rgba="0.25 0.27 0.3 1"/>
    <material name="rubber" rgba="0.1 0.1 0.1 1"/>
  </asset>

  <worldbody>
    <body name="base" childclass="canny">
      <freejoint name="base_free"/>
      <inertial pos="0 0 0.12" mass="20" diaginertia="0.307 0.307 0.506"/>
      <geom name="chassis_collision" class="collision" type="cylinder" size="0.225 0.09"
        pos="0 0 0.12"/>
      <geom name="chassis_visual" class="visual" type="cylinder" size="0.225 0.09" pos="0 0 0.12"
        material="chassis"/>
      <geom name="bumper_0" class="bumper" pos="0.2150 0.0000 0.04"/>
      <geom name="bumper_1" class="bumper" pos="0.1075 0.1862 0.04"/>
      <geom name="bumper_2" class="bumper" pos="-0.1075 0.1862 0.04"/>
      <geom name="bumper_3" class="bumper" pos="-0.2150 0.0000 0.04"/>
      <geom name="bumper_4" class="bumper" pos="-0.1075 -0.1862 0.04"/>
      <geom name="bumper_5" class="bumper" pos="0.1075 -0.1862 0.04"/>
      <site name="imu" pos="0 0 0.12"/>
      <site name="laser" pos="0.12 0 0.25" size="0.02"/>
      <geom name="laser_visual" class="visual" type="cylinder" size="0.03 0.02" pos="0.12 0 0.23"
        material="rubber"/>
      <site name="wheel_0_contact" pos="0.0875 0.151554 0"/>
      <site name="wheel_1_contact" pos="-0.175 0 0"/>
      <site name="wheel_2_contact" pos="0.0875 -0.151554 0"/>
      <!-- Two tracking cameras (trackcom: a fixed world offset from the robot's centre of mass,
           so the view turns with neither the robot nor its shell). "follow" looks on from 3.4 m
           at 30 deg elevation: the view for open floors. "overhead" looks down from 2.7 m at 77 deg
           elevation, steep enough that the walls of the rooms (2 m) and of the hallway (1.5 m)
           do not hide the robot even where it touches one: the default of the scenes with walls
           (tests/test_gym_conventions.py). Cameras change no physics. -->
      <camera name="follow" pos="-2.2 -2.2 1.8" xyaxes="0.707 -0.707 0 0.35 0.35 0.87"
        mode="trackcom"/>
      <camera name="overhead" pos="-0.424 -0.424 3.0" xyaxes="0.707 -0.707 0 0.688 0.688 0.229"
        mode="trackcom"/>
      <body name="wheel_0" pos="0.0875 0.151554 0.06" zaxis="0.5 0.866025 0">
        <joint name="wheel_0_spin" class="wheel"/>
        <inertial pos="0 0 0" mass="0.4" diaginertia="0.000413 0.000413 0.00072"/>
        <geom name="wheel_0_collision" class="wheel"/>
        <geom class="visual" type="mesh" mesh="wheel" material="rubber"/>
      </body>
      <body name="wheel_1" pos="-0.175 0 0.06" zaxis="-1 0 0">
        <joint name="wheel_1_spin" class="wheel"/>
        <inertial pos="0 0 0" mass="0.4" diaginertia="0.000413 0.000413 0.00072"/>
        <geom name="wheel_1_collision" class="wheel"/>
        <geom class="visual" type="mesh" mesh="wheel" material="rubber"/>
      </body>
      <body name="wheel_2" pos="0.0875 -0.151554 0.06" zaxis="0.5 -0.866025 0">
        <joint name="wheel_2_spin" class="wheel"/>
        <inertial pos="0 0 0" mass="0.4" diaginertia="0.000413 0.000413 0.00072"/>
        <geom name="wheel_2_collision" class="wheel"/>
        <geom class="visual" type="mesh" mesh="wheel" material="rubber"/>
      </body>
      <body name="tower" pos="0 0 0.21">
        <inertial pos="0 0 0.156" mass="1.5" diaginertia="0.01277 0.01277 0.0012"/>
        <geom name="tower_visual" class="visual" type="cylinder" size="0.04 0.156"
          pos="0 0 0.156" material="aluminium"/>
        <!-- The shell body's frame is the F/T sensor's measuring frame; the six joints are the
             sensor's compliance (canny_twin/mount.py designs the constants). -->
        <body name="shell" pos="0 0 0.312">
          <joint name="mount_x" type="slide" axis="1 0 0" stiffness="71784.9" damping="51.061"/>
          <joint name="mount_y" type="slide" axis="0 1 0" stiffness="71784.9" damping="51.061"/>
          <joint name="mount_z" type="slide" axis="0 0 1" stiffness="157914" damping="125.664"/>
          <joint name="mount_rx" type="hinge" axis="1 0 0" stiffness="2042.72" damping="6.76382"/>
          <joint name="mount_ry" type="hinge" axis="0 1 0" stiffness="2042.72" damping="6.76382"/>
          <joint name="mount_rz" type="hinge" axis="0 0 1" stiffness="1580.18" damping="3.14367"/>
          <inertial pos="0 0 0.278" mass="10" diaginertia="1.14604 1.14604 0.625414"/>
          <site name="ft_sensor" size="0.03"/>
          <geom name="shell_collision" class="collision" type="mesh" mesh="shell"
            pos="0 0 -0.222"/>
          <geom name="shell_visual" class="visual" type="mesh" mesh="shell" pos="0 0 -0.222"
            material="shell_acrylic"/>
          <geom name="led_0" class="led" pos="0.2422 0.0319 0.748"/>
          <geom name="led_1" class="led" pos="0.2422 0.1003 0.748"/>
          <geom name="led_2" class="led" pos="0.2079 0.1596 0.748"/>
          <geom name="led_3" class="led" pos="0.1487 0.1938 0.748"/>
          <geom name="led_4" class="led" pos="0.0935 0.2257 0.748"/>
          <geom name="led_5" class="led" pos="0.0342 0.2599 0.748"/>
          <geom name="led_6" class="led" pos="-0.0342 0.2599 0.748"/>
          <geom name="led_7" class="led" pos="-0.0935 0.2257 0.748"/>
          <geom name="led_8" class="led" pos="-0.1487 0.1938 0.748"/>
          <geom name="led_9" class="led" pos="-0.2079 0.1596 0.748"/>
          <geom name="led_10" class="led" pos="-0.2422 0.1003 0.748"/>
          <geom name="led_11" class="led" pos="-0.2422 0.0319 0.748"/>
          <geom name="led_12" class="led" pos="-0.2422 -0.0319 0.748"/>
          <geom name="led_13" class="led" pos="-0.2422 -0.1003 0.748"/>
          <geom name="led_14" class="led" pos="-0.2079 -0.1596 0.748"/>
          <geom name="led_15" class="led" pos="-0.1487 -0.1938 0.748"/>
          <geom name="led_16" class="led" pos="-0.0935 -0.2257 0.748"/>
          <geom name="led_17" class="led" pos="-0.0342 -0.2599 0.748"/>
          <geom name="led_18" class="led" pos="0.0342 -0.2599 0.748"/>
          <geom name="led_19" class="led" pos="0.0935 -0.2257 0.748"/>
          <geom name="led_20" class="led" pos="0.1487 -0.1938 0.748"/>
          <geom name="led_21" class="led" pos="0.2079 -0.1596 0.748"/>
          <geom name="led_22" class="led" pos="0.2422 -0.1003 0.748"/>
          <geom name="led_23" class="led" pos="0.2422 -0.0319 0.748"/>
        </body>
      </body>
    </body>
  </worldbody>

  <contact>
    <exclude body1="base" body2="shell"/>
  </contact>

  <actuator>
    <velocity name="drive_0" class="drive" site="wheel_0_contact" gear="-0.866025 0.5 0 0 0 0"/>
    <velocity name="drive_1" class="drive" site="wheel_1_contact" gear="0 -1 0 0 0 0"/>
    <velocity name="drive_2" class="drive" site="wheel_2_contact" gear="0.866025 0.5 0 0 0 0"/>
    <velocity name="spin_0" class="spin" joint="wheel_0_spin"/>
    <velocity name="spin_1" class="spin" joint="wheel_1_spin"/>
    <velocity name="spin_2" class="spin" joint="wheel_2_spin"/>
  </actuator>

  <sensor>
    <force name="ft_force" site="ft_sensor"/>
    <torque name="ft_torque" site="ft_sensor"/>
    <accelerometer name="imu_acc" site="imu"/>
    <gyro name="imu_gyro" site="imu"/>
    <!-- Axes of the shell-side sensor frame in the tower flange frame: the reading is rotated
         into the flange frame, as a real sensor reports it (canny_twin/sensors.py). -->
    <framexaxis name="ft_axis_x" objtype="site" objname="ft_sensor" reftype="body"
      refname="tower"/>
    <frameyaxis name="ft_axis_y" objtype="site" objname="ft_sensor" reftype="body"
      refname="tower"/>
    <framezaxis name="ft_axis_z" objtype="site" objname="ft_sensor" reftype="body"
      refname="tower"/>
  </sensor>

  <keyframe>
    <key name="home" qpos="0 0 0 1 0 0 0  0 0 0  0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
