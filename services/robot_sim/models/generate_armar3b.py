"""Generate ``armar3b.xml``, the flat MJCF model of ARMAR-IIIb, from the reference tables.

The numbers come from ``shared/reference/armar3b.md`` ([S3U] kinematics and limits, §1–§4).
Conventions of the reference are kept: base frame x = robot's right, y = forward, z = up;
every body has identity orientation at the zero pose, so a body's ``pos`` is the offset of
its joint anchor from the parent's and a joint's ``axis`` is the tabled base-frame axis.
The left side is generated from the right one by the mirror x -> -x: positions p -> M p,
rotation axes a -> -M a (axial vectors), frames R -> M R diag(1, -1, 1); only the joint
limits are taken per side from the tables.

Gravity: every moving robot body has ``gravcomp="1"`` and the arm, hip, head and eye joints
``actuatorgravcomp``, i.e. the joint controllers hold the weight of the robot's own links (as
the real position-controlled robot does) and this compensation counts as actuator force.
Payloads and contacts are not compensated. It is joint-space, so the wrist F/T sensors still
read the full weight of the hand beyond them.

Run ``python -m services.robot_sim.models.generate_armar3b`` after editing this file; the
generated XML is committed next to it and is what every service loads.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

MODEL_PATH = Path(__file__).with_name("armar3b.xml")

C15 = math.cos(math.radians(15.0))
S15 = math.sin(math.radians(15.0))
MIRROR = np.diag([-1.0, 1.0, 1.0])
HALF_PI = math.pi / 2

# Right hand base frame ("Hand R Base") in base-frame axes at zero pose (reference §2.1):
# columns are the hand x (back of the hand, -x = palm normal), y (across the fingers,
# index at -y) and z (along the fingers) axes.
R_HAND_RIGHT = np.array([[S15, -C15, 0.0], [0.0, 0.0, 1.0], [-C15, -S15, 0.0]])

# Estimated realistic hand masses (reference §1.6: 5-10 g per J0 link, 20-50 g per J1 link,
# 0.2-0.4 kg per palm part) and the F/T sensor with its adapter (not in the reference).
MASS_FINGER_J0 = 0.008
MASS_FINGER_J1 = {"thumb": 0.035, "index": 0.035, "middle": 0.035, "ring": 0.031, "pinkie": 0.026}
MASS_PALM_1 = 0.30
MASS_PALM_2 = 0.20
MASS_FT_SENSOR = 0.10
MASS_WRIST_2 = 0.02  # the reference gives 0 (the hand carries it); MuJoCo needs a mass

# Finger geometry, hand frame, metres (reference §2.2-§2.3).
FINGER_J1_LENGTH = {"thumb": 0.0588, "index": 0.0588, "middle": 0.0588, "ring": 0.0513, "pinkie": 0.0438}
FINGER_J0_Y = {"index": -0.0135, "middle": 0.0135, "ring": 0.0375, "pinkie": 0.0595}
FINGER_J0_Z_FROM_PALM_2 = {"index": 0.0402, "middle": 0.0404, "ring": 0.0404, "pinkie": 0.0404}
PALM_2_ANCHOR = np.array([-0.0087, -0.0135, 0.06525])
THUMB_J0_ANCHOR = np.array([-0.0489, 0.0, 0.06525])
SEGMENT_J0 = 0.0402
RADIUS_J0 = 0.005
RADIUS_J1 = 0.0085
DISTAL_BACK_OFFSET = 0.004  # the distal part's centre line lies 4 mm behind the joint axes
MARKER_IN_HAND = np.array([-0.035, -0.050, 0.065])  # [S3U] "Marker R", 5 mm further out
MARKER_RADIUS = 0.025
TCP_IN_HAND = np.array([0.0, 0.0, 0.130])

DIGITS = ("thumb", "index", "middle", "ring", "pinkie")

# Arm joints, right side (reference §1.4): name stem, offset from parent (m), axis, mass,
# CoM offset (m), inertia diagonal. Limits per side below.
ARM_CHAIN = (
    ("Shoulder_1", (0.232, -0.035, 0.485), (-1, 0, 0), 3.65, (-0.0376, -0.0006, 0.0102), (0.0157, 0.0127, 0.0157)),
    ("Shoulder_2", (0, 0, 0), (0, -1, 0), 2.5, (-0.0034, 0.0001, -0.0239), (0.00451, 0.00447, 0.00435)),
    ("Upperarm", (0, 0, 0), (-S15, 0, C15), 1.55685, (0.0431, 0.0007, -0.1627), (0.0121, 0.0129, 0.00249)),
    ("Elbow", (0.0802, 0.020, -0.2994), (C15, 0, S15), 1.15744, (0, 0, 0), (0.000876, 0.00086, 0.00106)),
    ("Underarm", (0.0072, 0, 0.0019), (0, -1, 0), 2.26566, (0.0018, 0.1482, -0.0011), (0.00949, 0.00334, 0.00949)),
    ("Wrist_1", (0, 0.240, 0), (S15, 0, -C15), 1.29945, (0.0001, 0, -0.0005), (0.000394, 0.00055, 0.000281)),
    ("Wrist_2", (0, 0, 0), (-C15, 0, -S15), MASS_WRIST_2, (0, 0, 0), (1e-5, 1e-5, 1e-5)),
)
ARM_LIMITS = {
    "R": {
        "Shoulder_1": (-1.8675, 0.7330), "Shoulder_2": (-0.2443, 1.6581), "Upperarm": (-1.9024, 1.2217),
        "Elbow": (-1.5708, 0.5236), "Underarm": (-1.5708, 3.4907), "Wrist_1": (-0.3892, 0.3979),
        "Wrist_2": (-0.5411, 0.6458),
    },
    "L": {
        "Shoulder_1": (-1.8675, 0.7330), "Shoulder_2": (-0.2443, 1.6581), "Upperarm": (-1.2217, 1.2217),
        "Elbow": (-1.5708, 0.3316), "Underarm": (-1.5708, 2.7576), "Wrist_1": (-0.5061, 0.5236),
        "Wrist_2": (-0.6632, 0.7679),
    },
}
HAND_FLANGE_OFFSET = (0.0, 0.040, 0.0)  # [S3U]: flange 40 mm beyond the wrist centre

# Position servo gains (N·m/rad or N/m), force limits and reflected rotor inertia (armature).
SERVO = {
    "X_Platform": (20000.0, 2000.0, 5.0), "Y_Platform": (20000.0, 2000.0, 5.0),
    "Yaw_Platform": (5000.0, 1000.0, 2.0),
    "Hip_Pitch": (8000.0, 600.0, 0.5), "Hip_Roll": (8000.0, 600.0, 0.5), "Hip_Yaw": (5000.0, 400.0, 0.5),
    "Neck_1_Pitch": (800.0, 40.0, 0.05), "Neck_2_Roll": (800.0, 40.0, 0.05), "Neck_3_Yaw": (500.0, 30.0, 0.05),
    "Head_Tilt": (500.0, 30.0, 0.05), "Cameras": (50.0, 3.0, 0.005),
    "Eye_Left": (30.0, 2.0, 0.003), "Eye_Right": (30.0, 2.0, 0.003),
    "Shoulder_1": (5000.0, 120.0, 0.2), "Shoulder_2": (5000.0, 120.0, 0.2), "Upperarm": (3000.0, 60.0, 0.1),
    "Elbow": (3000.0, 60.0, 0.1), "Underarm": (1000.0, 30.0, 0.05),
    "Wrist_1": (1000.0, 30.0, 0.05), "Wrist_2": (1000.0, 30.0, 0.05),
}

# Pneumatic hand actuators: stiffness N·m/rad, damping N·m·s/rad, torque limit N·m,
# pressure lag time constant s. Compliant, as the fluidic actuators are (reference §2.4).
HAND_PRESSURE_TAU = 0.08
HAND_SERVO = {
    "finger": (1.0, 0.04, 0.6),
    "ring_pinkie": (2.0, 0.08, 1.2),
    "palm": (10.0, 0.3, 3.0),
}
HAND_JOINT_ARMATURE = 0.0005
HAND_JOINT_DAMPING = 0.02

# Materials: desaturated greys and a blue-grey; saturated red only on the markers.
MATERIALS = {
    "armar_dark": "0.22 0.23 0.25 1",
    "armar_mid": "0.50 0.51 0.53 1",
    "armar_light": "0.70 0.71 0.72 1",
    "armar_blue": "0.30 0.36 0.46 1",
    "armar_eye": "0.08 0.08 0.09 1",
    "armar_marker": "1 0 0 1",
    "armar_floor": "0.42 0.42 0.40 1",
}

# Collision bits: robot geoms collide with ordinary geoms (contype bit 0) but not with each other.
ROBOT_CONTYPE = "2"
ROBOT_CONAFFINITY = "1"


def fmt(values) -> str:
    """Format numbers for the XML, 9 significant digits, no negative zero."""
    out = []
    for v in np.atleast_1d(np.asarray(values, dtype=float)):
        v = 0.0 if abs(v) < 1e-12 else v
        out.append(f"{v:.9g}")
    return " ".join(out)


def quat_of(rotation: np.ndarray) -> str:
    """MuJoCo (w, x, y, z) quaternion of a rotation matrix."""
    x, y, z, w = Rotation.from_matrix(rotation).as_quat()
    if w < 0:
        w, x, y, z = -w, -x, -y, -z
    return fmt([w, x, y, z])


@dataclass(frozen=True)
class Side:
    """Geometry of one side of the robot: 'R' or 'L'."""

    code: str

    @property
    def word(self) -> str:
        return "right" if self.code == "R" else "left"

    def pos(self, p) -> np.ndarray:
        """A right-side position, mirrored for the left side."""
        p = np.asarray(p, dtype=float)
        return p if self.code == "R" else MIRROR @ p

    def axis(self, a) -> np.ndarray:
        """A right-side rotation axis (axial vector), mirrored for the left side."""
        a = np.asarray(a, dtype=float)
        a = a / np.linalg.norm(a)
        return a if self.code == "R" else -MIRROR @ a

    @property
    def hand_rotation(self) -> np.ndarray:
        """Hand base frame axes in base-frame coordinates (columns x, y, z)."""
        if self.code == "R":
            return R_HAND_RIGHT
        return MIRROR @ R_HAND_RIGHT @ np.diag([1.0, -1.0, 1.0])

    def hand_vec(self, p_hand) -> np.ndarray:
        """A hand-frame vector of the right hand, for this side, in base-frame axes.

        The left hand is the right one with y negated in hand coordinates (reference §2.2).
        """
        p = np.asarray(p_hand, dtype=float)
        if self.code == "L":
            p = p * np.array([1.0, -1.0, 1.0])
        return self.hand_rotation @ p

    def hand_axis(self, a_hand) -> np.ndarray:
        """A hand-frame joint axis; axes keep their hand-frame sign on both hands (§2.2)."""
        return self.hand_rotation @ np.asarray(a_hand, dtype=float)


def sub(parent: ET.Element, tag: str, **attrs) -> ET.Element:
    return ET.SubElement(parent, tag, {k: v for k, v in attrs.items() if v is not None})


def inertial(body: ET.Element, mass: float, com, diag, quat: str | None = None) -> None:
    sub(body, "inertial", pos=fmt(com), quat=quat, mass=fmt(mass), diaginertia=fmt(diag))


def hinge(body: ET.Element, name: str, axis, limits, armature: float, damping: float = 0.0,
          gravcomp: bool = False) -> None:
    sub(body, "joint", name=name, type="hinge", axis=fmt(axis), range=fmt(limits),
        armature=fmt(armature), damping=fmt(damping) if damping else None,
        actuatorgravcomp="true" if gravcomp else None)


def geom(body: ET.Element, name: str, material: str, collide: bool = True, **attrs) -> ET.Element:
    if collide:
        attrs.update(contype=ROBOT_CONTYPE, conaffinity=ROBOT_CONAFFINITY)
    else:
        attrs.update(contype="0", conaffinity="0", group="1", mass="0")
    return sub(body, "geom", name=name, material=material, **attrs)


def box_inertia(mass: float, size) -> np.ndarray:
    """Diagonal inertia of a solid box of full edge lengths ``size`` (kg·m²)."""
    a, b, c = size
    return mass / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])


def rod_inertia(mass: float, length: float, radius: float) -> np.ndarray:
    """Diagonal inertia of a solid cylinder along its local z axis (kg·m²)."""
    transverse = mass * (3 * radius**2 + length**2) / 12.0
    return np.array([transverse, transverse, mass * radius**2 / 2.0])


def _hand_box_placement(side: Side, lo, hi, origin) -> tuple[str, str, str]:
    """pos, quat, half-size of a hand-aligned box given by min/max corners in right-hand
    coordinates (m), relative to the body whose anchor is ``origin`` (hand coordinates)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    centre = side.hand_vec((lo + hi) / 2 - origin)
    return fmt(centre), quat_of(side.hand_rotation), fmt((hi - lo) / 2)


