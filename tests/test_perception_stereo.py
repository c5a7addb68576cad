"""Triangulation and epipolar matching of projected known points (the issue: within 0.5 mm)."""

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from services.perception import stereo
from services.perception.fingertips import CameraMotion


def eye_cameras(vergence: float = 0.05):
    K = np.array([[1620.0, 0, 319.5], [0, 1620.0, 239.5], [0, 0, 1]])
    cams = []
    for x, pan in ((-0.0465, vergence), (0.0465, -vergence)):
        T = np.eye(4)
        # looking forward (+y base) and down 30°, verged towards the middle
        R = Rotation.from_euler("zx", [pan, -np.pi / 2 - 0.5]).as_matrix()
        T[:3, :3] = R
        T[:3, 3] = [x, 0.243, 1.6675]
        cams.append((K, T))
    return cams


def test_triangulation_of_projected_points_within_half_a_millimetre():
    rng = np.random.default_rng(1)
    (Ka, Ta), (Kb, Tb) = eye_cameras()
    points = np.array([0.0, 0.75, 1.25]) + rng.uniform(-0.05, 0.05, (50, 3))
    uv_a, depth_a = stereo.project(points, Ka, Ta)
    uv_b, depth_b = stereo.project(points, Kb, Tb)
    assert (depth_a > 0).all() and (depth_b > 0).all()
    Pa, Pb = stereo.projection_matrix(Ka, Ta), stereo.projection_matrix(Kb, Tb)
    two_view = stereo.triangulate(uv_a, uv_b, Pa, Pb)
    assert np.abs(two_view - points).max() < 0.5e-3
    many = np.array([stereo.triangulate_views([a, b], [Pa, Pb]) for a, b in zip(uv_a, uv_b)])
    assert np.abs(many - points).max() < 0.5e-3


def test_epipolar_matching_pairs_shuffled_points():
    (Ka, Ta), (Kb, Tb) = eye_cameras()
    points = np.array([[0.0, 0.75, 1.2], [0.05, 0.8, 1.3], [-0.04, 0.7, 1.25], [0.02, 0.76, 1.15]])
    uv_a, _ = stereo.project(points, Ka, Ta)
    uv_b, _ = stereo.project(points, Kb, Tb)
    perm = np.array([2, 0, 3, 1])
    F = stereo.fundamental_matrix(Ka, Ta, Kb, Tb)
    assert stereo.epipolar_distance(uv_a, uv_b, F).max() < 1e-6
    pairs = stereo.match_epipolar(uv_a, uv_b[perm], F, max_distance_px=3.0)
    assert sorted((i, int(perm[j])) for i, j in pairs) == [(i, i) for i in range(4)]


def test_reprojection_error_is_zero_for_exact_points():
    (Ka, Ta), (Kb, Tb) = eye_cameras()
    p = np.array([0.01, 0.74, 1.22])
    uvs = [stereo.project(p[None], K, T)[0][0] for K, T in ((Ka, Ta), (Kb, Tb))]
    assert stereo.reprojection_error(p, uvs, [Ka, Kb], [Ta, Tb]) < 1e-6


def test_camera_motion_maps_previous_pixels_of_points_at_their_depth_to_the_current_ones():
    rng = np.random.default_rng(3)
    K = np.array([[900.0, 0, 320], [0, 900.0, 240], [0, 0, 1]])
    before = np.eye(4)
    before[:3, 3] = [0.1, 0.0, 1.2]
    after = before.copy()
    after[:3, :3] = Rotation.from_rotvec([0.03, -0.05, 0.01]).as_matrix()
    after[:3, 3] += [0.01, -0.008, 0.004]  # the neck moves the eye's centre
    in_camera = np.column_stack([rng.uniform(-0.1, 0.1, (6, 2)), rng.uniform(0.6, 1.1, 6)])
    points = before[:3, 3] + in_camera @ before[:3, :3].T
    uv0, z0 = stereo.project(points, K, before)
    uv1, _ = stereo.project(points, K, after)
    motion = CameraMotion(K, before, K, after)
    assert np.abs(motion.map(uv0, z0) - uv1).max() < 1e-6
    assert np.abs(motion.map(uv0) - uv1).max() > 5.0, "at infinity only the rotation is compensated"
    assert np.allclose(CameraMotion(K, before, K, before).map(uv0, z0), uv0)


