"""A minimal real service for launcher tests: counts ticks on ``gc/{robot}/status/ticker``.

Run as ``python -m tests.support.ticker``; ``--crash-after S`` (or ``GC_TICKER_CRASH=S``) makes it exit with
status 3 after S seconds, so supervision can be tested.
"""

from __future__ import annotations

import argparse
import os
import sys

from services.base import Service, main


def add_arguments(parser: argparse.ArgumentParser) -> None:
    crash = os.environ.get("GC_TICKER_CRASH")
    parser.add_argument("--crash-after", type=float, default=float(crash) if crash else None)


def run(service: Service) -> None:
    ticks = 0
    crash_after = service.config.extra.crash_after
    while not service.stopping.wait(0.1):
        ticks += 1
        service.detail["ticks"] = ticks
        if crash_after is not None and ticks * 0.1 >= crash_after:
            print("ticker: crashing on purpose", flush=True)
            sys.exit(3)


if __name__ == "__main__":
    raise SystemExit(main("ticker", run, add_arguments=add_arguments))
