"""Virtual Contact Strip (thesis §4.3.4): finger chains, analytic ray casts, strip forces."""

import numpy as np
import pytest

from grasp import taxonomy as tx
from grasp.adapt import adapt_to_scale
from grasp.integrate import GraspIntegrator
from grasp.vcs import FingerKinematics, HandKinematics, ObjectShape, VirtualContactStrip

Y_TO_Z = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])  # object z axis along hand y


@pytest.mark.parametrize("shape", [
    ObjectShape("sphere", [0.1, 0, 0], radius=0.03),
    ObjectShape("cylinder", [0.1, 0, 0], Y_TO_Z, radius=0.03, half_height=0.1),
    ObjectShape("disc", [0.1, 0, 0], radius=0.03, half_height=0.01),
    ObjectShape("box", [0.1, 0, 0], half_extents=[0.03, 0.02, 0.05]),
])
def test_rays_along_x_hit_the_near_face(shape):
    origins = np.array([[0.0, 0.0, 0.0], [0.0, 0.005, 0.002], [0.0, 0.5, 0.0]])
    dirs = np.tile([1.0, 0.0, 0.0], (3, 1))
    points, hit = shape.intersect(origins, dirs)
    assert hit.tolist() == [True, True, False]
    assert points[0, 0] == pytest.approx(0.07)
    # a ray pointing away from the object does not hit it
    _, hit = shape.intersect(origins[:1], -dirs[:1])
    assert not hit[0]


def test_point_inside_is_pulled_to_the_nearest_surface_along_its_ray():
    sphere = ObjectShape("sphere", [0, 0, 0], radius=0.05)
    points, hit = sphere.intersect(np.array([[0.04, 0, 0]]), np.array([[1.0, 0, 0]]))
    assert hit[0] and np.allclose(points[0], [0.05, 0, 0])
    points, hit = sphere.intersect(np.array([[0.04, 0, 0]]), np.array([[-1.0, 0, 0]]))
    assert hit[0] and np.allclose(points[0], [0.05, 0, 0])


def test_finger_chain_reaches_the_tip_with_equal_bends():
    finger = FingerKinematics([0, 0, 0], [0, 1.0, 0], [0.05, 0.03, 0.02])
    for tip in ([0.0, 0.0, 0.1], [0.03, 0.0, 0.08], [0.05, 0.0, 0.04]):
        j = finger.joint_positions(np.array(tip))
        seg = np.diff(j, axis=0)
        assert np.allclose(j[-1], tip, atol=1e-6)
        assert np.allclose(np.linalg.norm(seg, axis=1), finger.segment_lengths)
        cos = [np.dot(seg[b], seg[b + 1]) / np.linalg.norm(seg[b]) / np.linalg.norm(seg[b + 1]) for b in range(2)]
        assert cos[0] == pytest.approx(cos[1], abs=1e-6)
        assert np.allclose(j[:, 1], 0.0)  # in the plane normal to the flexion axis
    # flexion (positive about +y) curls a finger pointing along +z towards +x
    seg = np.diff(finger.joint_positions(np.array([0.03, 0, 0.08])), axis=0)
    assert seg[2, 0] / np.linalg.norm(seg[2]) > seg[0, 0] / np.linalg.norm(seg[0])


def test_strip_forces_pull_the_finger_towards_the_object():
    hand = HandKinematics.reference_human()
    cyl = ObjectShape("cylinder", [0.07, 0.0, 0.05], Y_TO_Z, radius=0.035, half_height=0.1)
    strip = VirtualContactStrip(hand, cyl)
    tips = np.array([[0.02, -0.05, -0.02], [0.0, -0.019, 0.09], [0.0, 0.0, 0.1],
                     [0.0, 0.019, 0.09], [0.0, 0.037, 0.075]])
    f = strip.forces(tips, np.zeros((5, 3)), np.full(5, 40.0))
    assert np.all(f[1:, 0] > 0)  # towards the object, which lies on the palm side (+x)
    assert np.allclose(strip.forces(tips, np.zeros((5, 3)), np.zeros(5)), 0.0)
    far = ObjectShape("sphere", [0.0, 1.0, 0.0], radius=0.01)
    assert np.allclose(VirtualContactStrip(hand, far).forces(tips, np.zeros((5, 3)), np.full(5, 40.0)), 0.0)


def test_strip_draws_the_fingers_onto_the_cylinder_of_a_volar_grasp():
    ref = tx.reference_grasp("prismatic_wrap")
    params = adapt_to_scale(tx.reference_parameters("prismatic_wrap"), 1.0)
    hand = HandKinematics.reference_human()
    cyl = ObjectShape("cylinder", ref.object_centre, Y_TO_Z, radius=ref.diameter / 2, half_height=0.1)
    strip = VirtualContactStrip(hand, cyl)

    def gap(g):
        gaps = []
        for i in range(1, 5):
            points, hits, mask = strip.contact_points(i, g.fingertips[i])
            gaps.append(np.linalg.norm(points - hits, axis=1)[mask].mean() if mask.any() else np.inf)
        return np.array(gaps)

    g = GraspIntegrator(params, ref.start, duration=2.0, strip=strip)
    start_gap = gap(g)
    g.run()
    plain = GraspIntegrator(params, ref.start, duration=2.0)
    plain.run()
    assert gap(g).mean() < start_gap.mean()
    assert gap(g).mean() < gap(plain).mean()


def test_vcs_rejects_bad_input():
    with pytest.raises(ValueError, match="unknown object shape"):
        ObjectShape("torus", [0, 0, 0], radius=0.1)
    with pytest.raises(ValueError):
        ObjectShape("sphere", [0, 0, 0], radius=-0.1)
    with pytest.raises(ValueError):
        ObjectShape("box", [0, 0, 0], half_extents=[0.1, 0.0, 0.1])
    with pytest.raises(ValueError):
        FingerKinematics([0, 0, 0], [0, 0, 0], [0.05])
    with pytest.raises(ValueError):
        HandKinematics(HandKinematics.reference_human().fingers[:4])
