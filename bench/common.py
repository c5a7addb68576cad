"""What every benchmark shares: its command line, the machine description and the JSON output."""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import statistics
import subprocess
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

RESULTS_DIR = Path(__file__).resolve().parent / "results"


def parse_args(name: str, argv: Sequence[str] | None, description: str) -> argparse.Namespace:
    """``--seed N`` and ``--quick`` (a CI-sized smoke run), plus ``--out`` for the JSON path."""
    parser = argparse.ArgumentParser(prog=f"graspcycle bench {name}", description=description)
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--quick", action="store_true", help="a small smoke run for CI")
    parser.add_argument("--out", type=Path, default=RESULTS_DIR / f"{name}.json", help="where to write the JSON")
    return parser.parse_args(argv)


def machine() -> dict[str, Any]:
    """The machine a figure came from: CPU model, cores, memory, Python, platform."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    memory_gib = None
    try:
        memory_gib = round(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30, 1)
    except (ValueError, OSError):
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "memory_gib": memory_gib,
        "python": platform.python_version(),
        "platform": platform.platform(),
    }


def git_revision() -> str:
    try:
        return subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True, timeout=5
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"


REVISION_AT_START = git_revision()
"""The checkout's revision when the benchmark started (a long run outlives commits made beside it)."""


def write_result(args: argparse.Namespace, name: str, figures: dict[str, Any]) -> Path:
    """Write ``figures`` with seed, mode, machine, date and the git revision the run started on to ``args.out``."""
    document = {
        "benchmark": name,
        "seed": args.seed,
        "quick": args.quick,
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "git": REVISION_AT_START,
        "machine": machine(),
        **figures,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(document, indent=2, sort_keys=False) + "\n")
    return args.out


def median_time(fn: Callable[[], Any], repeats: int, inner: int = 1) -> float:
    """Median over ``repeats`` of the wall time (s) of ``inner`` calls of ``fn``, divided by ``inner``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(inner):
            fn()
        times.append((time.perf_counter() - start) / inner)
    return statistics.median(times)
