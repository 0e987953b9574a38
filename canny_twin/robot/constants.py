"""Names and physical numbers of the Canny twin, in one place.

Every number here is derived (with its source) in ``assets/README.md``; code elsewhere imports
these constants instead of repeating literals, and ``tests/test_model.py`` checks the compiled
MuJoCo model against them. Lengths in metres, masses in kg, times in seconds, SI throughout.

Frames: the robot frame ``base`` sits on the floor below the base centre, x forward, z up. The
sensor frame ``ft_sensor`` is the measuring frame of the F/T sensor, SENSOR_HEIGHT above the
base frame, axes parallel to the base frame at rest (thesis Sec. 3.4.1: "the z-axis points
vertically up").
"""

from __future__ import annotations

import math

# --- Simulation rates --------------------------------------------------------------------------
TIMESTEP = 0.002  # physics step; resolves the 20 Hz mount mode with 25 steps per period
CONTROL_HZ = 50.0  # F/T, IMU and command rate of the real robot (thesis Sec. 3.5.1)
FRAME_SKIP = round(1.0 / (CONTROL_HZ * TIMESTEP))  # physics steps per control step (10)
GRAVITY = 9.81

# --- Festo Robotino base -----------------------------------------------------------------------
BASE_RADIUS = 0.225  # Robotino 3: 450 mm diameter
BASE_HEIGHT = 0.21  # chassis top plate above the floor (the chassis spans 0.03 to 0.21 m)
BASE_CLEARANCE = 0.03  # chassis bottom above the floor
BASE_MASS = 20.0  # Robotino 3 incl. batteries (DESIGN.md: about 20 kg); the tower is extra
WHEEL_RADIUS = 0.060  # omni wheel, 120 mm diameter (assumption, see assets/README.md)
WHEEL_WIDTH = 0.04
WHEEL_DISTANCE = 0.175  # wheel contact points from the base centre
WHEEL_ANGLES = (math.radians(60.0), math.radians(180.0), math.radians(300.0))  # wheel positions
WHEEL_MASS = 0.4
WHEEL_ROLLERS = 10  # lobes of the roller envelope per wheel revolution (2 rows x 5 rollers)
WHEEL_RIPPLE = 0.0006  # peak-to-valley of the roller envelope, m (assumption)
WHEEL_CROWN = (
    0.003  # barrel shape of the rollers: edge radius below the middle ring, m (assumption)
)
WHEEL_MAX_SPEED = 1.41  # rim speed limit, m/s: motor 3600 rpm / 16 gear * 2 pi * 0.06 m
WHEEL_MAX_FORCE = 120.0  # traction limit of a wheel motor at the rim, N

# Command limits of the twin's velocity controller: assumptions with headroom above the thesis'
# teleoperation range (|v| <= 0.75 m/s, |w| <= 1.5 rad/s), so those commands pass unclipped
MAX_LIN_VEL = 1.0
MAX_ANG_VEL = 2.5
MAX_LIN_ACC = 1.5  # m/s^2, ramp applied per control step
MAX_ANG_ACC = 4.0  # rad/s^2
# The joystick range of the thesis' experiments (Sec. 3.5.1: |v| <= 0.75 m/s, |omega| <= 1.5
# rad/s): the action box of the force and push environments and the teleoperator's limits.
TELEOP_MAX_LIN_VEL = 0.75
TELEOP_MAX_ANG_VEL = 1.5
# Tipping. With the wheels' contact points on a circle of WHEEL_DISTANCE, the nearest edge of the
# support triangle is WHEEL_DISTANCE * cos(60 deg) = 0.0875 m from the centre, and the whole
# robot's centre of mass sits 0.336 m above the floor (the compiled model's subtree COM of the
# base, tests/test_tipping.py). Statically it tips at atan(0.0875 / 0.336) = 14.6 deg, and a
# steady horizontal acceleration of g * 0.0875 / 0.336 = 2.55 m/s^2 towards an edge lifts a
# wheel. The velocity controller's ramps (MAX_LIN_ACC per axis) stay below that, but a turning
# drive adds the centripetal v * omega (1.6 m/s^2 at the teleoperation corner), so in-range
# commands can tip the twin as they can tip the real 1.3 m tall robot: every environment ends an
# episode once the base tilts past TIPPED_TILT (the COM is then outside the support triangle)
# and says so in info["tipped"].
TIPPED_TILT = math.radians(15.0)
DRIVE_KV = 1500.0  # N per (m/s) of rim-speed error: velocity servo gain of each wheel motor

# --- Mounting tower and F/T sensor ---------------------------------------------------------------
SENSOR_HEIGHT = 0.522  # sensor frame above the base frame (public collision code)
TOWER_MASS = 1.5  # the part of the tower above the base top plate

