"""``graspcycle demo`` without running the stack: its command line and its report (the run itself is
tests/test_e2e.py)."""

from __future__ import annotations

import json

import pytest
from rich.console import Console
from typer.testing import CliRunner

from graspcycle.cli import app
from graspcycle.demo import CAUSES, DemoReport, Step, StepFailed, render, write_json
from graspcycle.launcher import Viewer


def test_the_command_refuses_a_bad_viewer_before_starting_anything(tmp_path):
    runner = CliRunner()
    bad = runner.invoke(app, ["demo", "--viewer", "cinema", "--data-dir", str(tmp_path)])
    assert bad.exit_code != 0 and "must be one of" in bad.output
    unsaved = runner.invoke(app, ["demo", "--viewer", "save", "--data-dir", str(tmp_path)])
    assert unsaved.exit_code != 0 and "--save" in unsaved.output
    assert not (tmp_path / "demo.log").exists(), "nothing was started"


def test_a_failure_has_a_known_cause():
    assert StepFailed("no reply").cause == "machinery"
    assert StepFailed("lost", "perception").cause == "perception"
    with pytest.raises(ValueError, match="cause must be one of"):
        StepFailed("x", "bad luck")
    assert "machinery" in CAUSES and "skipped" in CAUSES


def test_the_report_succeeds_only_if_every_step_did(tmp_path):
    steps = [Step("start stack", ok=True, seconds=12.0, detail={"router": "tcp/127.0.0.1:1"}),
             Step("learn tripod", ok=True, seconds=40.0,
                  detail={"outcome": "primitive_created", "primitive": "learned-001", "version": 1,
                          "stored_grasp_type": "tripod", "learn_latency_s": 0.8,
                          "closing_tracked": [0.5, 0.25, 0.0, 0.0, 0.0]}),
             Step("grasp cylinder_small", ok=False, seconds=50.0, error="the grasp failed in servo: lost the marker",
                  cause="execution")]
    report = DemoReport(steps=steps[:2], recording=Viewer("save", tmp_path / "run.rrd").where())
    assert report.ok and report.recording == str(tmp_path / "run.rrd")
    report.steps.append(steps[2])
    assert not report.ok and not DemoReport().ok
    console = Console(record=True, width=200)
    render(report, console)
    text = console.export_text()
    assert "created learned-001 v1" in text and "FAILED (execution)" in text and "lost the marker" in text
    assert "fingertips tracked 15% of the closing" in text
    assert "the cycle did not complete" in text and str(tmp_path / "run.rrd") in text
    write_json(report, tmp_path / "report.json")
    data = json.loads((tmp_path / "report.json").read_text())
    assert data["ok"] is False and [s["name"] for s in data["steps"]] == [s.name for s in steps]
    assert Viewer().where().startswith("none")


def test_the_stack_runs_robot_sim_in_lockstep_with_a_timeout_a_loaded_machine_does_not_hit(monkeypatch):
    from graspcycle.demo import SCENE_OBJECTS, DemoConfig, stack_environment
    from services.base import parse_config
    from services.robot_sim.__main__ import add_arguments

    for key, value in stack_environment(DemoConfig(seed=3), 8123).items():
        monkeypatch.setenv(key, value)
    args = parse_config("robot_sim", [], add_arguments).extra
    assert args.mode == "lockstep" and args.lockstep_participants == "perception"
    assert args.lockstep_tick_participants == "executor"  # its commands every control tick of sim time
    assert args.lockstep_timeout == DemoConfig().lockstep_timeout_s >= 10.0
    assert args.objects.split(",") == list(SCENE_OBJECTS)