def hand_box(body: ET.Element, side: Side, name: str, lo, hi, origin, material: str) -> None:
    """A hand-aligned collision box."""
    pos, quat, half = _hand_box_placement(side, lo, hi, origin)
    geom(body, name, material, type="box", pos=pos, quat=quat, size=half)


def touch_zone(body: ET.Element, side: Side, name: str, lo, hi, origin) -> None:
    """A hand-aligned box site: the volume a ``touch`` sensor collects contacts from."""
    pos, quat, half = _hand_box_placement(side, lo, hi, origin)
    sub(body, "site", name=name, type="box", pos=pos, quat=quat, size=half, group="4", rgba="0 0.6 0.9 0.25")


# ---------------------------------------------------------------------------------------
# Robot parts
# ---------------------------------------------------------------------------------------

def build_platform(world: ET.Element) -> ET.Element:
    """X/Y slides and yaw hinge on three bodies (Pinocchio merges joints sharing a body)."""
    carriage_x = sub(world, "body", name="platform_x_carriage", pos="0 0 0")
    sub(carriage_x, "joint", name="X_Platform", type="slide", axis="1 0 0", armature=fmt(SERVO["X_Platform"][2]))
    inertial(carriage_x, 0.1, (0, 0, 0), (1e-3, 1e-3, 1e-3))
    carriage_y = sub(carriage_x, "body", name="platform_y_carriage", pos="0 0 0")
    sub(carriage_y, "joint", name="Y_Platform", type="slide", axis="0 1 0", armature=fmt(SERVO["Y_Platform"][2]))
    inertial(carriage_y, 0.1, (0, 0, 0), (1e-3, 1e-3, 1e-3))
    platform = sub(carriage_y, "body", name="platform", pos="0 0 0")
    hinge(platform, "Yaw_Platform", (0, 0, 1), (-2 * math.pi, 2 * math.pi), SERVO["Yaw_Platform"][2])
    inertial(platform, 100.0, (0, 0, 0.2), (11.5, 11.4, 7.7))
    # Collision hull 677 x 682 x 954 mm, lifted 20 mm off the floor (the wheels are virtual).
    geom(platform, "platform_body", "armar_dark", type="box", pos="0.0025 0.008 0.47", size="0.3385 0.341 0.45")
    geom(platform, "platform_top", "armar_mid", type="cylinder", pos="0 0.158 0.93", size="0.12 0.01",
         collide=False)
    return platform