# --- Hexagonal shell ---------------------------------------------------------------------------
SHELL_CIRCUMRADIUS = 0.275  # public collision code: robot radius 0.275 m
SHELL_INRADIUS = SHELL_CIRCUMRADIUS * math.cos(math.pi / 6.0)  # 0.238 m
# Equal-area cylinder of the hexagon: R = sqrt(3*sqrt(3)/(2*pi)) * circumradius = 0.250 m,
# the public planning code's robot radius, used by Eq. 3.5.
SHELL_CYLINDER_RADIUS = math.sqrt(3.0 * math.sqrt(3.0) / (2.0 * math.pi)) * SHELL_CIRCUMRADIUS
SHELL_LENGTH = 1.0  # public planning code: length 1 m
SHELL_BOTTOM = 0.30  # shell lower edge above the floor, just above the base top plate
SHELL_TOP = SHELL_BOTTOM + SHELL_LENGTH
SHELL_MASS = 10.0  # public planning code: 10 kg
# Sliding friction of the robot's collision geoms (acrylic shell, aluminium chassis; the collision
# default of assets/canny.xml) and of the furnished rooms' geoms (wood, laminate, painted walls:
# 0.25-0.5 and 0.2-0.4 in friction tables). MuJoCo takes the larger of two geoms' values, so
# both are set: its default of 1 is rubber on rubber and tilts the force of an oblique impact by
# up to 45 deg off the surface normal, which is where collision examples take their heading
# from. The hallway's walls and boxes (chapter 5, model.Box) keep MuJoCo's default: the push
# study's figures (Table 5.1, the PPO baseline) were calibrated with it.
CONTACT_FRICTION = 0.4
# A flat face points forward: side faces have outward normals at 0, 60, ..., 300 degrees.
SHELL_FACE_ANGLES = tuple(math.radians(60.0 * i) for i in range(6))
SHELL_COM_HEIGHT = SHELL_BOTTOM + 0.5 * SHELL_LENGTH  # thin uniform tube: centre of the prism
SHELL_COM_ABOVE_SENSOR = SHELL_COM_HEIGHT - SENSOR_HEIGHT  # d of Fig. 3.3 (0.278 m)

# Compliant mount design targets (the sensor is the only elasticity, Sec. 3.4.1).
MOUNT_ROCK_HZ = 5.0  # lower coupled x_l/y_phi mode: visible at 50 Hz (Fig. 3.4)
MOUNT_SWAY_HZ = 18.0  # upper coupled mode (mostly translation at the mount)
MOUNT_AXIAL_HZ = 20.0  # z_l
MOUNT_TWIST_HZ = 8.0  # z_phi
MOUNT_DAMPING_RATIO = 0.05  # every mode: a lightly damped aluminium-acrylic structure (assumption)

# --- LEDs and laser ----------------------------------------------------------------------------
LED_COUNT = 24  # LEDs along the shell's upper rim
LED_HEIGHT = SHELL_TOP - 0.03
LASER_HEIGHT = 0.25  # planar laser scan plane above the floor, in front of the tower
LASER_FORWARD = 0.12  # laser origin ahead of the base centre
LASER_RAYS = 360  # public map plugin: 360 rays
LASER_FOV = 2.0 * math.pi  # simulated scan covers the full circle like the public map plugin
LASER_RANGE = 10.0  # m
LASER_SIGMA = 0.01  # m, range noise (public map plugin)

# --- Sensor noise (assumptions; see assets/README.md) ------------------------------------------
FT_FORCE_SIGMA = 0.06  # N, white noise per force component at 50 Hz
FT_TORQUE_SIGMA = 0.003  # N m
IMU_ACC_SIGMA = 0.03  # m/s^2
IMU_GYRO_SIGMA = 0.002  # rad/s

# --- MJCF names (resolved to ids once after compiling) -----------------------------------------
ROBOT_XML = "canny.xml"
SCENE_XML = "scene.xml"
SHELL_MESH = "meshes/shell.stl"

BASE_BODY = "base"
TOWER_BODY = "tower"
SHELL_BODY = "shell"
WHEEL_BODIES = ("wheel_0", "wheel_1", "wheel_2")
WHEEL_JOINTS = ("wheel_0_spin", "wheel_1_spin", "wheel_2_spin")
BASE_JOINT = "base_free"
MOUNT_JOINTS = ("mount_x", "mount_y", "mount_z", "mount_rx", "mount_ry", "mount_rz")
SHELL_GEOM = "shell_collision"
FT_SITE = "ft_sensor"
IMU_SITE = "imu"
LASER_SITE = "laser"
WHEEL_CONTACT_SITES = ("wheel_0_contact", "wheel_1_contact", "wheel_2_contact")
FT_FORCE_SENSOR = "ft_force"
FT_TORQUE_SENSOR = "ft_torque"
IMU_ACC_SENSOR = "imu_acc"
IMU_GYRO_SENSOR = "imu_gyro"
FT_AXIS_SENSORS = ("ft_axis_x", "ft_axis_y", "ft_axis_z")
DRIVE_ACTUATORS = ("drive_0", "drive_1", "drive_2")
SPIN_ACTUATORS = ("spin_0", "spin_1", "spin_2")
LED_GEOMS = tuple(f"led_{i}" for i in range(LED_COUNT))
FLOOR_GEOM = "floor"
HOME_KEY = "home"
