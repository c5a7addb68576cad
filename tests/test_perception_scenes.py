"""Rendered test scenes with known answers for the perception stages, and a check of the scenes.

A small MuJoCo scene: a skin-coloured hand made of a palm box, capsule phalanges and
fingertip spheres (thumb … pinkie, right or left hand, palm towards the camera, fingers up),
in front of one or two cameras on a dark background. The fingertip sphere centres are
sites, so every rendered image comes with the true 3-D fingertips, their pixel positions
and their radius in pixels. Other tests import :class:`HandScene` and :func:`disc_image`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

os.environ.setdefault("MUJOCO_GL", "egl")

import cv2
import mujoco
import numpy as np

SKIN_RGBA = "0.87 0.67 0.55 1"
TIP_RADIUS = 0.009
WIDTH, HEIGHT = 640, 480

# (name, base in the palm frame x right / z up, direction angle from +z towards +x (rad), lengths)
_RIGHT_DIGITS = (
    ("thumb", (0.040, -0.020), 0.95, (0.040, 0.032, 0.022)),
    ("index", (0.030, 0.044), 0.12, (0.042, 0.025, 0.018)),
    ("middle", (0.010, 0.044), 0.0, (0.046, 0.028, 0.019)),
    ("ring", (-0.011, 0.044), -0.12, (0.043, 0.026, 0.018)),
    ("pinkie", (-0.031, 0.042), -0.26, (0.034, 0.020, 0.016)),
)


def _digit_xml(name: str, base: tuple[float, float], angle: float, lengths: tuple[float, ...], sign: float) -> str:
    x0, z0 = base
    x0 *= sign
    angle *= sign
    ca, sa = np.cos(angle), np.sin(angle)
    # Each phalanx is a body whose local +z points along the digit; flexion about local x bends
    # the digit towards the camera (world −y).
    rot = f"{ca:.6f} 0 {-sa:.6f} 0 1 0"  # xyaxes: local x, local y; local z = (sa, 0, ca)
    xml = [f'<body name="{name}_0" pos="{x0:.4f} 0 {z0:.4f}" xyaxes="{rot}">']
    close = ["</body>"]
    for k, length in enumerate(lengths):
        radius = TIP_RADIUS * (0.95 - 0.05 * k)
        if k > 0:
            xml.append(f'<body name="{name}_{k}" pos="0 0 {lengths[k - 1]:.4f}">')
            close.append("</body>")
        xml.append(f'<joint name="{name}_flex{k}" type="hinge" axis="1 0 0" range="-0.3 1.6"/>')
        xml.append(
            f'<geom type="capsule" fromto="0 0 0 0 0 {length:.4f}" size="{radius:.4f}" material="skin"/>'
        )
    xml.append(f'<geom type="sphere" pos="0 0 {lengths[-1]:.4f}" size="{TIP_RADIUS}" material="skin"/>')
    xml.append(f'<site name="{name}_tip" pos="0 0 {lengths[-1]:.4f}" size="0.001"/>')
    return "\n".join(xml + close[::-1])


def hand_xml(handedness: str = "right", baseline: float = 0.093, distance: float = 0.75, fovy_deg: float = 17.0) -> str:
    """MJCF of the test hand (palm centre at the origin, palm normal −y) and two cameras at −y."""
    sign = 1.0 if handedness == "right" else -1.0
    digits = "\n".join(_digit_xml(n, b, a, l, sign) for n, b, a, l in _RIGHT_DIGITS)
    half = baseline / 2
    return f"""
<mujoco>
  <visual><quality shadowsize="0" offsamples="0"/><headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6"/>
    <global offwidth="{WIDTH}" offheight="{HEIGHT}"/></visual>
  <asset><material name="skin" rgba="{SKIN_RGBA}" specular="0.1" shininess="0.1"/></asset>
  <worldbody>
    <light pos="0 -1 1" dir="0 1 -1" diffuse="0.5 0.5 0.5" castshadow="false"/>
    <geom type="plane" size="2 2 0.1" pos="0 0.5 0" xyaxes="1 0 0 0 0 1" rgba="0.12 0.13 0.15 1"/>
    <body name="hand" mocap="true">
      <geom type="box" size="0.043 0.012 0.044" material="skin"/>
      <geom type="capsule" fromto="0 0 -0.044 0 0 -0.25" size="0.028" material="skin"/>
      {digits}
    </body>
    <camera name="left" pos="{-half} {-distance} 0" xyaxes="1 0 0 0 0 1" fovy="{fovy_deg}"/>
    <camera name="right" pos="{half} {-distance} 0" xyaxes="1 0 0 0 0 1" fovy="{fovy_deg}"/>
  </worldbody>