def build_hip(platform: ET.Element) -> ET.Element:
    """Hip pitch, roll, yaw (axes intersect at one point, reference §1.2); returns the torso."""
    pitch = sub(platform, "body", name="hip_pitch_link", pos="0 0.158 0.89", gravcomp="1")
    hinge(pitch, "Hip_Pitch", (1, 0, 0), (-0.7854, 0.7854), SERVO["Hip_Pitch"][2], gravcomp=True)
    inertial(pitch, 10.0, (-0.0205, -0.004, 0.0206), (0.0291, 0.158, 0.158))
    geom(pitch, "hip_pitch_shell", "armar_mid", type="capsule", fromto="-0.15 0 0 0.15 0 0", size="0.055")
    roll = sub(pitch, "body", name="hip_roll_link", pos="0 0 0", gravcomp="1")
    hinge(roll, "Hip_Roll", (0, 1, 0), (-0.7854, 0.7854), SERVO["Hip_Roll"][2], gravcomp=True)
    inertial(roll, 10.0, (0.0032, -0.0305, 0.0308), (0.065, 0.0811, 0.0836))
    geom(roll, "hip_roll_shell", "armar_dark", type="cylinder", pos="0 -0.03 0.03", size="0.09 0.06")
    torso = sub(roll, "body", name="torso", pos="0 0 0", gravcomp="1")
    hinge(torso, "Hip_Yaw", (0, 0, 1), (-2.2689, 2.2689), SERVO["Hip_Yaw"][2], gravcomp=True)
    inertial(torso, 15.415, (0.0001, -0.0516, 0.3267), (0.591, 0.647, 0.279))
    # Hull (-181..181, -41..254, 911..1522) mm; a waist and a chest box.
    geom(torso, "torso_waist", "armar_dark", type="box", pos="0 -0.05 0.13", size="0.12 0.11 0.10")
    geom(torso, "torso_chest", "armar_blue", type="box", pos="0 -0.05 0.40", size="0.17 0.13 0.20")
    return torso