def _silhouette(outline: np.ndarray, K: np.ndarray, T: np.ndarray) -> np.ndarray:
    """The filled projection of a 3-D outline (N, 3) into a 640 × 480 mask (uint8, 1 inside)."""
    uv, _ = stereo.project(outline, K, T)
    mask = np.zeros((480, 640), np.uint8)
    cv2.fillPoly(mask, [np.rint(uv * 16).astype(np.int32).reshape(-1, 1, 2)], 1, lineType=cv2.LINE_AA, shift=4)
    return (mask > 0).astype(np.uint8)


def test_silhouette_depth_finds_a_hand_outline_from_a_guess_5_cm_off():
    K = np.array([[539.0, 0, 319.5], [0, 539.0, 239.5], [0, 0, 1]])  # the wide cameras
    (_, Ta), (_, Tb) = eye_cameras(vergence=0.02)
    centre = np.array([0.02, 0.80, 1.0])
    angle = np.linspace(0, 2 * np.pi, 90, endpoint=False)
    # a palm-sized ellipse with a thumb bump, tilted out of the image plane
    radius = 0.045 + 0.02 * np.exp(-((angle - 1.0) ** 2) / 0.05)
    local = np.column_stack([radius * np.cos(angle), 1.4 * radius * np.sin(angle), 0.01 * np.sin(angle)])
    outline = centre + local @ Rotation.from_euler("xz", [0.4, 0.3]).as_matrix().T
    mask_a, mask_b = _silhouette(outline, K, Ta), _silhouette(outline, K, Tb)
    uv_a, depth_a = stereo.project(centre[None], K, Ta)
    depth, mismatch = stereo.silhouette_depth(mask_a, mask_b, uv_a[0], K, Ta, K, Tb,
                                              (depth_a[0] - 0.13, depth_a[0] + 0.03), half_window_px=30)
    assert abs(depth - depth_a[0]) < 0.004  # one pixel of disparity is ~20 mm here
    assert mismatch < 0.05  # of 0..1 masks: the two views see the outline almost alike
    assert stereo.silhouette_depth(mask_a, mask_b, uv_a[0], K, Ta, K, Tb, (depth_a[0] + 0.05, depth_a[0] + 0.2), 30) is None
    empty = np.zeros_like(mask_a)
    assert stereo.silhouette_depth(empty, mask_b, uv_a[0], K, Ta, K, Tb, (0.5, 1.5), 30) is None


def test_fingers_the_two_foveal_views_do_not_see_at_one_fingertip_are_unconfirmed():
    from services.perception.fingertips import ViewEstimate
    from services.perception.pipeline import stereo_unconfirmed

    (Ka, Ta), (Kb, Tb) = eye_cameras()
    hand = np.array([0.0, 0.75, 1.25])
    tips = hand + np.array([[-0.06, 0.0, 0.05], [-0.03, 0.0, 0.1], [0.0, 0.0, 0.11], [0.03, 0.0, 0.1], [0.05, 0.0, 0.08]])
    tips[3] = hand + [0.0, 0.0, 0.35]  # consistent in both views, but beyond a hand's reach of the palm
    uv_a, uv_b = stereo.project(tips, Ka, Ta)[0], stereo.project(tips, Kb, Tb)[0]
    uv_b[1] += [0.0, 100.0]  # the right view's index on a knuckle below its tip
    uv_b[4] += [0.0, 10.0]  # a near miss of the matching tolerance: both views are near the fingertip
    left = ViewEstimate(uv_a, np.full(5, 8.0), np.ones(5), np.zeros(5, bool), initialised=True)
    right = ViewEstimate(uv_b, np.full(5, 8.0), np.ones(5), np.zeros(5, bool), initialised=True)
    left.lost[2] = True  # the left view lost its middle finger: the right view's has nothing to confirm it
    unconfirmed = stereo_unconfirmed(left, right, (Ka, Ta), (Kb, Tb), hand)
    assert unconfirmed.tolist() == [False, True, True, True, False]
    assert stereo_unconfirmed(left, right, (Ka, Ta), (Kb, Tb)).tolist() == [False, True, True, False, False]
