"""Fault scenarios for the cycle (issue 10 item 4), run on the demo's stack (:class:`graspcycle.demo.DemoRun`).

Each scenario starts a fresh stack, injects one fault while a demonstration is under way, waits
until the stack has recovered and then demonstrates again:

* ``kill_<service>`` (each of the five): SIGKILL the service two seconds into the demonstration
  (the learner: when it has cut the demonstration out and is learning it); the launcher's
  supervision must restart it (backoff, reported) and it must come back alive;
* ``router_restart``: the in-process zenoh router is stopped for three seconds and started again
  on the same endpoint; every service (and the demo's own session) must reconnect;
* ``library_stopped``: the library process is stopped (SIGSTOP) for 30 s while a demonstration is
  learned, and the learner is SIGKILLed once its result waits in the durable outbox; after the
  library continues, the restarted learner must deliver it exactly once.

A scenario passes when the stack recovered (every service alive, restarts as expected), the
demonstration after the fault was learned and stored (the cycle completes), and the library holds
exactly the versions the learner announced (nothing acknowledged lost, no duplicate primitive).
``recovered`` and ``cycle_completed`` are reported separately: the first is the stack's fault
tolerance, the second also needs perception and the learner to succeed on the demonstration.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sqlite3
import threading
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from graspcycle.demo import FIRST, DemoConfig, DemoRun, Step, StepFailed
from proto import SimReset, bus, keys
from services.learner.__main__ import OUTBOX_FILE

KILLED = ("robot_sim", "perception", "learner", "library", "executor")
SCENARIOS = (*(f"kill_{s}" for s in KILLED), "router_restart", "library_stopped")
LIBRARY_STOP_S = 30.0
ROUTER_DOWN_S = 3.0
RECOVERY_TIMEOUT_S = 120.0


@dataclass
class FaultResult:
    name: str
    ok: bool = False
    recovered: bool = False
    cycle_completed: bool = False
    consistent: bool = False
    seconds: float = 0.0
    error: str = ""
    detail: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


class FaultRun(DemoRun):
    """A demo stack with fault injection."""

    def pid(self, service: str) -> int:
        assert self.stack is not None
        return self.stack.children[service].process.pid

    def kill(self, service: str) -> int:
        pid = self.pid(service)
        os.kill(pid, signal.SIGKILL)
        return pid

    def wait_restarted(self, service: str, old_pid: int) -> float:
        """Until the launcher has restarted ``service`` and it is alive again; returns the seconds."""
        t0 = time.monotonic()
        deadline = t0 + RECOVERY_TIMEOUT_S
        while time.monotonic() < deadline:
            if self.pid(service) != old_pid and service in bus.alive(self.session, keys.alive_all(), 1.0):
                return time.monotonic() - t0
            time.sleep(0.2)
        raise StepFailed(f"{service} was not restarted and alive within {RECOVERY_TIMEOUT_S:.0f} s")

    def wait_all_alive(self) -> float:
        t0 = time.monotonic()
        live = bus.wait_alive(self.session, keys.alive_all(), self.config.services, timeout_s=RECOVERY_TIMEOUT_S)
        missing = sorted(set(self.config.services) - live)
        if missing:
            raise StepFailed(f"not alive again after the fault: {missing}")
        return time.monotonic() - t0

    def wait_event(self, seen: int, kinds: tuple[str, ...], timeout_s: float) -> bool:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                if any(e.kind in kinds for e in self.events[seen:]):
                    return True
            time.sleep(0.05)
        return False

    def pending_jobs(self) -> int:
        """Jobs waiting in the learner's durable outbox (read-only look at its SQLite file)."""
        path = self.data_dir / OUTBOX_FILE
        if not path.exists():
            return 0
        with contextlib.closing(sqlite3.connect(f"file:{path}?mode=ro", uri=True, timeout=5.0)) as db:
            return int(db.execute("SELECT count(*) FROM jobs WHERE state = 'pending'").fetchone()[0])

    def wait_pending(self, timeout_s: float) -> bool:
        """Until the learner has put a job in its outbox (True); False if the demonstrator finished
        ten seconds ago without one (nothing was learned) or time ran out."""
        deadline = time.monotonic() + timeout_s
        finished_at = None
        while time.monotonic() < deadline:
            if self.pending_jobs():
                return True
            if finished_at is None and not self.sim("state", SimReset()).detail.get("demonstration"):
                finished_at = time.monotonic()
            if finished_at is not None and time.monotonic() - finished_at > 10.0:
                return False
            time.sleep(0.5)
        return False

    def settle(self) -> None:
        """Wait for the demonstrator to finish; a restarted robot_sim may need a moment to answer."""
        deadline = time.monotonic() + RECOVERY_TIMEOUT_S
        while True:
            try:
                self.wait_demonstrator()
                return
            except bus.QueryError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(1.0)