def build_head(torso: ET.Element) -> None:
    """Neck (4), common eye tilt and two eye pans with wide and foveal cameras (§1.3, §3)."""
    base = sub(torso, "body", name="head_base", pos="0 -0.035 0.603", gravcomp="1")
    inertial(base, 4.0, (0.0007, 0.0003, -0.0261), (0.00756, 0.0045, 0.00803))
    geom(base, "head_base_shell", "armar_mid", type="box", pos="0 0 -0.035", size="0.043 0.06 0.035")
    neck_1 = sub(base, "body", name="neck_1_link", pos="0 0 0", gravcomp="1")
    hinge(neck_1, "Neck_1_Pitch", (-1, 0, 0), (-0.7854, 0.6458), SERVO["Neck_1_Pitch"][2], gravcomp=True)
    inertial(neck_1, 4.0, (0.0019, -0.0002, 0.0059), (0.0014, 0.00942, 0.00966))
    geom(neck_1, "neck_1_shell", "armar_dark", type="capsule", fromto="-0.06 0 0 0.06 0 0", size="0.022")
    neck_2 = sub(neck_1, "body", name="neck_2_link", pos="0 0 0", gravcomp="1")
    hinge(neck_2, "Neck_2_Roll", (0, 1, 0), (-0.7854, 0.7854), SERVO["Neck_2_Roll"][2], gravcomp=True)
    inertial(neck_2, 2.0, (0.0001, -0.0086, 0.025), (0.00294, 0.0027, 0.00187))
    geom(neck_2, "neck_2_shell", "armar_mid", type="box", pos="0 -0.007 0.025", size="0.033 0.035 0.035")
    neck_3 = sub(neck_2, "body", name="neck_3_link", pos="0 0 0", gravcomp="1")
    hinge(neck_3, "Neck_3_Yaw", (0, 0, -1), (-2.0944, 2.0944), SERVO["Neck_3_Yaw"][2], gravcomp=True)
    inertial(neck_3, 2.0, (0, -0.0002, 0.0811), (0.00382, 0.00178, 0.00238))
    geom(neck_3, "neck_3_shell", "armar_dark", type="cylinder", pos="0 0 0.075", size="0.02 0.04")
    head = sub(neck_3, "body", name="head", pos="0 0 0.12", gravcomp="1")
    hinge(head, "Head_Tilt", (1, 0, 0), (-0.7854, 0.7854), SERVO["Head_Tilt"][2], gravcomp=True)
    inertial(head, 6.79877, (0, 0.0482, 0.0556), (0.051, 0.0637, 0.0507))
    # Head shell hull x -118..118, y -43..140, z -63..174 mm from this anchor; the front is
    # left open around the eyes so the cameras see out (skull behind, a chin and a brow).
    geom(head, "head_skull", "armar_light", type="box", pos="0 0.02 0.0555", size="0.11 0.062 0.118")
    geom(head, "head_chin", "armar_mid", type="box", pos="0 0.1 -0.025", size="0.085 0.02 0.032")
    geom(head, "head_brow", "armar_mid", type="box", pos="0 0.1 0.125", size="0.095 0.02 0.018")
    # Head IMU: head centre + 10 mm up; axes x = forward, y = left, z = up (§4).
    imu_frame = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    sub(head, "site", name="head_imu", pos="0 0 0.0645", quat=quat_of(imu_frame), size="0.008", group="4")
    tilt = sub(head, "body", name="eye_tilt_link", pos="0 0.1 0.0545", gravcomp="1")
    hinge(tilt, "Cameras", (1, 0, 0), (-0.3491, 0.0873), SERVO["Cameras"][2], gravcomp=True)
    inertial(tilt, 0.2, (0, 0, 0), (1.33e-5, 2.17e-5, 2.17e-5))
    geom(tilt, "eye_tilt_bar", "armar_dark", type="capsule", fromto="-0.025 -0.02 0 0.025 -0.02 0",
         size="0.006")
    for word, joint, x in (("left", "Eye_Left", -0.0465), ("right", "Eye_Right", 0.0465)):
        eye = sub(tilt, "body", name=f"eye_{word}", pos=f"{fmt(x)} 0 0", gravcomp="1")
        hinge(eye, joint, (0, 0, -1), (-0.5236, 0.5236), SERVO[joint][2], gravcomp=True)
        inertial(eye, 0.1, (0, 0, 0), (2.67e-5, 4.33e-5, 4.33e-5))
        geom(eye, f"eye_{word}_ball", "armar_eye", type="sphere", size="0.018")
        # Camera frame 20 mm in front of the pan axis (§3.2); wide 15 mm above, foveal 15 mm
        # below it, parallel optical axes along the gaze (+y at zero pose, §3.3 estimate).
        sub(eye, "camera", name=f"{word}_wide", mode="fixed", pos="0 0.02 0.015", xyaxes="1 0 0 0 0 1",
            fovy="48", resolution="640 480")
        sub(eye, "camera", name=f"{word}_foveal", mode="fixed", pos="0 0.02 -0.015", xyaxes="1 0 0 0 0 1",
            fovy="17", resolution="640 480")


