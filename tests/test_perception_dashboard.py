"""Perception's Rerun panels are written when dashboards are on (here to an .rrd file)."""

from services.base import ServiceConfig
from services.dashboard import open_recording
from services.perception.dashboard import log_set
from services.perception.pipeline import Perception
from tests.test_perception_robustness import stereo_set
from tests.test_perception_scenes import HandScene


def test_a_camera_set_is_logged_with_fingertips_particles_hough_and_edges(tmp_path):
    path = tmp_path / "perception.rrd"
    recording = open_recording(ServiceConfig(name="perception", rerun=str(path), recording_id="test"))
    scene = HandScene()
    try:
        views = scene.render()
    finally:
        scene.close()
    perception = Perception(priors=[])
    frames = stereo_set(views, 40_000_000)
    result = perception.process(frames)
    log_set(recording, 40_000_000, frames, result, perception)
    recording.flush()
    recording.disconnect()
    assert path.stat().st_size > 100_000, "images, points and the Hough and edge maps were written"
    assert log_set(None, 0, frames, result, perception) is None, "no dashboards, no logging"
