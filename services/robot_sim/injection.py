"""Error injection (issue item 8): encoder offsets, camera extrinsic error and sensor noise, seeded.

MuJoCo adds no sensor noise, so every level here is an explicit, reproducible choice. The draws
(encoder offsets, camera extrinsic perturbations) are made once when the levels are set, from
``seed``; the noise streams are seeded from it too, so a run with the same levels and seed gives
the same readings.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from collections.abc import Sequence

import numpy as np
import cv2
from scipy.spatial.transform import Rotation

IMAGE_NOISE_BANK_PIXELS = 4 * 640 * 480 * 3
"""Size of the precomputed image noise bank (values); each frame takes a random window of it."""
CAMERA_OWN_FRACTION = 0.05
"""Each camera's own extrinsic error (its mounting in the eye, left after the stereo calibration)
as a fraction of the head's shared error: 5 mm / 1° of the head leave 0.25 mm / 0.05° per camera."""


@dataclass(frozen=True)
class ErrorLevels:
    """Error levels; every value is a standard deviation except the camera extrinsic error.

    Encoder offsets and joint noise apply to every robot joint in its unit (rad for hinges, m for
    the platform's two slides); ``ft_noise_std`` to the wrist forces (N), torques (N·m) and the
    touch sensors (N, clipped at zero).

    ``camera_translation_m`` and ``camera_rotation_rad`` are magnitudes of the head's kinematic
    calibration error (see :meth:`ErrorModel.believed_camera_poses`): one rigid transform of the
    head/eye system, a translation of exactly that length and a rotation of exactly that angle in
    seeded random directions, shared by the four cameras, plus for each camera its own mounting
    error of :data:`CAMERA_OWN_FRACTION` of those magnitudes.
    """

    encoder_offset_std_rad: float = 0.0
    camera_translation_m: float = 0.0
    camera_rotation_rad: float = 0.0
    image_noise_std: float = 2.0
    joint_noise_std_rad: float = 0.0
    ft_noise_std: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "seed":
                if not isinstance(value, int) or value < 0:
                    raise ValueError(f"seed must be a non-negative integer, got {value!r}")
            elif not np.isfinite(value) or value < 0:
                raise ValueError(f"{f.name} must be a finite, non-negative number, got {value!r}")
        if self.camera_rotation_rad > 0.5 or self.camera_translation_m > 0.5:
            raise ValueError("camera extrinsic error is limited to 0.5 m and 0.5 rad")
        if self.encoder_offset_std_rad > 0.5 or self.joint_noise_std_rad > 0.5:
            raise ValueError("encoder offset and joint noise are limited to 0.5 rad")
        if self.image_noise_std > 64:
            raise ValueError("image noise is limited to 64 grey levels")

    def as_dict(self) -> dict:
        return asdict(self)


def _perturbation(rng: np.random.Generator, translation_m: float, rotation_rad: float) -> np.ndarray:
    """A 4×4 rigid transform with the given translation length and rotation angle, random directions."""
    t = np.eye(4)
    axis = rng.normal(size=3)
    direction = rng.normal(size=3)
    t[:3, :3] = Rotation.from_rotvec(axis / np.linalg.norm(axis) * rotation_rad).as_matrix()
    t[:3, 3] = direction / np.linalg.norm(direction) * translation_m
    return t


class ErrorModel:
    """The drawn errors and the noise streams for one set of :class:`ErrorLevels`."""

    def __init__(self, levels: ErrorLevels, joint_names: Sequence[str], camera_names: Sequence[str]):
        self.levels = levels
        draws = np.random.default_rng([levels.seed, 1])
        self.encoder_offsets = draws.normal(0.0, levels.encoder_offset_std_rad, len(joint_names)) if len(
            joint_names
        ) else np.zeros(0)
        self.head_offset = _perturbation(draws, levels.camera_translation_m, levels.camera_rotation_rad)
        self.camera_offsets = {
            name: _perturbation(draws, CAMERA_OWN_FRACTION * levels.camera_translation_m,
                                CAMERA_OWN_FRACTION * levels.camera_rotation_rad)
            for name in camera_names
        }
        self._sensor_rng = np.random.default_rng([levels.seed, 2])
        self._image_rng = np.random.default_rng([levels.seed, 3])
        self._bank_positive = self._bank_negative = np.zeros(0, np.uint8)

    def joint_readings(self, position: np.ndarray) -> np.ndarray:
        """Encoder readings: true joint positions plus offsets plus white noise (rad or m)."""
        noisy = position + self.encoder_offsets
        if self.levels.joint_noise_std_rad > 0:
            noisy = noisy + self._sensor_rng.normal(0.0, self.levels.joint_noise_std_rad, len(position))
        return noisy

    def ft_reading(self, value: np.ndarray) -> np.ndarray:
        """A force (N) or torque (N·m) reading with white noise of ``ft_noise_std``."""
        if self.levels.ft_noise_std > 0:
            return value + self._sensor_rng.normal(0.0, self.levels.ft_noise_std, value.shape)
        return value

    def believed_camera_poses(self, poses: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """The robot's belief of its camera poses (camera → base, 4×4) from their kinematic poses.

        On the robot the extrinsic error is the head's kinematic calibration, common to all its
        cameras: the head error H (``head_offset``) moves the whole camera set rigidly about the
        cameras' centre c (base axes), ``T_c H T_c⁻¹ · pose``, so the stereo geometry between the
        cameras survives it; each camera adds its own, much smaller error E_i on its right
        (``camera_offsets``): believed_i = T_c H T_c⁻¹ · pose_i · E_i.
        """
        centre = np.eye(4)
        centre[:3, 3] = np.mean([pose[:3, 3] for pose in poses.values()], axis=0)
        head = centre @ self.head_offset @ np.linalg.inv(centre)
        return {name: head @ pose @ self.camera_offsets[name] for name, pose in poses.items()}

    def noisy_image(self, image: np.ndarray) -> np.ndarray:
        """Add Gaussian per-pixel noise (grey levels) with saturation.

        The noise is a random window of a precomputed bank of N(0, σ) values (drawn once per
        level and seed), added with OpenCV's saturating arithmetic: under a millisecond a frame
        instead of the ~10 ms of drawing a fresh normal per pixel.
        """
        if self.levels.image_noise_std <= 0:
            return image
        n = image.size
        if len(self._bank_positive) < 2 * n:
            size = max(IMAGE_NOISE_BANK_PIXELS, 4 * n)
            bank = np.rint(self._image_rng.normal(0.0, self.levels.image_noise_std, size))
            self._bank_positive = np.clip(bank, 0, 255).astype(np.uint8)
            self._bank_negative = np.clip(-bank, 0, 255).astype(np.uint8)
        offset = int(self._image_rng.integers(0, len(self._bank_positive) - n))
        shape = image.shape
        return cv2.subtract(
            cv2.add(image, self._bank_positive[offset : offset + n].reshape(shape)),
            self._bank_negative[offset : offset + n].reshape(shape),
        )