def build_arm(torso: ET.Element, side: Side) -> None:
    """Seven arm joints (§1.4), the F/T sensor body and the hand."""
    parent = torso
    for stem, offset, axis, mass, com, diag in ARM_CHAIN:
        name = f"{stem}_{side.code}"
        body = sub(parent, "body", name=f"{stem.lower()}_{side.code}_link", pos=fmt(side.pos(offset)), gravcomp="1")
        hinge(body, name, side.axis(axis), ARM_LIMITS[side.code][stem], SERVO[stem][2], gravcomp=True)
        inertial(body, mass, side.pos(com), diag)
        arm_geoms(body, side, stem)
        parent = body
    ft = sub(parent, "body", name=f"ft_sensor_{side.code}", pos="0 0 0", gravcomp="1")
    sub(ft, "site", name=f"{side.word}_ft", pos="0 0 0", quat=quat_of(side.hand_rotation), size="0.01",
        group="4")
    inertial(ft, MASS_FT_SENSOR, (0, 0.02, 0), rod_inertia(MASS_FT_SENSOR, 0.035, 0.032)[[0, 2, 1]])
    geom(ft, f"ft_sensor_{side.code}_shell", "armar_dark", type="cylinder", fromto="0 0.004 0 0 0.038 0",
         size="0.032")
    build_hand(ft, side)


