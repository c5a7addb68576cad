"""End to end in lockstep: robot_sim, perception and the executor as services over zenoh, a library
with the grasp primitive; ``graspcycle grasp`` lifts the medium cylinder (checked on ground truth)."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

from grasp.reproduce import reference_primitive_payload
from proto import GtObjects, bus, keys
from services.learner.library_client import LibraryClient
from services.library.testing import LibraryServer, free_port

REPO = Path(__file__).resolve().parents[1]


def test_a_grasp_in_lockstep_lifts_the_medium_cylinder(tmp_path):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with bus.Router([endpoint]), LibraryServer(tmp_path / "library", router=endpoint) as library:
        client = LibraryClient(library.url, library.token)
        payload = reference_primitive_payload("medium_precision_wrap")
        client.create_primitive({"name": "wrap", "grasp_type": "medium_precision_wrap", "fingers": payload["fingers"],
                                 "volar": True, "hand_model": payload["hand_model"]}, "p-wrap")
        client.create_version("wrap", {"payload": payload, "producer": "test"}, "v-wrap")
        env = dict(os.environ) | {"GC_ROUTER": endpoint, "GC_LIBRARY_URL": library.url, "GC_DATA_DIR": str(tmp_path),
                                  "GC_LIBRARY_TOKEN": library.token, "MUJOCO_GL": "egl"}
        processes = [
            subprocess.Popen([sys.executable, "-m", "services.robot_sim", "--mode", "lockstep",
                              "--lockstep-participants", "perception", "--lockstep-timeout", "10",
                              "--encoder-offset", "0.0175", "--camera-translation", "0.005",
                              "--camera-rotation", "0.0175", "--seed", "2"], cwd=REPO, env=env),
            subprocess.Popen([sys.executable, "-m", "services.perception", "--no-gaze"], cwd=REPO, env=env),
            subprocess.Popen([sys.executable, "-m", "services.executor"], cwd=REPO, env=env),
        ]
        session = bus.open_session([endpoint])
        heights: list[float] = []
        session_sub = bus.subscribe(session, keys.gt("objects"), GtObjects,
                                    lambda m, _k: heights.extend(p[2, 3] for o, p in zip(m.object_ids, m.poses)
                                                                 if o == "cylinder_medium"))
        try:
            bus.wait_alive(session, keys.alive_all(), ["robot_sim", "perception", "executor"], timeout_s=90)
            deadline = time.monotonic() + 90
            while not list(session.get(keys.executor_grasp(), payload=b"", timeout=2)):
                assert time.monotonic() < deadline, "the executor never answered"
                time.sleep(0.5)
            cli = subprocess.run([sys.executable, "-m", "graspcycle.cli", "grasp", "--object", "cylinder_medium",
                                  "--primitive", "wrap@latest", "--router", endpoint, "--timeout-s", "900"],
                                 cwd=REPO, env=env, capture_output=True, text=True, timeout=960)
            print(cli.stdout, cli.stderr)
            assert cli.returncode == 0, cli.stdout + cli.stderr
            assert "success" in cli.stdout
            assert heights and max(heights) - heights[0] > 0.08
        finally:
            session_sub.undeclare()
            session.close()
            for process in processes:
                process.terminate()
            for process in processes:
                process.wait(30)