def run_scenario(name: str, seed: int = 0, data_dir: Path | None = None) -> FaultResult:
    """Run one scenario on a fresh stack; never raises."""
    if name not in SCENARIOS:
        raise ValueError(f"unknown fault scenario {name!r}; known: {list(SCENARIOS)}")
    result = FaultResult(name)
    run = FaultRun(DemoConfig(data_dir=data_dir, seed=seed), say=lambda _line: None)
    t0 = time.monotonic()
    try:
        start = Step("start stack")
        run.start(start)
        _inject(run, name, seed, result)
        result.recovered = True
        after = Step("after the fault")
        seen, started = run.demonstrate(after, *FIRST, seed * 100 + 7, 1.0)
        run.learned(after, seen, started)
        result.cycle_completed = True
        result.detail["after"] = {k: after.detail.get(k) for k in ("outcome", "primitive", "version", "learn_latency_s")}
    except Exception as exc:  # the verdict, with what was seen
        cause = exc.cause if isinstance(exc, StepFailed) else "machinery"
        result.error = f"{cause}: {exc}"
    finally:
        result.detail["library"] = run.library_snapshot()
        run.stop()
        result.detail["restarts"] = dict(run.restarts)
        result.detail["events"] = [f"{e.demonstration_id} {e.kind}" for e in run.events]
        announced: dict[str, list[int]] = {}
        for e in run.events:
            if e.kind in ("primitive_created", "primitive_updated"):
                announced.setdefault(e.primitive, []).append(e.version)
        result.detail["announced"] = announced
        result.consistent = result.detail["library"] == {k: sorted(v) for k, v in announced.items()}
        result.seconds = round(time.monotonic() - t0, 1)
    result.ok = result.recovered and result.cycle_completed and result.consistent
    if result.recovered and not result.consistent and not result.error:
        result.error = f"library {result.detail['library']} but the learner announced {announced}"
    return result


def _inject(run: FaultRun, name: str, seed: int, result: FaultResult) -> None:
    """The fault, during a demonstration, and the wait for recovery."""
    during = Step("during the fault")
    seen, _ = run.demonstrate(during, *FIRST, seed * 100 + 5, 1.0)
    if name.startswith("kill_"):
        service = name.removeprefix("kill_")
        if service == "learner":  # while it learns: the demonstration is cut out, not yet stored
            run.wait_event(seen, ("demonstration_ended", "failed"), 120.0)
        else:
            time.sleep(2.0)
        old = run.kill(service)
        result.detail["recovery_s"] = round(run.wait_restarted(service, old), 1)
        if run.restarts.get(service, 0) < 1:
            raise StepFailed(f"the launcher did not report a restart of {service}")
    elif name == "router_restart":
        assert run.stack is not None and run.stack.router is not None
        time.sleep(2.0)
        run.stack.router.stop()
        time.sleep(ROUTER_DOWN_S)
        run.stack.router = bus.Router([run.stack.endpoint]).start()
        result.detail["recovery_s"] = round(run.wait_all_alive(), 1)
    elif name == "library_stopped":
        library = run.pid("library")
        os.kill(library, signal.SIGSTOP)
        resume = threading.Timer(LIBRARY_STOP_S, os.kill, (library, signal.SIGCONT))
        resume.start()
        try:
            queued = run.wait_pending(120.0)
            result.detail["queued_while_library_stopped"] = queued
            if queued:  # durable in the outbox, not delivered: the learner dies
                old = run.kill("learner")
                run.wait_restarted("learner", old)
        finally:
            resume.join()
        result.detail["recovery_s"] = round(run.wait_all_alive(), 1)
        delivered = run.wait_event(seen, ("primitive_created", "primitive_updated"), 120.0)
        result.detail["delivered_after_restart"] = delivered
        if result.detail["queued_while_library_stopped"] and not delivered:
            raise StepFailed("the learner did not deliver the version from its outbox after the library returned")
    run.settle()
    run.wait_all_alive()
    result.detail["warm_up_s"] = round(run.wait_ready(), 1)