def arm_geoms(body: ET.Element, side: Side, stem: str) -> None:
    """Collision primitives per arm link, after the hull boxes of reference §1.7."""
    name = f"{stem.lower()}_{side.code}"
    p = side.pos
    if stem == "Shoulder_1":
        geom(body, f"{name}_shell", "armar_blue", type="sphere", pos=fmt(p((-0.035, 0, 0.01))), size="0.065")
    elif stem == "Shoulder_2":
        geom(body, f"{name}_shell", "armar_mid", type="sphere", pos=fmt(p((0.01, 0, -0.03))), size="0.05")
    elif stem == "Upperarm":
        geom(body, f"{name}_shell", "armar_blue", type="capsule",
             fromto=fmt(np.concatenate([p((0.016, 0.004, -0.06)), p((0.072, 0.018, -0.27))])), size="0.041")
    elif stem == "Elbow":
        geom(body, f"{name}_shell", "armar_mid", type="sphere", pos=fmt(p((0.006, 0.01, 0.002))), size="0.038")
    elif stem == "Underarm":
        geom(body, f"{name}_shell", "armar_blue", type="capsule", fromto="0 0.085 0 0 0.205 0", size="0.045")
    elif stem == "Wrist_1":
        geom(body, f"{name}_shell", "armar_mid", type="sphere", size="0.03")


def build_hand(ft: ET.Element, side: Side) -> None:
    """Hand (§2): palm 1 (fixed, thumb), palm 2 (palm DoF, four fingers), 11 joints."""
    w = side.word
    c = side.code
    hand_quat = quat_of(side.hand_rotation)
    hand = sub(ft, "body", name=f"hand_{c}", pos=fmt(side.pos(HAND_FLANGE_OFFSET)), gravcomp="1")
    palm_1_size = np.array([0.0315, 0.0895, 0.059])
    inertial(hand, MASS_PALM_1, side.hand_vec((-0.004, 0.0213, 0.036)), box_inertia(MASS_PALM_1, palm_1_size),
             quat=hand_quat)
    origin = np.zeros(3)
    hand_box(hand, side, f"palm_1_{c}", (-0.015, -0.0235, 0.005), (0.0185, 0.066, 0.064), origin, "armar_mid")
    hand_box(hand, side, f"thumb_mount_{c}", (-0.040, -0.011, 0.055), (-0.015, 0.011, 0.076), origin, "armar_dark")
    sub(hand, "site", name=f"{w}_hand_frame", pos="0 0 0", quat=hand_quat, size="0.008", group="4")
    sub(hand, "site", name=f"{w}_tcp", pos=fmt(side.hand_vec(TCP_IN_HAND)), quat=hand_quat, size="0.006",
        group="4")
    marker = side.hand_vec(MARKER_IN_HAND)
    geom(hand, f"{w}_marker_ball", "armar_marker", collide=False, type="sphere", pos=fmt(marker),
         size=fmt(MARKER_RADIUS))
    sub(hand, "site", name=f"{w}_marker", pos=fmt(marker), size="0.004", group="4")

    # Thumb on palm 1: swings from the palm side towards the fingertips (+ = close).
    build_digit(hand, side, "thumb", THUMB_J0_ANCHOR, origin, along=np.array([-1.0, 0, 0]),
                pad=np.array([0, 0, 1.0]), axis=(0, 1, 0))

    palm_2 = sub(hand, "body", name=f"palm_2_{c}", pos=fmt(side.hand_vec(PALM_2_ANCHOR)), gravcomp="1")
    hinge(palm_2, f"Hand_Palm_2_{c}", side.hand_axis((0, -1, 0)), (-HALF_PI, HALF_PI), HAND_JOINT_ARMATURE * 4,
          HAND_JOINT_DAMPING * 4)
    palm_2_lo, palm_2_hi = np.array([-0.015, -0.0235, 0.063]), np.array([-0.004, 0.066, 0.104])
    inertial(palm_2, MASS_PALM_2, side.hand_vec((palm_2_lo + palm_2_hi) / 2 - PALM_2_ANCHOR),
             box_inertia(MASS_PALM_2, palm_2_hi - palm_2_lo), quat=hand_quat)
    hand_box(palm_2, side, f"palm_2_{c}", palm_2_lo, palm_2_hi, PALM_2_ANCHOR, "armar_mid")
    touch_zone(palm_2, side, f"{w}_palm_pad", (-0.022, -0.0235, 0.064), (-0.010, 0.066, 0.104), PALM_2_ANCHOR)
    for digit in DIGITS[1:]:
        anchor = np.array([PALM_2_ANCHOR[0], FINGER_J0_Y[digit], PALM_2_ANCHOR[2] + FINGER_J0_Z_FROM_PALM_2[digit]])
        build_digit(palm_2, side, digit, anchor, PALM_2_ANCHOR, along=np.array([0, 0, 1.0]),
                    pad=np.array([-1.0, 0, 0]), axis=(0, -1, 0))


