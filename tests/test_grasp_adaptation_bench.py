"""Smoke test of ``python -m bench.adaptation --quick``: it runs and writes the documented keys."""

import json

from bench import adaptation


def test_quick_benchmark_writes_all_keys(tmp_path):
    assert adaptation.main(["--seed", "0", "--quick", "--out", str(tmp_path / "adaptation.json")]) == 0
    data = json.loads((tmp_path / "adaptation.json").read_text())
    assert data["scales"] == [0.5, 0.75, 1.0, 1.25, 1.5]
    for kind in ("vsg", "dmp"):
        for type_id in ("prismatic_wrap", "tripod", "pinch"):
            assert len(data[f"{kind}.{type_id}.max_aperture_mm"]) == 5
            assert len(data[f"{kind}.{type_id}.g"]) == 5
    for key in ("vsg_drop", "dmp_drop"):
        assert isinstance(data["perturbation"][key], float)
    for key in ("contact_error_mm_max", "integrate_ms", "dmp_crosscheck.ours_rmse_mm",
                "dmp_crosscheck.reference_rmse_mm"):
        assert data[key] > 0
