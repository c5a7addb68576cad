"""``graspcycle learn`` and ``graspcycle bootstrap`` against a real library server."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from graspcycle.cli import app
from services.learner.cli import bootstrap
from services.library.client import LibraryClient
from services.library.testing import LibraryServer
from tests.learner_fixtures import MAPPING, grasp_demo, marker_tracks, with_gaps, write_qualisys_tsv


def test_learn_command_imports_a_recording_and_prints_a_summary(tmp_path):
    demo = grasp_demo(rate_hz=100.0, markers=True)
    tsv = write_qualisys_tsv(tmp_path / "grasp.tsv", demo.t, with_gaps(marker_tracks(demo), 100.0))
    (tmp_path / "map.json").write_text(json.dumps(MAPPING | {"label": "spherical_precision"}))
    (tmp_path / "bad.json").write_text(json.dumps({"hand_back": "RPM"}))
    runner = CliRunner()
    with LibraryServer(tmp_path / "library") as library:
        env = {"GC_LIBRARY_URL": library.url, "GC_LIBRARY_TOKEN": library.token}
        bad = runner.invoke(app, ["learn", str(tsv), "--mapping", str(tmp_path / "bad.json")], env=env)
        assert bad.exit_code != 0 and "missing key" in bad.output
        result = runner.invoke(app, ["learn", str(tsv), "--mapping", str(tmp_path / "map.json"),
                                     "--data-dir", str(tmp_path / "data")], env=env)
        assert result.exit_code == 0, result.output
        assert "1 stored, 0 queued, 0 failed" in result.output
        client = LibraryClient(library.url, library.token)
        assert [(p["name"], p["latest_version"]) for p in client.primitives()] == [("spherical-precision", 1)]
        client.close()


def test_bootstrap_fills_an_empty_library_once(tmp_path):
    with LibraryServer(tmp_path / "library") as library:
        assert bootstrap(library.url, library.token, tmp_path / "data", types=("tripod", "circular_disk")) == 0
        client = LibraryClient(library.url, library.token)
        names = {p["name"]: p for p in client.primitives()}
        assert set(names) == {"tripod", "circular-disk"}
        assert names["tripod"]["fingers"] == [0, 1, 2] and not names["tripod"]["volar"]
        record = client.demonstration(client.version("tripod")["demonstrations"][0])
        assert record["source"] == "c3d" and record["data"]["file"].endswith("tripod.c3d")
        assert bootstrap(library.url, library.token, tmp_path / "data") == 0  # not empty: nothing added
        assert len(client.primitives()) == 2
        client.close()
