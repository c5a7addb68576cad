"""The README's benchmark table is generated from bench/results: every figure resolves in the
committed results, goals are judged from the figures, and only the marked section is rewritten."""

from __future__ import annotations

import json

import pytest
from typer.testing import CliRunner

from bench import table
from bench.common import RESULTS_DIR
from graspcycle.cli import app


def test_every_figure_resolves_in_the_committed_results():
    rendered = table.render()
    rows = [r for r in rendered.splitlines() if r.startswith("| ") and not r.startswith("| benchmark")]
    assert len(rows) == len(table.FIGURES)
    assert "not run" not in rendered and "not in this run" not in rendered
    assert rendered.startswith("Measured on: ") and "no results yet" not in rendered
    for figure in table.FIGURES:
        assert (RESULTS_DIR / f"{figure.result}.json").exists(), figure.result


def _results(tmp_path, hand_mm: float):
    (tmp_path / "perception.json").write_text(json.dumps({
        "git": "abc1234", "date": "2026-12-18T10:00:00+00:00", "load_average": [3.0, 2.0, 1.0],
        "machine": {"cores": 2, "cpu": "Test CPU", "memory_gib": 8, "python": "3.11.7"},
        "hand_mm_mean": hand_mm}))
    return tmp_path


def test_goals_are_judged_from_the_figures_and_missing_ones_say_so(tmp_path):
    hand = [f for f in table.FIGURES if f.result == "perception" and "hand error" in f.label]
    others = [table.Figure("perception", "a key this run lacks", table.value("no_such_key")),
              table.Figure("no_such_bench", "never run", table.value("x"))]
    good = table.render(_results(tmp_path, 9.0), hand + others)
    assert "| 9 mm | ≤ 10 mm | yes | abc1234, 2026-12-18, load 3.0 |" in good
    assert "not in this run" in good and "| never run | not run |" in good
    assert "2 cores of an Test CPU" in good
    bad = table.render(_results(tmp_path, 11.0), hand)
    assert "| 11 mm | ≤ 10 mm | **no** |" in bad


def test_only_the_marked_section_is_rewritten(tmp_path):
    text = f"intro\n{table.START}\nold table\n{table.END}\nafter\n"
    out = table.replace_section(text, "new table")
    assert out == f"intro\n{table.START}\nnew table\n{table.END}\nafter\n"
    with pytest.raises(ValueError, match="bench-table"):
        table.replace_section("no markers here", "new table")


def test_the_cli_prints_the_table_and_rewrites_a_file(tmp_path):
    runner = CliRunner()
    printed = runner.invoke(app, ["bench", "table"])
    assert printed.exit_code == 0 and "| benchmark | figure | measured | goal | met | run |" in printed.output
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n{table.START}\n{table.END}\n")
    written = runner.invoke(app, ["bench", "table", "--out", str(readme)])
    assert written.exit_code == 0, written.output
    assert "| perception | 3-D hand error, mean |" in readme.read_text()
    unmarked = tmp_path / "plain.md"
    unmarked.write_text("# no section\n")
    refused = runner.invoke(app, ["bench", "table", "--out", str(unmarked)])
    assert refused.exit_code != 0 and "bench-table" in refused.output
    assert unmarked.read_text() == "# no section\n"
