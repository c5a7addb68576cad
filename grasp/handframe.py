"""The local hand coordinate frame and in-hand fingertip trajectories (thesis §5.4).

Two constructions:

* :func:`hand_frame_from_markers` (Eq 5.23, marker-based): z from the hand-back marker RPM
  away from RMI, y across the hand from the side markers RPTS → RPPS, x completing the frame.
* :func:`hand_frame_from_fingertips` (Eq 5.24, markerless): x normal to the thumb–middle–pinkie
  plane, y across from the palm towards the middle fingertip, z completing the frame.

The thesis writes the completing axis as ``x = z × y`` (Eq 5.23) and ``z = y × x`` (Eq 5.24);
both products give a left-handed frame, so we use the right-handed order (``x = y × z``,
``z = x × y``) and orthonormalise (the thesis's y in Eq 5.24 is perpendicular to x but not of
unit length). Frames are returned as (T, 3, 3) rotation matrices whose columns are the x, y, z
axes in the base frame, so ``p_base = R @ p_hand + origin``.
"""

from __future__ import annotations

import numpy as np

from grasp.demo import Demonstration, DemonstrationError

THUMB, INDEX, MIDDLE, RING, PINKIE = range(5)


def _unit(v: np.ndarray, what: str) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n < 1e-9):
        raise DemonstrationError(f"degenerate hand frame: {what} has zero length")
    return v / n


def hand_frame_from_markers(rpm: np.ndarray, rmi: np.ndarray, rpts: np.ndarray,
                            rpps: np.ndarray) -> np.ndarray:
    """Eq 5.23: hand rotation from the back-of-hand marker RPM, the marker RMI and the two
    side markers RPTS (thumb side) and RPPS (pinkie side); inputs (T, 3) in metres.

    Returns (T, 3, 3) right-handed orthonormal frames (columns x, y, z).
    """
    z = _unit(rpm - rmi, "RPM - RMI")
    y = _unit(np.cross(z, _unit(rpps - rpts, "RPPS - RPTS")), "z x (RPPS - RPTS)")
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=-1)


def hand_frame_from_fingertips(fingertips: np.ndarray, palm: np.ndarray) -> np.ndarray:
    """Eq 5.24: hand rotation from the thumb, middle and pinkie fingertips and the palm
    (tracked hand blob); ``fingertips`` (T, 5, 3), ``palm`` (T, 3), metres.

    Returns (T, 3, 3) right-handed orthonormal frames (columns x, y, z).
    """
    thumb, middle, pinkie = fingertips[:, THUMB], fingertips[:, MIDDLE], fingertips[:, PINKIE]
    x = _unit(np.cross(_unit(middle - thumb, "middle - thumb"),
                       _unit(pinkie - thumb, "pinkie - thumb")), "thumb-middle-pinkie normal")
    y = _unit(np.cross(_unit(middle - palm, "middle - palm"), x), "(middle - palm) x x")
    z = np.cross(x, y)
    return np.stack([x, y, z], axis=-1)


def rotation_to_quaternion(frames: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotations → (T, 4) quaternions (w, x, y, z), sign-continuous in time."""
    from scipy.spatial.transform import Rotation

    xyzw = Rotation.from_matrix(frames).as_quat()
    q = np.concatenate([xyzw[:, 3:], xyzw[:, :3]], axis=1)
    for k in range(1, len(q)):
        if np.dot(q[k], q[k - 1]) < 0.0:
            q[k] = -q[k]
    return q


def quaternion_to_rotation(q_wxyz: np.ndarray) -> np.ndarray:
    """(T, 4) quaternions (w, x, y, z) → (T, 3, 3) rotation matrices."""
    from scipy.spatial.transform import Rotation

    q = np.asarray(q_wxyz, dtype=float)
    return Rotation.from_quat(np.concatenate([q[:, 1:], q[:, :1]], axis=1)).as_matrix()


def fingertips_in_hand_frame(fingertips: np.ndarray, origin: np.ndarray,
                             frames: np.ndarray) -> np.ndarray:
    """Express (T, 5, 3) base-frame fingertips in the hand frame: ``R^T (p - origin)``."""
    return np.einsum("tji,tfj->tfi", frames, fingertips - origin[:, None, :])


REQUIRED_MARKERS = ("RPM", "RMI", "RPTS", "RPPS")


def hand_frames(demo: Demonstration) -> np.ndarray:
    """The hand frame of every frame of ``demo``: Eq 5.23 when the four hand markers are
    present (mocap), Eq 5.24 from fingertips and palm otherwise (markerless)."""
    if all(m in demo.markers for m in REQUIRED_MARKERS):
        m = demo.markers
        return hand_frame_from_markers(m["RPM"], m["RMI"], m["RPTS"], m["RPPS"])
    return hand_frame_from_fingertips(demo.fingertips, demo.hand_position)