def build_digit(parent: ET.Element, side: Side, digit: str, anchor, parent_anchor, along, pad, axis) -> None:
    """Two parallel flexion joints J0, J1 (§2.2); rounded distal link; tip and pad sites.

    ``along`` points from J0 towards the tip and ``pad`` is the palm side of the digit, both
    in right-hand coordinates at zero pose.
    """
    c = side.code
    w = side.word
    name = digit.capitalize()
    limits = (0.0, HALF_PI)
    link_0 = sub(parent, "body", name=f"{digit}_0_{c}", pos=fmt(side.hand_vec(anchor - parent_anchor)),
                 gravcomp="1")
    hinge(link_0, f"{name}_{c}_J0", side.hand_axis(axis), limits, HAND_JOINT_ARMATURE, HAND_JOINT_DAMPING)
    inertial(link_0, MASS_FINGER_J0, side.hand_vec(along * SEGMENT_J0 / 2),
             rod_inertia(MASS_FINGER_J0, SEGMENT_J0, RADIUS_J0)[[0, 0, 2]], quat=quat_of(rod_frame(side, along)))
    geom(link_0, f"{digit}_0_{c}", "armar_dark", type="capsule",
         fromto=fmt(np.concatenate([side.hand_vec(along * 0.004), side.hand_vec(along * 0.036)])),
         size=fmt(RADIUS_J0))

    length = FINGER_J1_LENGTH[digit]
    back = -pad * DISTAL_BACK_OFFSET
    link_1 = sub(link_0, "body", name=f"{digit}_1_{c}", pos=fmt(side.hand_vec(along * SEGMENT_J0)), gravcomp="1")
    hinge(link_1, f"{name}_{c}_J1", side.hand_axis(axis), limits, HAND_JOINT_ARMATURE, HAND_JOINT_DAMPING)
    inertial(link_1, MASS_FINGER_J1[digit], side.hand_vec(back + along * length / 2),
             rod_inertia(MASS_FINGER_J1[digit], length, RADIUS_J1), quat=quat_of(rod_frame(side, along)))
    cap_centre = back + along * (length - RADIUS_J1)
    geom(link_1, f"{digit}_1_{c}", "armar_light", type="capsule",
         fromto=fmt(np.concatenate([side.hand_vec(back + along * 0.006), side.hand_vec(cap_centre)])),
         size=fmt(RADIUS_J1))
    sub(link_1, "site", name=f"{w}_{digit}_tip", pos=fmt(side.hand_vec(cap_centre + pad * RADIUS_J1)),
        size="0.003", group="4")
    # Touch zone: the whole distal segment (the digit's fingertip link), whole cross-section.
    start, end = 0.003, length + 0.002
    centre = back + along * (start + end) / 2
    half_along = (end - start) / 2
    half = np.abs(along) * half_along + (1 - np.abs(along)) * 0.012
    touch_zone(link_1, side, f"{w}_{digit}_pad", centre - half, centre + half, np.zeros(3))


