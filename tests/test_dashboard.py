"""Services log into one shared Rerun recording; off means no stream at all."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import rerun as rr

from services.base import parse_config
from services.dashboard import open_recording, set_sim_time


def test_dashboards_off_gives_no_recording():
    assert open_recording(parse_config("probe", ["--rerun", "none"])) is None


def test_recording_saved_to_rrd_can_be_read_back(tmp_path):
    path = tmp_path / "run.rrd"
    config = parse_config("probe", ["--rerun", str(path), "--recording-id", "shared-id"])
    recording = open_recording(config)
    assert recording is not None
    assert recording.get_recording_id() == "shared-id"
    set_sim_time(recording, 1_500_000_000)
    recording.log("probe/points", rr.Points3D([[0.0, 0.0, 1.0]]))
    recording.flush()
    recording.disconnect()
    rerun = Path(sys.executable).with_name("rerun")
    printed = subprocess.run([str(rerun), "rrd", "print", str(path)], capture_output=True, text=True, timeout=60)
    assert printed.returncode == 0, printed.stderr
    assert "probe/points" in printed.stdout
