"""`graspcycle bench`: lists the benchmarks, runs one, and writes its JSON where --out says."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from graspcycle.cli import app


def test_bench_lists_and_writes_the_json_where_out_says(tmp_path):
    runner = CliRunner()
    listed = runner.invoke(app, ["bench", "list"])
    assert listed.exit_code == 0 and "robot_model" in listed.output.split()
    out = tmp_path / "fk.json"
    result = runner.invoke(app, ["bench", "robot_model", "--quick", "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert json.loads(out.read_text())["benchmark"] == "robot_model"
    unknown = runner.invoke(app, ["bench", "no_such_bench"])
    assert unknown.exit_code != 0 and "unknown benchmark" in unknown.output


def test_bench_hands_further_options_to_the_benchmark_s_own_parser(tmp_path):
    """`graspcycle bench executor --lockstep` and the like: options the CLI does not know reach the
    benchmark's argparse, which takes its own (robot_model has none beyond the common ones) and
    refuses the rest by name."""
    runner = CliRunner()
    result = runner.invoke(app, ["bench", "robot_model", "--quick", "--out", str(tmp_path / "fk.json"),
                                 "--no-such-option", "3"])
    assert result.exit_code == 2
    assert "unrecognized arguments: --no-such-option 3" in result.output
    assert not (tmp_path / "fk.json").exists()