def rod_frame(side: Side, along) -> np.ndarray:
    """A rotation whose z axis is the digit's direction ``along`` (base-frame axes)."""
    z = side.hand_vec(along)
    x = side.hand_vec((0, 1.0, 0))
    x = x - z * (x @ z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


# ---------------------------------------------------------------------------------------
# Actuators, equality constraints, sensors
# ---------------------------------------------------------------------------------------

def servo(actuators: ET.Element, joint: str, stem: str, limits) -> None:
    kp, force, _ = SERVO[stem]
    sub(actuators, "position", name=joint, joint=joint, kp=fmt(kp), dampratio="1",
        ctrlrange=fmt(limits) if limits is not None else None, forcerange=fmt((-force, force)))


def pneumatic(actuators: ET.Element, name: str, joint: str, kind: str, limits) -> None:
    """Compliant position servo behind a first-order pressure lag (Eq: act' = (u - act)/tau)."""
    kp, kv, force = HAND_SERVO[kind]
    sub(actuators, "general", name=name, joint=joint, dyntype="filterexact", dynprm=fmt(HAND_PRESSURE_TAU),
        gaintype="fixed", gainprm=fmt(kp), biastype="affine", biasprm=fmt((0, -kp, -kv)),
        ctrlrange=fmt(limits), forcerange=fmt((-force, force)), actlimited="false")


def build_actuators(root: ET.Element) -> None:
    act = sub(root, "actuator")
    servo(act, "X_Platform", "X_Platform", None)
    servo(act, "Y_Platform", "Y_Platform", None)
    servo(act, "Yaw_Platform", "Yaw_Platform", (-2 * math.pi, 2 * math.pi))
    servo(act, "Hip_Pitch", "Hip_Pitch", (-0.7854, 0.7854))
    servo(act, "Hip_Roll", "Hip_Roll", (-0.7854, 0.7854))
    servo(act, "Hip_Yaw", "Hip_Yaw", (-2.2689, 2.2689))
    for joint, limits in (("Neck_1_Pitch", (-0.7854, 0.6458)), ("Neck_2_Roll", (-0.7854, 0.7854)),
                          ("Neck_3_Yaw", (-2.0944, 2.0944)), ("Head_Tilt", (-0.7854, 0.7854)),
                          ("Cameras", (-0.3491, 0.0873)), ("Eye_Left", (-0.5236, 0.5236)),
                          ("Eye_Right", (-0.5236, 0.5236))):
        servo(act, joint, joint, limits)
    for c in ("R", "L"):
        for stem, *_ in ARM_CHAIN:
            servo(act, f"{stem}_{c}", stem, ARM_LIMITS[c][stem])
    for c in ("R", "L"):
        pneumatic(act, f"Thumb_{c}_J0", f"Thumb_{c}_J0", "finger", (0, HALF_PI))
        pneumatic(act, f"Thumb_{c}_J1", f"Thumb_{c}_J1", "finger", (0, HALF_PI))
        pneumatic(act, f"Index_{c}_J0", f"Index_{c}_J0", "finger", (0, HALF_PI))
        pneumatic(act, f"Index_{c}_J1", f"Index_{c}_J1", "finger", (0, HALF_PI))
        pneumatic(act, f"Middle_{c}_J0", f"Middle_{c}_J0", "finger", (0, HALF_PI))
        pneumatic(act, f"Middle_{c}_J1", f"Middle_{c}_J1", "finger", (0, HALF_PI))
        pneumatic(act, f"Ring_Pinkie_{c}", f"Ring_{c}_J0", "ring_pinkie", (0, HALF_PI))
        pneumatic(act, f"Hand_Palm_2_{c}", f"Hand_Palm_2_{c}", "palm", (-HALF_PI, HALF_PI))


def build_equalities(root: ET.Element) -> None:
    """Ring J1, pinkie J0 and pinkie J1 follow ring J0 one to one (reference §2.4, estimated)."""
    eq = sub(root, "equality")
    for c in ("R", "L"):
        for follower in (f"Ring_{c}_J1", f"Pinkie_{c}_J0", f"Pinkie_{c}_J1"):
            sub(eq, "joint", name=f"couple_{follower}", joint1=follower, joint2=f"Ring_{c}_J0",
                polycoef="0 1 0 0 0", solref="0.01 1")


def build_sensors(root: ET.Element) -> None:
    sensors = sub(root, "sensor")
    for w in ("right", "left"):
        sub(sensors, "force", name=f"{w}_ft_force", site=f"{w}_ft")
        sub(sensors, "torque", name=f"{w}_ft_torque", site=f"{w}_ft")
    for w in ("right", "left"):
        for digit in DIGITS:
            sub(sensors, "touch", name=f"{w}_{digit}_touch", site=f"{w}_{digit}_pad")
        sub(sensors, "touch", name=f"{w}_palm_touch", site=f"{w}_palm_pad")
    sub(sensors, "framequat", name="head_imu_quat", objtype="site", objname="head_imu")
    sub(sensors, "gyro", name="head_imu_gyro", site="head_imu")
    sub(sensors, "accelerometer", name="head_imu_accel", site="head_imu")


def build_model() -> ET.Element:
    root = ET.Element("mujoco", model="armar3b")
    root.append(ET.Comment(" Generated by services/robot_sim/models/generate_armar3b.py; do not edit by hand. "))
    sub(root, "compiler", angle="radian", autolimits="true")
    sub(root, "option", timestep="0.002", integrator="implicitfast", cone="elliptic", impratio="10")
    visual = sub(root, "visual")
    sub(visual, "global", offwidth="640", offheight="480")
    sub(visual, "quality", shadowsize="0", offsamples="0")
    sub(visual, "map", znear="0.005")
    asset = sub(root, "asset")
    for name, rgba in MATERIALS.items():
        sub(asset, "material", name=name, rgba=rgba, specular="0.2", shininess="0.3", reflectance="0")
    world = sub(root, "worldbody")
    sub(world, "geom", name="floor", type="plane", size="5 5 0.05", material="armar_floor")
    platform = build_platform(world)
    torso = build_hip(platform)
    build_head(torso)
    build_arm(torso, Side("R"))
    build_arm(torso, Side("L"))
    build_equalities(root)
    build_actuators(root)
    build_sensors(root)
    return root


def write_model(path: Path = MODEL_PATH) -> Path:
    root = build_model()
    ET.indent(root, space="  ")
    path.write_text(ET.tostring(root, encoding="unicode") + "\n")
    return path


if __name__ == "__main__":
    print(write_model())
