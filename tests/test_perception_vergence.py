"""The stereo vergence calibration from known object sizes (services/perception/vergence.py)."""

from dataclasses import replace

import numpy as np
import pytest

from services.perception.objects import locate_objects, priors_from_catalog, segment_objects
from services.perception.vergence import EyePoseFilter, VergenceCalibration, relative_pose_vector, turned, vergence_error
from services.robot_sim.model import base_pose
from services.robot_sim.simulator import SimConfig, Simulator


@pytest.fixture(scope="module")
def sim():
    s = Simulator(SimConfig(objects=("sphere_medium",)))
    yield s
    s.close()


def wide_frames(sim, object_id: str):
    sim.reset()
    sim.spawn([object_id], sim.default_object_pose(object_id)[None])
    frames = {f"{f.eye}_{f.kind}": f for f in sim.camera_set()}
    return frames, (np.linalg.inv(base_pose(sim.data)) @ sim.object_pose(object_id))[:3, 3]


def test_a_turned_camera_keeps_its_centre_and_turns_about_its_vertical_axis():
    T = np.eye(4)
    T[:3, 3] = [0.1, 0.2, 1.5]
    R = turned(T, np.radians(2.0))
    assert np.allclose(R[:3, 3], T[:3, 3]) and np.allclose(R[:3, :3] @ R[:3, :3].T, np.eye(3))
    assert np.allclose(R[:3, 1], T[:3, 1]), "the vertical axis stays"
    assert np.degrees(np.arccos(R[:3, 2] @ T[:3, 2])) == pytest.approx(2.0)


@pytest.mark.parametrize("object_id", ["sphere_medium", "cylinder_large", "disc_medium"])
@pytest.mark.parametrize("error_deg", [-1.5, 1.0])
def test_the_turn_of_the_right_eye_is_found_from_the_object_size(sim, object_id, error_deg):
    frames, truth = wide_frames(sim, object_id)
    prior = next(p for p in priors_from_catalog() if p.object_id == object_id)
    left, right = frames["left_wide"], frames["right_wide"]
    believed = turned(right.T_base_cam, np.radians(error_deg))  # an eye encoder offset
    a, b = segment_objects(left.image, [prior])[object_id], segment_objects(right.image, [prior])[object_id]
    found = vergence_error((a, left.K, left.T_base_cam), (b, right.K, believed), prior)
    assert found is not None and np.degrees(found) == pytest.approx(-error_deg, abs=0.15)

    wrong = locate_objects((left.image, left.K, left.T_base_cam), (right.image, right.K, believed), [prior])
    assert np.linalg.norm(wrong[0].centre - truth) > 0.05, "uncorrected, the depth is centimetres off"
    calibration = VergenceCalibration()
    calibration.findings.append(found)
    corrected = calibration.correct({"left_wide": left, "right_wide": replace(right, T_base_cam=believed)})
    fixed = locate_objects(*((f.image, f.K, f.T_base_cam) for f in (corrected["left_wide"], corrected["right_wide"])),
                           [prior])
    assert np.linalg.norm(fixed[0].centre - truth) < 0.01


def test_a_square_box_gives_a_finding_and_the_calibration_turns_only_the_right_eye(sim):
    frames, truth = wide_frames(sim, "box_small")
    prior = next(p for p in priors_from_catalog() if p.object_id == "box_small")
    left, right = frames["left_wide"], frames["right_wide"]
    believed = replace(right, T_base_cam=turned(right.T_base_cam, np.radians(-1.2)))
    silhouettes = tuple(segment_objects(f.image, priors_from_catalog()) for f in (left, believed))
    calibration = VergenceCalibration()
    calibration.observe(silhouettes, left, believed, priors_from_catalog())
    assert len(calibration.findings) == 1 and np.degrees(calibration.findings[0]) == pytest.approx(1.2, abs=0.15)
    wrong = locate_objects((left.image, left.K, left.T_base_cam), (right.image, right.K, believed.T_base_cam), [prior])
    fixed = calibration.correct({"left_wide": left, "right_wide": believed})
    found = locate_objects(*((f.image, f.K, f.T_base_cam) for f in (fixed["left_wide"], fixed["right_wide"])), [prior])
    assert np.linalg.norm(wrong[0].centre - truth) > 0.05 and not wrong[0].complete, "too far: too small to be whole"
    assert np.linalg.norm(found[0].centre - truth) < 0.01 and found[0].complete

    calibration = VergenceCalibration()
    calibration.findings.extend([0.01, 0.02, 0.5])
    assert calibration.correction_rad == pytest.approx(0.02), "the median: one wild finding does not move it"
    corrected = calibration.correct(frames)
    for name, frame in frames.items():
        expected = turned(frame.T_base_cam, 0.02) if name.startswith("right_") else frame.T_base_cam
        assert np.allclose(corrected[name].T_base_cam, expected)
    calibration.reset()
    assert calibration.correction_rad == 0.0


