"""End-to-end benchmark: ``graspcycle demo`` timed, then the fault scenarios.

    graspcycle bench e2e [--seed N] [--quick]

Runs the demo (:func:`graspcycle.demo.run_demo`: the whole stack in lockstep, headless) and
writes ``bench/results/e2e.json``:

* ``demo_wall_s``: wall time of the whole demo, stack start to stop;
* ``learn_latency_s``: median over the demo's learning steps of the time from the end of the
  demonstration (as the learner detects it) to its version stored in the library;
* ``grasp_success``: share of the demo's three grasps that succeeded;
* ``recovered_faults``: how many fault scenarios (:mod:`graspcycle.faults`) passed, of
  ``fault_scenarios`` run (``--quick`` skips them): the stack recovered, the demonstration after
  the fault was learned and stored, and the library is consistent; ``stack_recovered_faults``
  counts only the stack's part (recovered and consistent, whether or not the learning succeeded);

with every step of the report (``steps``) and every fault scenario's verdict (``faults``).
"""

from __future__ import annotations

import os
import statistics
from collections.abc import Sequence

from bench.common import parse_args, write_result


def load_average() -> list[float]:
    return [round(v, 2) for v in os.getloadavg()]


def main(argv: Sequence[str] | None = None) -> int:
    from graspcycle.demo import DemoConfig, run_demo
    from graspcycle.faults import SCENARIOS, run_scenario

    args = parse_args("e2e", argv, __doc__.splitlines()[0])
    load_before = load_average()
    report = run_demo(DemoConfig(seed=args.seed))
    latencies = [s.detail["learn_latency_s"] for s in report.steps if "learn_latency_s" in s.detail]
    grasps = [s for s in report.steps if s.name.startswith("grasp ")]
    faults = [] if args.quick else [run_scenario(name, seed=args.seed).to_dict() for name in SCENARIOS]
    figures = {
        "demo_ok": report.ok,
        "demo_wall_s": round(report.wall_s, 1),
        "learn_latency_s": round(statistics.median(latencies), 3) if latencies else None,
        "grasp_success": sum(s.ok for s in grasps) / len(grasps) if grasps else None,
        "recovered_faults": sum(f["ok"] for f in faults),
        "stack_recovered_faults": sum(f["recovered"] and f["consistent"] for f in faults),
        "fault_scenarios": len(faults),
        "load_average_before": load_before,
        "load_average_after": load_average(),
        "steps": [{"name": s.name, "ok": s.ok, "seconds": round(s.seconds, 1), "cause": s.cause, "error": s.error,
                   "detail": s.detail}
                  for s in report.steps],
        "faults": faults,
        "mode": "graspcycle demo: launcher stack, robot_sim lockstep with perception, SQLite library, headless",
    }
    path = write_result(args, "e2e", figures)
    print(f"wrote {path}: demo {'ok' if report.ok else 'FAILED'} in {figures['demo_wall_s']} s, "
          f"grasp_success {figures['grasp_success']}, recovered_faults {figures['recovered_faults']}/{len(faults)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
