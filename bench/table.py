"""The README's benchmark table, generated from ``bench/results/*.json``.

Every row is one :class:`Figure`: which result file it reads, how it formats the measured value,
the goal (from the issue or the thesis) and whether the run meets it. The table's last column says
where the figure came from (the revision the run started on, its date and the machine's load), so
a figure is always the one in the committed JSON. ``graspcycle bench table`` prints the table;
``graspcycle bench table --out README.md`` rewrites the part of that file between
``<!-- bench-table -->`` and ``<!-- /bench-table -->``. What a figure's history was, and why a goal
is missed, is in ``docs/benchmark-history.md`` and the issues' closing notes.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from bench.common import RESULTS_DIR

START, END = "<!-- bench-table -->", "<!-- /bench-table -->"

Result = dict


@dataclass(frozen=True)
class Figure:
    """One row: ``measured`` formats the figure from the result, ``met`` judges it (None: no goal)."""

    result: str
    label: str
    measured: Callable[[Result], str]
    goal: str = "—"
    met: Callable[[Result], bool] | None = None


def _get(d: Result, path: str):
    for key in path.split("/"):
        d = d[key]
    return d


def value(path: str, fmt: str = "{:.3g}", unit: str = "") -> Callable[[Result], str]:
    """The value at ``path`` (keys separated by ``/``) formatted by ``fmt``, with ``unit``."""
    return lambda d: fmt.format(_get(d, path)) + (f" {unit}" if unit else "")


def values(*paths: str, fmt: str = "{:.3g}", sep: str = " / ", unit: str = "") -> Callable[[Result], str]:
    """Several values joined by ``sep``."""
    return lambda d: sep.join(fmt.format(_get(d, p)) for p in paths) + (f" {unit}" if unit else "")


def at_most(path: str, goal: float) -> Callable[[Result], bool]:
    return lambda d: _get(d, path) <= goal


def at_least(path: str, goal: float) -> Callable[[Result], bool]:
    return lambda d: _get(d, path) >= goal


def _range(d: dict, keys: Sequence[str] | None = None) -> tuple[float, float]:
    picked = [v for k, v in d.items() if keys is None or k in keys]
    return min(picked), max(picked)


def _five_finger(d: Result) -> tuple[float, float]:
    return _range(d["reproduction_mm"]["marker"], d["five_finger_types"])


def _other_marker(d: Result) -> tuple[float, float]:
    marker = d["reproduction_mm"]["marker"]
    return _range(marker, [t for t in marker if t not in d["five_finger_types"]])


def _ratio(d: Result, modality: str) -> str:
    r = d["runtime_vs_nlopt"][modality]
    return f"{r['factor_cpu']:.2f}× ({r['fastest_reaching']})"


def _steps_ok(d: Result) -> str:
    return f"{sum(s['ok'] for s in d['steps'])} of {len(d['steps'])}"


def _types_on_all_sizes(d: Result) -> str:
    return str(len(d["types_succeeding_on_all_sizes"]))


FIGURES: tuple[Figure, ...] = (
    Figure("proto", "encode + decode of a 640×480 RGB `CameraFrame`", value("encode_decode_image_ms", unit="ms")),
    Figure("proto", "pub→sub latency through the router, small message / 921,600-byte image, p50",
           lambda d: f"{d['latency_small_us_p50']:.0f} µs / {d['latency_image_ms_p50']:.2g} ms"),
    Figure("robot_model", "MuJoCo vs Pinocchio forward kinematics, 300 configurations, max error",
           value("fk_max_position_error_m", "{:.1e}", "m"), "≤ 1e-6 m", at_most("fk_max_position_error_m", 1e-6)),
    Figure("sim", "`rtf`, fast mode, 4 cameras at 25 Hz, demonstrator running: wall / per CPU second",
           values("rtf", "rtf_cpu"), "≥ 1.0", at_least("rtf", 1.0)),
    Figure("sim", "`render_ms_per_camera`, 640×480 software EGL: wall / CPU",
           values("render_ms_per_camera", "render_cpu_ms_per_camera", unit="ms"), "2–3 ms (DESIGN estimate)",
           at_most("render_cpu_ms_per_camera", 3.0)),
    Figure("sim", "demonstrator fingertip-frames seen in both foveal views, start to Tend / from Tstart",
           values("fingertip_visible_frac", "fingertip_reach_visible_frac"), "≥ 0.8",
           at_least("fingertip_visible_frac", 0.8)),
    Figure("sim", "involved fingertips seen during the closing (Tpre to Tend), mean of the 12 types",
           value("fingertip_closing_involved_visible_frac")),
    Figure("sim", "open-hand start: sets with all five fingertips seen in both views, worst type",
           value("open_hand_all_visible_frac"), "1.0", at_least("open_hand_all_visible_frac", 1.0)),
    Figure("synth", "involved fingertips' gap to their contacts at Tend, max",
           value("contact_gap_at_t_end_mm/max", "{:.2f}", "mm"), "≤ 2 mm", at_most("contact_gap_at_t_end_mm/max", 2.0)),
    Figure("synth", "maximum grip aperture, fraction of the reach, mean", value("mga_fraction_of_reach/mean", "{:.2f}"),
           "about 2/3", lambda d: 0.55 <= d["mga_fraction_of_reach"]["mean"] <= 0.8),
    Figure("adaptation", "g = diameter / max aperture, prismatic wrap, s = 1 / 1.25 / 1.5",
           lambda d: " / ".join(f"{g:.3f}" for g in d["vsg.prismatic_wrap.g"][2:]), "0.75–0.85 (thesis 0.79)",
           lambda d: all(0.75 <= g <= 0.85 for g in d["vsg.prismatic_wrap.g"][2:])),
    Figure("adaptation", "aperture drop under a thumb pull, VSG vs fingertip DMPs",
           lambda d: f"{d['perturbation']['vsg_drop']:.2f} vs {d['perturbation']['dmp_drop']:.2f}",
           "≤ 0.30 vs ≥ 0.40 (thesis 0.25 vs 0.50)",
           lambda d: d["perturbation"]["vsg_drop"] <= 0.3 and d["perturbation"]["dmp_drop"] >= 0.4),
    Figure("adaptation", "final contact error, 12 types × 5 scales, max", value("contact_error_mm_max", "{:.2f}", "mm"),
           "≤ 1 mm", at_most("contact_error_mm_max", 1.0)),
    Figure("adaptation", "one 2 s grasp at 100 Hz (hand DMPs + VSG), CPU, median", value("integrate_ms", "{:.1f}", "ms"),
           "≤ 5 ms", at_most("integrate_ms", 5.0)),
    Figure("estimation", "recovery of Table 8.2 parameters, worst relative error", value("recovery_rel_error_max", "{:.4f}"),
           "≤ 0.01 (thesis ≈ 0.01)", at_most("recovery_rel_error_max", 0.01)),
    Figure("estimation", "feasible subset solutions, mocap-like / stereo-like",
           values("methods/proposed/marker/feasible_frac", "methods/proposed/markerless/feasible_frac"),
           "≥ 0.90 / ≥ 0.80 (thesis 0.77 / 0.59)",
           lambda d: d["methods"]["proposed"]["marker"]["feasible_frac"] >= 0.9
           and d["methods"]["proposed"]["markerless"]["feasible_frac"] >= 0.8),
    Figure("estimation", "speed vs the fastest NLopt method at our feasible fraction, CPU, mocap-like / stereo-like",
           lambda d: f"{_ratio(d, 'marker')} / {_ratio(d, 'markerless')}", "≥ 10×",
           lambda d: min(d["runtime_vs_nlopt"][m]["factor_cpu"] for m in ("marker", "markerless")) >= 10.0),
    Figure("estimation", "reproduction error, mocap-like: five-finger / other types (range over types)",
           lambda d: "{:.1f}–{:.1f} / {:.1f}–{:.1f} mm".format(*_five_finger(d), *_other_marker(d)),
           "≤ 5 / ≤ 10 mm (thesis 5 / 7–10)", lambda d: _five_finger(d)[1] <= 5.0 and _other_marker(d)[1] <= 10.0),
    Figure("estimation", "reproduction error, stereo-like (range over types)",
           lambda d: "{:.1f}–{:.1f} mm".format(*_range(d["reproduction_mm"]["markerless"])), "≤ 10 mm (thesis 23)",
           lambda d: _range(d["reproduction_mm"]["markerless"])[1] <= 10.0),
    Figure("estimation", "parameter coefficient of variation, 4 demonstrations per type (range)",
           lambda d: "{:.2f}–{:.2f}".format(*_range(d["consistency_cv"])), "agree (thesis 0.20–0.29)"),
    Figure("estimation", "one demonstration, segmentation to parameters, median: CPU / wall",
           values("learn_one_cpu_s_p50", "learn_one_s_p50", fmt="{:.2f}", unit="s"), "≤ 1 s (thesis 150–720 s)",
           at_most("learn_one_cpu_s_p50", 1.0)),
    Figure("classification", "accuracy, 12 types, 10 training + 20 held-out each (seed 0)", value("accuracy"), "≥ 0.95",
           at_least("accuracy", 0.95)),
    Figure("classification_seed1", "the same, seed 1", value("accuracy"), "≥ 0.95", at_least("accuracy", 0.95)),
    Figure("classification", "novelty recall: held-out types flagged as new (seed 0)", value("novelty_recall"), "≥ 0.9",
           at_least("novelty_recall", 0.9)),
    Figure("classification_seed1", "the same, seed 1", value("novelty_recall"), "≥ 0.9", at_least("novelty_recall", 0.9)),
    Figure("perception", "fingertip error, foveal views, mean / p95", values("fingertip_px_mean", "fingertip_px_p95",
                                                                           unit="px"),
           "≤ 3 / ≤ 8 px", lambda d: d["fingertip_px_mean"] <= 3 and d["fingertip_px_p95"] <= 8),
    Figure("perception", "fingertip error by motion: translation / rotation / open-close / grasps, mean",
           lambda d: " / ".join(f"{d['by_motion'][k]['fingertip_px']['mean']:.1f}"
                                for k in ("translation", "rotation", "open_close", "grasp")) + " px",
           "7 px translation, ≤ 20 px rotation and closing (thesis)"),
    Figure("perception", "3-D fingertip error, mean", value("fingertip_mm_mean", unit="mm"), "≤ 5 mm",
           at_most("fingertip_mm_mean", 5.0)),
    Figure("perception", "visible fingertip-views reported lost / > 30 px off and not lost",
           values("fingertip_lost_frac", "fingertip_wrong_tracked_frac")),
    Figure("perception", "involved fingertips both views see during the closing (Tpre–Tend): received within 15 mm; "
                         "3-D error of those published",
           lambda d: f"{d['closing_involved_tracked_frac']:.2f}; {d['closing_involved_mm_mean']:.1f} mm"),
    Figure("perception", "3-D hand error, mean", value("hand_mm_mean", unit="mm"), "≤ 10 mm", at_most("hand_mm_mean", 10.0)),
    Figure("perception", "object centre error, mean", value("object_mm_mean", unit="mm"), "≤ 5 mm",
           at_most("object_mm_mean", 5.0)),
    Figure("perception", "wrist marker error, mean", value("marker_mm_mean", unit="mm"), "≤ 3 mm",
           at_most("marker_mm_mean", 3.0)),
    Figure("perception", "sequences tracked without re-initialisation", value("tracked_without_reinit_frac", "{:.2f}"),
           "≥ 0.95", at_least("tracked_without_reinit_frac", 0.95)),
    Figure("perception", "fingertip pipeline, both foveal views, one core (CPU time)", value("stereo_hz_cpu", "{:.1f}", "Hz"),
           "≥ 25 Hz", at_least("stereo_hz_cpu", 25.0)),
    Figure("perception_quick", "quick run (the tripod and a translation): fingertips mean / p95, 3-D",
           lambda d: f"{d['fingertip_px_mean']:.2f} / {d['fingertip_px_p95']:.1f} px, {d['fingertip_mm_mean']:.2f} mm"),
    Figure("library", "`GET …/versions/latest`, wrk 8 connections, SQLite: rate, p99",
           lambda d: f"{d['get_rps']:.0f} req/s, {d['get_p99_ms']:.1f} ms", "≥ 1000 req/s, p99 ≤ 50 ms",
           lambda d: d["get_rps"] >= 1000 and d["get_p99_ms"] <= 50),
    Figure("library", "`POST …/versions`, as fast as answered", value("post_version_rps", "{:.0f}", "req/s"), "≥ 300 req/s",
           at_least("post_version_rps", 300)),
    Figure("library", "`POST …/versions` paced to the goal rate: rate, p99",
           lambda d: f"{d['post_version_paced_rps']:.0f} req/s, {d['post_version_paced_p99_ms']:.1f} ms",
           "p99 ≤ 50 ms at ≥ 300 req/s",
           lambda d: d["post_version_paced_rps"] >= 300 and d["post_version_paced_p99_ms"] <= 50),
    Figure("learner", "end of demonstration → version stored, p50 / max",
           values("latency_s_p50", "latency_s_max", fmt="{:.2f}", unit="s"), "≤ 1 / ≤ 3 s",
           lambda d: d["latency_s_p50"] <= 1 and d["latency_s_max"] <= 3),
    Figure("learner", "48 unlabelled demonstrations of 12 types: primitives created / versions added",
           values("created", "updated", fmt="{}"), "12 / 36", lambda d: d["created"] == 12 and d["updated"] == 36),
    Figure("learner", "second round: the demonstration's own primitive updated", value("classification_accuracy", "{:.2f}"),
           "≥ 0.9", at_least("classification_accuracy", 0.9)),
    Figure("learner", "stored primitive replayed vs the demonstration's ground truth, mean",
           value("reproduction_mm_mean", "{:.1f}", "mm"), "≤ 10 mm (thesis 23)", at_most("reproduction_mm_mean", 10.0)),
    Figure("learner_lockstep_quick", "through robot_sim and perception (quick): versions stored; reproduction",
           lambda d: f"{d['created'] + d['updated']} of {d['demonstrations']}; {d['reproduction_mm_mean']:.0f} mm",
           "all stored", lambda d: d["created"] + d["updated"] == d["demonstrations"]),
    Figure("executor", "grasp success, emulated tracks, 57 trials: full / no servo / no coupling",
           values("success/full", "success/no_servo", "success/no_coupling"), "full ≥ 0.95",
           at_least("success/full", 0.95)),
    Figure("executor", "final hand error at the close, median: full / no servo",
           values("final_hand_error_mm_median/full", "final_hand_error_mm_median/no_servo", fmt="{:.2f}", unit="mm"),
           "≤ 5 mm and below no servo", lambda d: d["final_hand_error_mm_median"]["full"] <= 5
           and d["final_hand_error_mm_median"]["full"] < d["final_hand_error_mm_median"]["no_servo"]),
    Figure("executor", "grasp types succeeding on all three sizes", _types_on_all_sizes, "≥ 6",
           lambda d: len(d["types_succeeding_on_all_sizes"]) >= 6),
    Figure("executor", "joint commands per simulated second; control ticks per wall second",
           lambda d: f"{d['command_rate_hz_sim']:.0f} Hz; {d['loop_hz']:.1f} Hz", "commands ≥ 100 Hz sim time",
           at_least("command_rate_hz_sim", 100.0)),
    Figure("executor_lockstep", "grasp success over the service stack (lockstep, error injection), full",
           lambda d: f"{d['success']['full']:.2f} ({round(d['success']['full'] * d['trials_done'])} of {d['trials_done']})",
           "≥ 0.95", at_least("success/full", 0.95)),
    Figure("executor_lockstep", "the same: visual hand error at the close / seen object−marker offset vs truth, median",
           lambda d: f"{d['final_hand_error_mm_median']['full']:.1f} / "
                     f"{d['perception_at_close_mm_median']['offset_error']:.1f} mm"),
    Figure("e2e", "`graspcycle demo` steps succeeded", _steps_ok, "7 of 7", lambda d: all(s["ok"] for s in d["steps"])),
    Figure("e2e_quick", "the demo alone (`--quick`, no fault scenarios): steps succeeded; stack start to stop",
           lambda d: f"{_steps_ok(d)}; {d['demo_wall_s']:.0f} s", "7 of 7", lambda d: all(s["ok"] for s in d["steps"])),
    Figure("e2e", "`graspcycle demo`, stack start to stop", value("demo_wall_s", "{:.0f}", "s"), "≤ 10 min (the e2e test)",
           at_most("demo_wall_s", 600.0)),
    Figure("e2e", "`learn_latency_s`, `grasp_success`", lambda d: f"{d['learn_latency_s']:.2f} s, {d['grasp_success']:.2f}",
           "≤ 3 s, 1.0", lambda d: d["learn_latency_s"] <= 3 and d["grasp_success"] >= 1.0),
    Figure("e2e", "fault scenarios recovered: the stack / and the demonstration after it learned",
           lambda d: f"{d['stack_recovered_faults']} / {d['recovered_faults']} of {d['fault_scenarios']}",
           "7 / 7 of 7", lambda d: d["recovered_faults"] == d["fault_scenarios"] == 7),
)


def _load(d: Result) -> str:
    for key in ("load_average", "load_avg_1_5_15", "load_average_before", "load_average_at_start",
                "load_average_1min"):
        if key in d:
            load = d[key]
            return f"{load[0] if isinstance(load, list) else load:.1f}"
    return "?"


def provenance(d: Result) -> str:
    """Where a figure came from: revision, date, load average at the start."""
    return f"{d.get('git', '?')}, {str(d.get('date', '?'))[:10]}, load {_load(d)}"


def _escape(text: str) -> str:
    return text.replace("|", "\\|")


def machines(results_dir: Path = RESULTS_DIR) -> list[str]:
    """The distinct machines the results came from (CPU, cores, memory, Python)."""
    seen: list[str] = []
    for path in sorted(results_dir.glob("*.json")):
        m = json.loads(path.read_text()).get("machine")
        if m:
            line = f"{m.get('cores')} cores of an {m.get('cpu')}, {m.get('memory_gib')} GiB, Python {m.get('python')}"
            if line not in seen:
                seen.append(line)
    return seen


def render(results_dir: Path = RESULTS_DIR, figures: Sequence[Figure] = FIGURES) -> str:
    """The machines the results came from and the markdown table; a figure whose result file is
    missing says so."""
    rows = [f"Measured on: {'; '.join(machines(results_dir)) or 'no results yet'}.", "",
            "| benchmark | figure | measured | goal | met | run |", "|---|---|---|---|---|---|"]
    cache: dict[str, Result | None] = {}
    for f in figures:
        if f.result not in cache:
            path = results_dir / f"{f.result}.json"
            cache[f.result] = json.loads(path.read_text()) if path.exists() else None
        d = cache[f.result]
        if d is None:
            rows.append(f"| {f.result} | {_escape(f.label)} | not run | {_escape(f.goal)} | — | — |")
            continue
        try:
            measured = f.measured(d)
            met = "—" if f.met is None else ("yes" if f.met(d) else "**no**")
        except (KeyError, TypeError, IndexError) as e:
            measured, met = f"not in this run ({e!r})", "—"
        rows.append(f"| {f.result} | {_escape(f.label)} | {_escape(measured)} | {_escape(f.goal)} | {met} "
                    f"| {provenance(d)} |")
    return "\n".join(rows)


def replace_section(text: str, table: str) -> str:
    """``text`` with the part between START and END replaced by ``table``; ValueError without markers."""
    try:
        head, rest = text.split(START, 1)
        _, tail = rest.split(END, 1)
    except ValueError:
        raise ValueError(f"no {START} … {END} section to replace") from None
    return f"{head}{START}\n{table}\n{END}{tail}"


def main(out: Path | None = None) -> int:
    """Print the table, or write it into ``out``'s bench-table section."""
    table = render()
    if out is None:
        print(table)
        return 0
    out.write_text(replace_section(out.read_text(), table))
    print(f"{len(FIGURES)} figures from {len({f.result for f in FIGURES})} result files → {out}")
    return 0


if __name__ == "__main__":
    import sys

    raise SystemExit(main(Path(sys.argv[1]) if len(sys.argv) > 1 else None))

