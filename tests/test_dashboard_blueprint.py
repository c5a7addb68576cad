"""``graspcycle up --viewer save FILE`` writes one recording with the blueprint, and every part of the
blueprint has data: the services' real dashboard code (``tests.support.dashboard_feed``) logs into
the stack's shared recording, and ``rerun rrd stats`` reads the file back."""

from __future__ import annotations

import re
import subprocess
import sys
import threading
import time
from pathlib import Path

from services.dashboard import BLUEPRINT_ENTITIES, CAMERAS, blueprint
from tests.support.dashboard_feed import DONE
from tests.support.net import free_port
from tests.test_launcher import read_until, start_up, stop

RERUN = Path(sys.executable).with_name("rerun")


def entities_in(path: Path) -> dict[str, int]:
    """Entity path → number of chunks, from ``rerun rrd stats``."""
    stats = subprocess.run([str(RERUN), "rrd", "stats", str(path)], capture_output=True, text=True, timeout=60)
    assert stats.returncode == 0, stats.stderr
    section = stats.stdout.partition("Num chunks per entity")[2]
    counts = re.finditer(r"^(/\S*): (\d[\d \u2009\u202f]*)$", section, re.M)  # thousands come as "1 001"
    return {m.group(1).lstrip("/"): int(re.sub(r"\D", "", m.group(2))) for m in counts}


def test_the_blueprint_covers_the_cycle() -> None:
    views = BLUEPRINT_ENTITIES
    assert {f"camera {name}" for name in CAMERAS} <= views.keys() and len(CAMERAS) == 4
    assert {"scene", "grip aperture", "servoing error", "estimator residual", "learner events",
            "executor events"} <= views.keys()
    assert blueprint() is not None


def test_up_saves_a_recording_in_which_every_blueprint_entity_has_data(tmp_path: Path) -> None:
    rrd = tmp_path / "cycle.rrd"
    started = time.monotonic()
    process, _endpoint = start_up(
        tmp_path, "--services", "tests.support.dashboard_feed", "--viewer", "save", "--save", str(rrd),
        "--viewer-port", str(free_port()), "--no-restart", GC_LOG_LEVEL="INFO",
    )
    watchdog = threading.Timer(180, process.kill)  # read_until blocks while the launcher is silent
    watchdog.start()
    try:
        output = read_until(process, [DONE], timeout_s=150)
    finally:
        output += stop(process)
        watchdog.cancel()
    assert DONE in output and "blueprint sent" in output, output
    assert process.returncode == 0, output
    entities = entities_in(rrd)
    missing = {
        part: [p for p in paths if not any(e == p or e.startswith(p + "/") for e in entities)]
        for part, paths in BLUEPRINT_ENTITIES.items()
    }
    assert not any(missing.values()), {k: v for k, v in missing.items() if v}
    assert any(e.startswith("viewport") for e in entities), "the blueprint is in the file"
    assert time.monotonic() - started < 120
