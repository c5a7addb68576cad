"""Library benchmark: HTTP throughput and p99 latency of uvicorn + SQLite on loopback (wrk).

A real ``python -m services.library`` (SQLite, ``synchronous=FULL``, its own zenoh router)
serves one primitive. ``wrk`` (one thread, a few keep-alive connections, closed loop)
then drives, for a fixed time each and repeated:

* ``get``: ``GET /v1/primitives/{name}/versions/latest``, the executor's read;
* ``post_version``: ``POST /v1/primitives/{name}/versions`` with new content each time
  (every request a durable, numbered version: the learner's write), as fast as the server answers;
* ``post_version_paced``: the same at about the goal's rate: each connection pauses after every
  response so that the connections together send about ``PACED_RATE`` requests a second (the
  pause is fixed from the saturated run's median latency; the rate reached is measured). The p99
  goal holds "at those rates", so it is judged here; the saturated run shows the ceiling.

Figures are medians over the repeats (``*_p99_ms_spread``: lowest and highest p99 of the
repeats); every response must be 2xx. ``setup.load_average_1min`` is the machine's load before
and after (2 cores: above 2, other work competed for the CPU). ``*_server_cpu_ms`` is the
server process's CPU time per request, a figure that shared, noisy machines disturb less than
throughput; ``*_rps_per_free_core`` = 1000 / that is the rate one otherwise idle core would
sustain. Goals (2 cores): ``get_rps`` >= 1000, ``post_version_rps`` >= 300, both p99 <= 50 ms.
"""

from __future__ import annotations

import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import httpx

from bench.common import parse_args, write_result
from grasp.taxonomy import reference_parameters
from services.library.testing import LibraryServer

SCRIPTS = Path(__file__).with_name("library_wrk")
PRIMITIVE = {
    "name": "bench-tripod",
    "grasp_type": "tripod",
    "fingers": [0, 1, 2],
    "volar": False,
    "hand_model": "armar3b_hand",
}
VSG = reference_parameters("tripod").to_dict()
"""The VSG part of every benchmark version: the tripod reference set of grasp.taxonomy (about 1 kB)."""
GOALS = {"get_rps": 1000, "post_version_rps": 300, "get_p99_ms": 50, "post_version_paced_rps": 300,
         "post_version_paced_p99_ms": 50}
PACED_RATE = 330.0
"""Requests a second the paced POST run aims at (the goal's 300 and a 10 % margin)."""


def cpu_seconds(pid: int) -> float:
    """User + system CPU time of process ``pid`` (all its threads), from /proc."""
    fields = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def wrk(url: str, script: str, token: str, seed: int, duration_s: int, connections: int, pid: int,
        think_ms: float = 0.0) -> dict[str, Any]:
    """One wrk run (``think_ms``: pause after each response, POST only): its summary (printed by
    the Lua ``done`` hook) and the server's CPU per request."""
    env = dict(os.environ, GC_BENCH_TOKEN=token, GC_BENCH_SEED=str(seed), GC_BENCH_VSG=json.dumps(VSG),
               GC_BENCH_THINK_MS=f"{think_ms:.3f}")
    cpu_before = cpu_seconds(pid)
    result = subprocess.run(
        ["wrk", "-t1", f"-c{connections}", f"-d{duration_s}s", "--timeout", "5s", "-s", str(SCRIPTS / script), url],
        capture_output=True,
        text=True,
        env=env,
        timeout=duration_s + 30,
        check=True,
    )
    cpu = cpu_seconds(pid) - cpu_before
    line = next(ln for ln in result.stdout.splitlines() if ln.startswith("GC_BENCH "))
    summary = json.loads(line.removeprefix("GC_BENCH "))
    if summary["non_2xx"] or summary["socket_errors"]:
        raise RuntimeError(f"wrk saw failures on {url}: {summary}\n{result.stdout}")
    return {
        "rps": summary["requests"] / (summary["duration_us"] / 1e6),
        "p50_ms": summary["p50_us"] / 1000,
        "p99_ms": summary["p99_us"] / 1000,
        "server_cpu_ms_per_request": 1000 * cpu / max(summary["requests"], 1),
    }


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args("library", argv, __doc__ or "")
    if shutil.which("wrk") is None:
        print("bench library needs the wrk load generator: apt-get install -y wrk (Debian)", file=sys.stderr)
        return 2
    repeats, duration_s, connections = (1, 2, 8) if args.quick else (5, 8, 8)
    runs: dict[str, list[dict[str, Any]]] = {"get": [], "post_version": [], "post_version_paced": []}
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="gc-bench-library-") as tmp, LibraryServer(Path(tmp)) as server:
        base = f"{server.url}/v1/primitives/{PRIMITIVE['name']}"
        with httpx.Client(headers=server.headers) as client:
            client.post(f"{server.url}/v1/primitives", json=PRIMITIVE).raise_for_status()
            client.post(
                f"{base}/versions",
                json={
                    "payload": {k: PRIMITIVE[k] for k in ("grasp_type", "fingers", "volar", "hand_model")}
                    | {"vsg": VSG, "dmp": {"seed": args.seed}},
                    "producer": "bench",
                },
            ).raise_for_status()
        pid = server.process.pid
        for r in range(repeats):
            runs["get"].append(
                wrk(f"{base}/versions/latest", "get.lua", server.token, args.seed, duration_s, connections, pid)
            )
            runs["post_version"].append(
                wrk(f"{base}/versions", "post_version.lua", server.token, args.seed + r, duration_s, connections, pid)
            )
        saturated_p50_s = statistics.median(s["p50_ms"] for s in runs["post_version"]) / 1000
        think_ms = 1000 * max(0.0, connections / PACED_RATE - saturated_p50_s)
        for r in range(repeats):
            runs["post_version_paced"].append(
                wrk(f"{base}/versions", "post_version.lua", server.token, args.seed + repeats + r, duration_s,
                    connections, pid, think_ms)
            )
        with httpx.Client(headers=server.headers) as client:
            versions = client.get(base).json()["latest_version"]
    figures: dict[str, Any] = {}
    for name, samples in runs.items():
        figures[f"{name}_rps"] = round(statistics.median(s["rps"] for s in samples), 1)
        figures[f"{name}_p50_ms"] = round(statistics.median(s["p50_ms"] for s in samples), 2)
        figures[f"{name}_p99_ms"] = round(statistics.median(s["p99_ms"] for s in samples), 2)
        figures[f"{name}_p99_ms_spread"] = [round(min(s["p99_ms"] for s in samples), 2),
                                            round(max(s["p99_ms"] for s in samples), 2)]
        figures[f"{name}_server_cpu_ms"] = round(statistics.median(s["server_cpu_ms_per_request"] for s in samples), 3)
        figures[f"{name}_rps_per_free_core"] = round(1000 / figures[f"{name}_server_cpu_ms"], 1)
    figures["goals"] = GOALS
    figures["meets_goals"] = {k: (figures[k] >= v if k.endswith("_rps") else figures[k] <= v) for k, v in GOALS.items()}
    figures["setup"] = {
        "load_generator": "wrk -t1",
        "connections": connections,
        "paced_think_ms": round(think_ms, 2),
        "duration_s": duration_s,
        "repeats": repeats,
        "database": "sqlite (WAL, synchronous=FULL)",
        "uvicorn_workers": 1,
        "versions_written": versions,
        "load_average_1min": [round(load_before[0], 2), round(os.getloadavg()[0], 2)],
    }
    figures["runs"] = runs
    path = write_result(args, "library", figures)
    print(json.dumps({k: v for k, v in figures.items() if k.startswith(("get_", "post_version_"))}))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
