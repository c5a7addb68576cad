"""The wide-view palm cue (thesis §5.3.4): the palm centre of open, relaxed and edge-on hands."""

import cv2
import numpy as np
import pytest

from bench.perception import Trial, scripted_motion
from grasp.humanhand import FOREARM_RADIUS, PALM_HALF_WIDTH
from proto import JointCommand
from services.perception.gaze import GAZE_JOINTS, GazeController
from services.perception.hand import observe_hand
from services.robot_sim.demonstrator import build_playback
from services.robot_sim.model import base_pose
from services.robot_sim.simulator import SimConfig, Simulator

PALM_R = 23  # px: the palm's half width at a metre in the wide cameras (f = 539 px)


def silhouette(fingers: str, forearm_r: float, angle_deg: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """An RGB image of a skin-coloured hand silhouette (palm square of half width PALM_R with its
    centre at the image centre, forearm below, fingers above, turned by ``angle_deg``) and the palm
    centre's pixel. ``fingers``: "fused" (a block as wide as the palm, as the relaxed hand shows
    its curled fingers), "spread" (four thin fingers)."""
    mask = np.zeros((480, 640), np.uint8)
    cx, cy, r = 320, 240, PALM_R
    cv2.rectangle(mask, (cx - r, cy - r), (cx + r, cy + r), 1, -1)
    cv2.rectangle(mask, (cx - int(forearm_r), cy + r), (cx + int(forearm_r), cy + 6 * r), 1, -1)
    if fingers == "fused":
        cv2.rectangle(mask, (cx - r + 2, cy - 2 * r), (cx + r - 2, cy - r), 1, -1)
    else:
        for k in range(4):
            x = cx - r + 5 + k * (2 * r - 10) // 3
            cv2.line(mask, (x, cy - r), (x, cy - int(3.2 * r)), 1, 6)
    rotation = cv2.getRotationMatrix2D((cx, cy), angle_deg, 1.0)
    mask = cv2.warpAffine(mask, rotation, (640, 480), flags=cv2.INTER_NEAREST)
    image = np.full((480, 640, 3), 40, np.uint8)
    image[mask > 0] = (222, 171, 140)  # the demonstrator's skin
    return image, np.array([cx, cy], float)


@pytest.mark.parametrize("angle_deg", [0.0, 35.0, -80.0])
def test_fused_fingers_do_not_draw_the_palm_centre_towards_the_fingertips(angle_deg):
    image, palm = silhouette("fused", FOREARM_RADIUS / PALM_HALF_WIDTH * PALM_R, angle_deg)
    obs = observe_hand(image)
    # the plateau of the distance transform runs a palm radius into the fused fingers: the cue
    # used to sit at its far end, 20 px above the palm centre
    assert np.linalg.norm(obs.centre - palm) < 0.25 * PALM_R


def test_spread_fingers_and_a_forearm_as_thick_as_the_palm_keep_the_largest_disc():
    image, palm = silhouette("spread", FOREARM_RADIUS / PALM_HALF_WIDTH * PALM_R)
    assert np.linalg.norm(observe_hand(image).centre - palm) < 0.2 * PALM_R
    # edge-on the forearm is as thick as the palm and no wrist shows: the plateau's end is not the
    # wrist, and the cue stays at the largest inscribed disc near the prediction
    image, palm = silhouette("spread", PALM_R)
    obs = observe_hand(image, near=palm)
    assert np.linalg.norm(obs.centre - palm) < 1.5 * PALM_R


@pytest.fixture(scope="module")
def sim():
    s = Simulator(SimConfig(objects=("cylinder_medium",)))
    yield s
    s.close()


def palm_cue_errors_mm(sim, done) -> list[float]:
    """With the head looking at the demonstrator's hand (as the active gaze keeps it) until
    ``done(sim)``, the palm cue's distance (mm, at the hand's depth) from the true palm centre in
    the left and right wide views of the next camera set."""
    state = sim.joint_state()
    gaze = GazeController()
    gaze.reset(dict(zip(state.names, state.position)))
    T_base_world = np.linalg.inv(base_pose(sim.data))

    def hand() -> np.ndarray:
        return T_base_world[:3, :3] @ sim.gt_demonstrator().hand_pose[:3, 3] + T_base_world[:3, 3]

    while not done(sim):
        poses = sim.believed_camera_poses()
        cams = {eye: (sim.intrinsics(f"{eye}_foveal"), poses[f"{eye}_foveal"]) for eye in ("left", "right")}
        targets = gaze.update(hand(), cams, 1 / 25)
        sim.command(JointCommand(stamp_ns=sim.stamp_ns, source="perception", names=list(GAZE_JOINTS),
                                 position=np.array([targets[n] for n in GAZE_JOINTS])))
        sim.step(sim.ticks_per_camera_set)
    while not sim.camera_due():
        sim.step()
    frames = {f"{f.eye}_{f.kind}": f for f in sim.camera_set()}
    truth = {f"{g.eye}_{g.kind}": g for g in sim.image_points()}
    errors = []
    for eye in ("left", "right"):
        frame = frames[f"{eye}_wide"]
        depth = float((hand() - frame.T_base_cam[:3, 3]) @ frame.T_base_cam[:3, 2])
        obs = observe_hand(frame.image)
        errors.append(1000 * np.linalg.norm(obs.centre - truth[f"{eye}_wide"].hand_uv) * depth / frame.K[0, 0])
    return errors


def test_the_palm_cue_of_the_demonstrators_relaxed_hand_lies_on_its_palm(sim):
    """The rendered demonstrator before the reach (fingers relaxed, curled towards the robot and
    fused in the wide views' skin): the palm cue within 10 mm of the true palm centre in both wide
    views (it was 14–25 px, 30–50 mm, towards the fingertips)."""
    sim.reset(seed=3)
    sim.spawn(["cylinder_medium"], sim.default_object_pose("cylinder_medium")[None])
    sim.demonstrate("tripod", "cylinder_medium", seed=3)
    assert max(palm_cue_errors_mm(sim, lambda s: s.gt_demonstrator().phase == "reach")) < 10.0


def test_the_palm_cue_of_the_open_hand_held_across_the_table(sim):
    """The thesis's test motions hold the open hand across the table, its forearm pointing at the
    robot (a short stub in the wide views) and the fingers reaching three palm radii out: thin
    fingers are no forearm (taken for one, they put the cue 6 px, 13 mm, towards the fingers)."""
    sim.reset(seed=1)
    sim.spawn(["cylinder_medium"], sim.default_object_pose("cylinder_medium")[None])
    motion = scripted_motion(sim, Trial("translation", "tripod", "cylinder_medium", 1.0, 1))
    sim.playback = build_playback(motion, sim.time_s, sim.tick_ns * 1e-9)
    start = sim.time_s
    assert max(palm_cue_errors_mm(sim, lambda s: s.time_s > start + 1.0)) < 7.0