def test_an_object_with_skin_beside_it_gives_no_finding(sim):
    """A hand at the object may hide part of it, which its area cannot tell from distance."""
    frames, _ = wide_frames(sim, "sphere_medium")
    priors = priors_from_catalog()
    left, right = frames["left_wide"], frames["right_wide"]
    silhouettes = tuple(segment_objects(f.image, priors) for f in (left, right))
    x, y, w, h = silhouettes[1]["sphere_medium"].bbox
    beside, far = np.zeros(right.image.shape[:2], np.uint8), np.zeros(right.image.shape[:2], np.uint8)
    beside[y:y + h, x + w + 2:x + w + 30] = 1  # fingers round the sphere's right side
    far[y:y + h, max(x - 200, 0):max(x - 170, 30)] = 1  # a hand elsewhere in view
    calibration = VergenceCalibration()
    calibration.observe(silhouettes, left, right, priors, skin=(None, beside))
    assert len(calibration.findings) == 0
    calibration.observe(silhouettes, left, right, priors, skin=(None, far))
    calibration.observe(silhouettes, left, right, priors)
    assert len(calibration.findings) == 2 and abs(calibration.correction_rad) < np.radians(0.15)


def relative_turn(frames, kind: str = "wide") -> float:
    """The right camera's turn about its vertical axis in the left camera's frame (rad)."""
    return float(relative_pose_vector(frames[f"left_{kind}"].T_base_cam, frames[f"right_{kind}"].T_base_cam)[1])


def test_the_eye_pose_filter_removes_the_reading_jitter_of_still_eyes_and_takes_turning_eyes_as_read(sim):
    sim.reset()
    base = {f"{f.eye}_{f.kind}": f for f in sim.camera_set()}
    truth = relative_turn(base)

    def right_turned(angle: float) -> dict:
        return {n: replace(f, T_base_cam=turned(f.T_base_cam, angle)) if n.startswith("right_") else f
                for n, f in base.items()}

    rng = np.random.default_rng(0)
    noise = np.radians(0.07)  # two eye encoders' reading noise of σ = 0.05°
    still = EyePoseFilter()
    readings, smoothed = [], []
    for _ in range(60):
        frames = right_turned(rng.normal(0, noise))
        out = still.smooth(frames)
        readings.append(relative_turn(frames) - truth)
        smoothed.append(relative_turn(out) - truth)
        assert out["left_wide"] is frames["left_wide"], "the left eye's cameras are the reference"
    assert np.std(smoothed[20:]) < 0.45 * np.std(readings[20:]), "a still pose's jitter falls to a third"
    for kind in ("wide", "foveal"):
        assert abs(relative_turn(out, kind) - relative_turn(base, kind)) < noise

    turning = EyePoseFilter()
    for k in range(10):  # the eyes verge by 0.3° a set
        frames = right_turned(k * np.radians(0.3))
        out = turning.smooth(frames)
        assert relative_turn(out) == pytest.approx(relative_turn(frames), abs=1e-9), "a turning eye: as read"
    verging = EyePoseFilter()
    for k in range(30):  # a hand moving in depth: the eyes verge by 0.01° a set, under the reset
        frames = right_turned(k * np.radians(0.01))
        out = verging.smooth(frames)
    lag = abs(relative_turn(out) - relative_turn(frames))
    assert lag < np.radians(0.001), f"a slowly verging eye lagged by {np.degrees(lag):.3f}°"
    turning.smooth(base)
    wider = dict(base)
    for n in ("right_wide", "right_foveal"):
        T = base[n].T_base_cam.copy()
        T[:3, 3] += 0.01 * T[:3, 0]  # a baseline 1 cm longer: other cameras
        wider[n] = replace(base[n], T_base_cam=T)
    out = turning.smooth(wider)
    assert np.allclose(out["right_wide"].T_base_cam, wider["right_wide"].T_base_cam), "other cameras: as read"
    turning.reset()
    assert not turning.readings


@pytest.mark.parametrize("error_deg", [-1.5, 1.0])
def test_the_wrist_marker_ball_is_a_size_cue_when_whole(sim, error_deg):
    from bench.perception import raise_right_hand
    from services.perception.marker import MARKER_PRIOR, whole_marker

    sim.reset()
    sim.spawn(["box_medium"], sim.default_object_pose("box_medium")[None])
    raise_right_hand(sim)
    frames = {f"{f.eye}_{f.kind}": f for f in sim.camera_set()}
    left, right = frames["left_wide"], frames["right_wide"]
    a, b = whole_marker(left.image), whole_marker(right.image)
    assert a is not None and b is not None
    found = vergence_error((a, left.K, left.T_base_cam), (b, right.K, turned(right.T_base_cam, np.radians(error_deg))),
                           MARKER_PRIOR)
    assert found is not None and np.degrees(found) == pytest.approx(-error_deg, abs=0.1)

    hidden = left.image.copy()
    x, y, w, h = a.bbox
    hidden[y:y + h, x:x + w // 4] = 90  # a finger over a quarter of the ball
    assert whole_marker(hidden) is None, "a ball hidden in part is no size cue"
