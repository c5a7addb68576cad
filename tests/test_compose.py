"""docker-compose.yml cannot drift from the launcher: same services, commands and router wiring.

Docker cannot run here, so this test is what keeps the compose file correct.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml

from graspcycle.launcher import RERUN_GRPC_PORT, RERUN_WEB_PORT, service_command
from proto import keys

ROOT = Path(__file__).resolve().parents[1]
COMPOSE = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
SERVICES = COMPOSE["services"]


def test_every_launcher_service_is_a_compose_service_with_the_same_command():
    graspcycle_services = {name for name, spec in SERVICES.items() if name not in ("router", "rerun")}
    assert graspcycle_services == set(keys.SERVICES)
    for name in keys.SERVICES:
        assert SERVICES[name]["command"] == service_command(name), name


def test_services_connect_to_the_router_by_name_with_its_port():
    config = json.loads((ROOT / "deploy/zenoh/router.json5").read_text())
    assert config["mode"] == "router"
    assert config["scouting"]["multicast"]["enabled"] is False
    (listen,) = config["listen"]["endpoints"]
    port = listen.rsplit(":", 1)[1]
    router = SERVICES["router"]
    assert router["image"].startswith("eclipse/zenoh:")
    assert any(v.endswith(":/etc/zenoh/router.json5:ro") for v in router["volumes"])
    for name in keys.SERVICES:
        env = SERVICES[name]["environment"]
        assert env["GC_ROUTER"] == f"tcp/router:{port}", name
        assert "router" in SERVICES[name]["depends_on"], name


def test_library_has_its_port_and_a_named_volume():
    library = SERVICES["library"]
    assert "8000:8000" in library["ports"]
    assert library["environment"]["GC_LIBRARY_HOST"] == "0.0.0.0"
    volume = next(v for v in library["volumes"] if v.endswith(":/data"))
    assert volume.split(":")[0] in COMPOSE["volumes"]


def test_rerun_web_viewer_ports_match_the_launcher():
    rerun = SERVICES["rerun"]
    assert f"{RERUN_WEB_PORT}:{RERUN_WEB_PORT}" in rerun["ports"]
    assert f"{RERUN_GRPC_PORT}:{RERUN_GRPC_PORT}" in rerun["ports"]
    for name in keys.SERVICES:
        assert SERVICES[name]["environment"]["GC_RERUN"] == f"rerun+http://rerun:{RERUN_GRPC_PORT}/proxy"


def test_dockerfile_installs_every_package_the_launcher_runs():
    dockerfile = (ROOT / "Dockerfile").read_text()
    for package in ("proto", "grasp", "services", "graspcycle", "bench"):
        assert f"COPY {package} ./{package}" in dockerfile
    assert "MUJOCO_GL=egl" in dockerfile


def test_docker_compose_parses_the_file():
    """Debian's docker-compose validates the file without a Docker engine."""
    binary = shutil.which("docker-compose")
    if binary is None:
        if os.environ.get("CI"):
            pytest.fail("docker-compose is not installed (.ci/run installs Debian's docker-compose)")
        pytest.skip("docker-compose not installed (apt-get install docker-compose)")
    result = subprocess.run([binary, "-f", str(ROOT / "docker-compose.yml"), "config", "-q"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
