"""Multi-scale edges with local scale control (Eq 5.7–5.9) and the Hough transform (Eq 5.10–5.11)."""

import numpy as np
import pytest

from services.perception.edges import basis_kernels, gradient, multiscale_edges, noise_threshold_factor
from services.perception.hough import hough_accumulator, peaks, voter_radius
from services.perception.meanshift import mean_shift
from tests.test_perception_scenes import HandScene, disc_image


@pytest.mark.parametrize("radius,centre", [(8.0, (50.6, 60.2)), (20.0, (100.3, 90.7)), (35.0, (100.5, 99.4))])
def test_edges_lie_on_a_rendered_disc_boundary_within_one_pixel(radius, centre):
    edges = multiscale_edges(disc_image(center=centre, radius=radius, noise_std=3.0))
    points, theta = edges.points()
    distance = np.hypot(points[:, 0] - centre[0], points[:, 1] - centre[1]) - radius
    assert np.abs(distance).max() < 1.0
    assert len(points) > 0.9 * 2 * np.pi * radius, "the whole boundary is found"
    inward = -(points - centre) / np.linalg.norm(points - centre, axis=1, keepdims=True)
    assert np.mean(np.cos(theta) * inward[:, 0] + np.sin(theta) * inward[:, 1]) > 0.95, "gradients point to the brighter disc"


def test_a_mask_limits_the_edges_to_its_pixels_and_changes_none_inside():
    image = disc_image(center=(60.4, 58.7), radius=20.0, noise_std=3.0)
    full = multiscale_edges(image)
    mask = np.zeros(image.shape[:2], bool)
    mask[:, :60] = True
    masked = multiscale_edges(image, mask=mask)
    assert masked.edges[:, 60:].sum() == 0
    assert masked.edges[:, :60].sum() > 40
    np.testing.assert_array_equal(masked.edges[:, :60], full.edges[:, :60])
    np.testing.assert_array_equal(masked.theta[mask & full.edges], full.theta[mask & full.edges])


def test_mean_shift_near_the_border_weighs_only_pixels_inside_the_image():
    yy, xx = np.mgrid[0:60, 0:80]
    density = np.exp(-((xx - 3.0) ** 2 + (yy - 30.0) ** 2) / (2 * 2.0**2))
    mode = mean_shift(density, np.array([[6.0, 33.0], [-200.0, 30.0]]), np.array([3.0, 3.0]))
    assert np.hypot(*(mode.centres[0] - (3.0, 30.0))) < 0.3
    np.testing.assert_allclose(mode.centres[1], (-200.0, 30.0))  # a start with no pixel in reach stays


def test_gradient_filters_measure_a_ramp_exactly():
    x = np.arange(64, dtype=np.float32)
    ramp = np.tile(3.0 * x, (64, 1))
    for sigma in (0.5, 1.0, 2.0, 4.0):
        rx, ry = gradient(ramp, sigma)
        assert rx[32, 32] == pytest.approx(3.0, rel=1e-3)
        assert abs(ry[32, 32]) < 1e-3
    d, g = basis_kernels(1.0)
    assert g.sum() == pytest.approx(1.0, rel=1e-3)


def test_noise_threshold_follows_eq_5_9():
    # c_k ∝ 1/σ²; for α = 0.5 and R = 640·480 the constant is √(−2 ln α_p)/(2√(2π)) ≈ 1.02
    assert noise_threshold_factor(1.0, 640 * 480, 0.5) == pytest.approx(1.017, rel=0.01)
    assert noise_threshold_factor(2.0, 640 * 480, 0.5) == pytest.approx(noise_threshold_factor(1.0, 640 * 480, 0.5) / 4)


def test_pure_noise_gives_almost_no_edges():
    rng = np.random.default_rng(3)
    noise = np.clip(100 + rng.normal(0, 4.0, (200, 200)), 0, 255).astype(np.uint8)
    assert multiscale_edges(noise).edges.sum() < 20


def test_a_faint_edge_survives_in_a_quiet_region():
    image = np.full((100, 100), 80.0)
    image[:, 50:] = 92.0  # 12 grey levels, noise 1.5
    image += np.random.default_rng(4).normal(0, 1.5, image.shape)
    edges = multiscale_edges(np.clip(image, 0, 255).astype(np.uint8)).edges
    columns = np.nonzero(edges[10:90].any(axis=0))[0]
    assert edges[10:90, 49:51].any(axis=1).mean() > 0.9
    assert set(columns) <= {48, 49, 50, 51}


def test_hough_peak_and_mean_shift_find_the_disc_centre_and_radius():
    centre, radius = (100.3, 90.7), 20.0
    image = disc_image(center=centre, radius=radius)
    points, theta = multiscale_edges(image).points()
    density = hough_accumulator(points, theta, radius, image.shape, foreground=(image > 120).astype(np.uint8))
    (peak,), _ = peaks(density, min_distance=radius, max_peaks=1)
    assert np.hypot(*(peak - centre)) < 1.0
    mode = mean_shift(density, np.array([[108.0, 84.0]]), np.array([0.3 * radius]), sigma_bounds=(0.2 * radius, 0.4 * radius))
    assert np.hypot(*(mode.centres[0] - centre)) < 0.3
    for assumed in (16.0, 24.0):
        r, voters = voter_radius(mode.centres, points, theta, np.array([assumed]))
        assert r[0] == pytest.approx(radius, abs=0.7) and voters[0] > 50


def test_hough_peaks_at_rendered_fingertips_within_two_pixels():
    scene = HandScene()
    try:
        view = scene.render(cameras=("left",))[0]
    finally:
        scene.close()
    from services.perception.skin import skin_mask

    mask = skin_mask(view.image)
    gray = view.image.mean(axis=2).astype(np.uint8)
    points, theta = multiscale_edges(gray).points()
    keep = mask[points[:, 1].astype(int), points[:, 0].astype(int)] > 0
    radius = float(view.tip_radius_px[0])
    density = hough_accumulator(points, theta, radius, gray.shape, foreground=mask)
    bins, _ = peaks(density, min_distance=radius, threshold=0.1 * density.max())
    nearest = np.array([bins[np.argmin(np.linalg.norm(bins - tip, axis=1))] for tip in view.tips_uv])
    assert np.linalg.norm(nearest - view.tips_uv, axis=1).max() < 3.0, "a maximum bin at every fingertip"
    # the peak itself, to sub-pixel precision by mean shift from the maximum bin
    refined = mean_shift(density, nearest, np.full(5, 0.3 * radius), sigma_bounds=(0.2 * radius, 0.4 * radius))
    assert np.linalg.norm(refined.centres - view.tips_uv, axis=1).max() < 2.0
    assert keep.mean() > 0.5


def test_warm_up_compiles_the_tracker_kernels():
    from services.perception import edges, meanshift
    from services.perception.pipeline import warm_up

    assert warm_up() > 0
    assert edges._select_scale.signatures and meanshift._iterate.signatures
