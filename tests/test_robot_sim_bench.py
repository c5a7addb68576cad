"""The simulator benchmark's quick mode runs and writes its figures (a CI smoke test)."""

from __future__ import annotations

import json

from bench import sim as bench_sim


def test_quick_benchmark_writes_its_figures(tmp_path):
    out = tmp_path / "sim.json"
    assert bench_sim.main(["--seed", "1", "--quick", "--out", str(out)]) == 0
    figures = json.loads(out.read_text())
    assert figures["benchmark"] == "sim" and figures["seed"] == 1 and figures["quick"]
    assert figures["rtf"] > 0 and figures["render_ms_per_camera"] > 0 and figures["physics_us_per_step"] > 0
    assert set(figures["render_ms_by_camera"]) == {"left_wide", "left_foveal", "right_wide", "right_foveal"}
    assert 0.0 <= figures["fingertip_closing_involved_visible_frac"] <= 1.0
    assert set(figures["demo_fingertip_visibility"]) == {"tripod on cylinder_medium", "heavy_power_wrap on cylinder_large"}
