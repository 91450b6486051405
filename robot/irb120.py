"""ABB IRB120-3/0.58: the numbers of the robot model, each with its source.

Sources (see ``shared/IRB120.md``):

* DH table: the 2014 thesis "Robotic Arm Controlling & Simulation in MATLAB Simulink",
  Table 1 (standard DH, here in metres).
* Joint ranges and speeds: ABB datasheet ROB0149EN_D (May 2012) as carried by ROS-Industrial.
* Inertial parameters: ROS-Industrial URDF (CAD estimates without cables, 18.1 kg of 25 kg).
  **Estimates.**
* Acceleration and torque limits: ABB publishes none. The values below are **estimates
  derived from the dynamic model** (see :data:`TORQUE_LIMITS` and
  :func:`robot.dynamics.derive_torque_limits`, which recomputes them; a test keeps the two
  in step).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NAME = "ABB IRB120-3/0.58"
JOINT_NAMES = ("joint_1", "joint_2", "joint_3", "joint_4", "joint_5", "joint_6")
LINK_NAMES = ("base", "link_1", "link_2", "link_3", "link_4", "link_5", "link_6")

# Standard DH rows (d [m], theta offset [rad], a [m], alpha [rad]); theta_i = q_i + offset_i.
DH_D = np.array([0.290, 0.0, 0.0, 0.302, 0.0, 0.072])
DH_THETA_OFFSET = np.array([0.0, -np.pi / 2, 0.0, 0.0, 0.0, np.pi])
DH_A = np.array([0.0, 0.270, 0.070, 0.0, 0.0, 0.0])
DH_ALPHA = np.array([-np.pi / 2, 0.0, -np.pi / 2, np.pi / 2, -np.pi / 2, 0.0])

_DEG = np.pi / 180.0
# Datasheet joint ranges [rad] and speeds [rad/s].
POSITION_LIMITS = (
    np.array(
        [[-165, 165], [-110, 110], [-110, 70], [-160, 160], [-120, 120], [-400, 400]], dtype=float
    )
    * _DEG
)
VELOCITY_LIMITS = np.array([250, 250, 250, 320, 320, 420], dtype=float) * _DEG

# Estimate: reach the datasheet speed from rest in 0.15 s (a brisk but plausible ramp for a
# small arm; the brochure's 28 m/s^2 TCP acceleration bounds the result, see tests).
ACCELERATION_RAMP_TIME = 0.15
ACCELERATION_LIMITS = VELOCITY_LIMITS / ACCELERATION_RAMP_TIME

# Product spec wrist-load inertia limits [kg m^2] (axes 5 and 6), used in the derivation below.
WRIST_LOAD_INERTIA = np.array([0.0, 0.0, 0.0, 0.0, 0.175, 0.085])

# Estimated torque limits [N m], derived in robot.dynamics.derive_torque_limits:
#   tau_max_i = 1.5 * max_q |g_i(q)| + (max_q M_ii(q) + J_i) * v_max_i / 0.25 s
# with the 3 kg rated payload at the brush tip and the spec's wrist-load inertias J_i, maxima
# over 4,000 seeded random poses within the joint limits: hold the payload anywhere with 50 %
# margin, and on top reach the datasheet speed in a quarter of a second. Rounded up to
# 0.5 N m. ESTIMATES, not ABB figures; a test re-derives them.
TORQUE_LIMITS = np.array([50.0, 120.5, 50.0, 12.0, 15.5, 3.0])
TORQUE_DERIVATION = {
    "gravity_margin": 1.5,
    "speed_ramp_time": 0.25,
    "payload_mass": 3.0,
    "samples": 4000,
    "seed": 0,
}

RATED_PAYLOAD = 3.0  # kg
ROBOT_MASS = 25.0  # kg (datasheet); the CAD links below sum to 18.1 kg
REACH_WRIST_CENTRE = 0.270 + float(np.hypot(0.070, 0.302))  # 0.580 m
TCP_MAX_SPEED = 6.2  # m/s, brochure (sanity bound only)
TCP_MAX_ACCELERATION = 28.0  # m/s^2, brochure (sanity bound only)


@dataclass(frozen=True)
class LinkInertia:
    """Mass [kg], centre of mass [m] and inertia about the COM [kg m^2], URDF link frame."""

    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]  # Ixx, Iyy, Izz, Ixy, Ixz, Iyz


# ROS-I URDF inertials (link frames parallel to the base at q = 0). Estimates.
LINK_INERTIAS: dict[str, LinkInertia] = {
    "base": LinkInertia(
        6.215,
        (-0.04204, 8.01e-5, 0.07964),
        (0.0247272, 0.0491285, 0.0472376, -8.0784e-5, 0.00130902, -8.0419e-6),
    ),
    "link_1": LinkInertia(
        3.067,
        (9.77e-5, -0.00012, 0.23841),
        (0.0142175, 0.0144041, 0.0104533, -1.28579e-5, -2.31364e-5, 1.93404e-5),
    ),
    "link_2": LinkInertia(
        3.909,
        (0.00078, -0.00212, 0.10124),
        (0.0603111, 0.041569, 0.0259548, 9.83431e-6, 5.72407e-5, -0.00050497),
    ),
    "link_3": LinkInertia(
        2.944,
        (0.02281, 0.00106, 0.05791),
        (0.00835606, 0.016713, 0.0126984, -8.01545e-5, 0.00142884, -0.000182227),
    ),
    "link_4": LinkInertia(
        1.328,
        (0.2247, 0.00015, 0.00041),
        (0.00284661, 0.00401346, 0.0052535, -2.12765e-5, -1.6435e-5, 1.31336e-5),
    ),
    "link_5": LinkInertia(
        0.546,
        (-0.00109, 3.68e-5, 6.22e-5),
        (0.000404891, 0.000892825, 0.000815468, 1.61943e-6, 8.46805e-7, -1.51792e-8),
    ),
    # Inertia of link 6 is the URDF's placeholder 0.001 kg m^2.
    "link_6": LinkInertia(0.137, (-0.00706, -0.00017, -1.32e-6), (0.001, 0.001, 0.001, 0, 0, 0)),
}

# Origins of the URDF link frames in the base frame at q = 0 (axes parallel to the base).
LINK_ORIGINS_AT_ZERO: dict[str, tuple[float, float, float]] = {
    "base": (0.0, 0.0, 0.0),
    "link_1": (0.0, 0.0, 0.0),
    "link_2": (0.0, 0.0, 0.29),
    "link_3": (0.0, 0.0, 0.56),
    "link_4": (0.0, 0.0, 0.63),
    "link_5": (0.302, 0.0, 0.63),
    "link_6": (0.374, 0.0, 0.63),
}


@dataclass(frozen=True)
class Capsule:
    """A capsule: radius [m] and segment end points [m] in a URDF link frame."""

    radius: float
    p0: tuple[float, float, float]
    p1: tuple[float, float, float]


# Enclosing capsules fitted to the ROS-I collision meshes (conservative).
LINK_CAPSULES: dict[str, Capsule] = {
    "base": Capsule(0.125, (-0.117, 0, 0.083), (0.059, 0, 0.083)),
    "link_1": Capsule(0.117, (0, 0, 0.164), (0, 0, 0.256)),
    "link_2": Capsule(0.131, (0, 0, -0.027), (0, 0, 0.239)),
    "link_3": Capsule(0.114, (-0.016, 0, 0.046), (0.072, 0, 0.046)),
    "link_4": Capsule(0.080, (0.156, 0, 0.008), (0.295, 0, 0.008)),
    "link_5": Capsule(0.055, (-0.029, 0, 0), (0.030, 0, 0)),
}
# Link 6 is a disc at the flange: radius 0.022 m, 14 mm thick along the flange axis (link x).
FLANGE_DISC_RADIUS = 0.022
FLANGE_DISC_THICKNESS = 0.014

# Self-collision pairs worth checking (ROS-I SRDF disables adjacent / never-colliding ones).
SELF_COLLISION_PAIRS: tuple[tuple[str, str], ...] = (
    ("base", "link_3"),
    ("base", "link_4"),
    ("base", "link_5"),
    ("base", "link_6"),
    ("link_1", "link_3"),
    ("link_1", "link_4"),
    ("link_1", "link_5"),
    ("link_1", "link_6"),
    ("link_2", "link_4"),
)
# The brush is checked against every link except 5 and 6 (which carry it).
TOOL_COLLISION_LINKS = ("base", "link_1", "link_2", "link_3", "link_4")

# Closed-form IK parameters ("OPW", Brandstoetter et al. 2014), from rs-opw-kinematics.
OPW = {
    "a1": 0.0,
    "a2": -0.070,
    "b": 0.0,
    "c1": 0.290,
    "c2": 0.270,
    "c3": 0.302,
    "c4": 0.072,
}
OPW_OFFSETS = np.array([0.0, 0.0, -np.pi / 2, 0.0, 0.0, 0.0])