</mujoco>"""


@dataclass
class View:
    """One rendered image with the truth: fingertips (5, 3) world, (5, 2) pixels, radius (5,) px."""

    image: np.ndarray
    K: np.ndarray
    T_base_cam: np.ndarray
    tips: np.ndarray
    tips_uv: np.ndarray
    tip_radius_px: np.ndarray


def camera_matrices(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> tuple[np.ndarray, np.ndarray]:
    """K (pixel centres at integer coordinates) and T_base_cam (OpenCV axes) of a MuJoCo camera."""
    cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
    fy = 0.5 * HEIGHT / np.tan(np.radians(model.cam_fovy[cid]) / 2)
    K = np.array([[fy, 0, (WIDTH - 1) / 2], [0, fy, (HEIGHT - 1) / 2], [0, 0, 1.0]])
    T = np.eye(4)
    T[:3, :3] = data.cam_xmat[cid].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = data.cam_xpos[cid]
    return K, T


class HandScene:
    """The rendered test hand; :meth:`render` poses it and returns both camera views."""

    def __init__(self, handedness: str = "right", distance: float = 0.9, fovy_deg: float = 20.0, noise_std: float = 2.0):
        self.model = mujoco.MjModel.from_xml_string(hand_xml(handedness, distance=distance, fovy_deg=fovy_deg))
        self.data = mujoco.MjData(self.model)
        self.renderer = mujoco.Renderer(self.model, HEIGHT, WIDTH)
        self.noise_std = noise_std
        self.rng = np.random.default_rng(0)
        self.tip_sites = [mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, f"{d[0]}_tip") for d in _RIGHT_DIGITS]

    def close(self) -> None:
        self.renderer.close()

    def render(
        self,
        position=(0.0, 0.0, -0.045),
        roll: float = 0.0,
        flexion=(0.0, 0.0, 0.0, 0.0, 0.0),
        cameras=("left", "right"),
    ) -> list[View]:
        """Pose the hand (palm centre, rotation about the view axis, flexion per digit 0..1) and render."""
        self.data.mocap_pos[0] = position
        self.data.mocap_quat[0] = [np.cos(roll / 2), 0, np.sin(roll / 2), 0]
        for d, amount in zip(_RIGHT_DIGITS, flexion):
            for k in range(3):
                jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, f"{d[0]}_flex{k}")
                self.data.qpos[self.model.jnt_qposadr[jid]] = 1.2 * amount
        mujoco.mj_forward(self.model, self.data)
        tips = self.data.site_xpos[self.tip_sites].copy()
        views = []
        for name in cameras:
            self.renderer.update_scene(self.data, name)
            image = self.renderer.render().copy()
            if self.noise_std > 0:
                noisy = image.astype(np.float32) + self.rng.normal(0, self.noise_std, image.shape)
                image = np.clip(noisy, 0, 255).astype(np.uint8)
            K, T = camera_matrices(self.model, self.data, name)
            cam = (tips - T[:3, 3]) @ T[:3, :3]
            uv = (cam[:, :2] / cam[:, 2:]) * K[[0, 1], [0, 1]] + K[:2, 2]
            views.append(View(image, K, T, tips, uv, K[0, 0] * TIP_RADIUS / cam[:, 2]))
        return views


def disc_image(center=(100.3, 90.7), radius: float = 20.0, size=(200, 200), fg: int = 200, bg: int = 40, noise_std: float = 2.0, seed: int = 0):
    """A grey image of an anti-aliased disc (sub-pixel centre) with Gaussian noise."""
    scale = 16
    big = np.full((size[0] * scale, size[1] * scale), bg, np.uint8)
    c = (int(round((center[0] + 0.5) * scale - 0.5)), int(round((center[1] + 0.5) * scale - 0.5)))
    cv2.circle(big, c, int(round(radius * scale)), fg, -1, lineType=cv2.LINE_8)
    image = cv2.resize(big, (size[1], size[0]), interpolation=cv2.INTER_AREA).astype(np.float32)
    image += np.random.default_rng(seed).normal(0, noise_std, image.shape)
    return np.clip(image, 0, 255).astype(np.uint8)


def test_scene_truth_matches_the_rendering():
    scene = HandScene(noise_std=0.0)
    try:
        for view in scene.render():
            for (u, v), r in zip(view.tips_uv, view.tip_radius_px):
                assert 10 < r < 30
                pixel = view.image[int(round(v)), int(round(u))].astype(float)
                assert pixel[0] > pixel[2] + 20, "a fingertip centre must render skin-coloured"
    finally:
        scene.close()


def test_disc_image_is_centred_where_asked():
    image = disc_image(noise_std=0.0).astype(float)
    ys, xs = np.nonzero(image > 120)
    assert abs(xs.mean() - 100.3) < 0.1 and abs(ys.mean() - 90.7) < 0.1
