"""``graspcycle demo``: the whole learning cycle as one command (DESIGN §1, issue 10).

Starts the stack with embedded defaults through the launcher (:class:`graspcycle.launcher.Stack`:
an in-process zenoh router on a free port, every service as a supervised child process, the library
on SQLite in a fresh data folder, robot_sim in lockstep with perception) and drives the script over
the services' own interfaces, as an operator would:

1. ``learn tripod``: the simulated human demonstrates a tripod grasp on the medium cylinder, with
   no label (``sim/demonstrate``); the learner must cut it out of perception's tracks, learn it and
   store a new primitive (``learner/events``: ``primitive_created``; checked in the library over REST);
2. ``grasp …``: the executor grasps the small and the large cylinder and the medium sphere with that
   primitive (``executor/grasp``; success is the robot's own judgement, tactile and F/T);
3. ``learn second type``: a demonstration of another type (heavy power wrap, large cylinder) must
   create a second primitive;
4. ``update tripod``: a third demonstration, tripod again, must update the first primitive (a new
   version of it, no new primitive).

Each step is timed; :class:`DemoReport` lists them with what was seen, and the run succeeds only if
every step did. A step whose input an earlier step failed to produce is reported as skipped (failed).
The services' log lines go to ``demo.log`` in the data folder (``--verbose`` also prints them).
"""

from __future__ import annotations

import json
import socket
import tempfile
import threading
import time
import uuid
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from graspcycle.launcher import Stack, Viewer, stack_token
from proto import (GraspRequest, GraspResult, LearnerEvent, ObjectTrack, ServiceStatus, SimDemonstrate, SimReply,
                   SimReset, SimSpawn, bus, keys)

LEARN_TRIPOD = "learn tripod"
LEARN_SECOND = "learn second type"
UPDATE_TRIPOD = "update tripod"
FIRST = ("tripod", "cylinder_medium")
SECOND = ("heavy_power_wrap", "cylinder_large")
GRASP_OBJECTS = ("cylinder_small", "cylinder_large", "sphere_medium")
SCENE_OBJECTS = tuple(sorted({FIRST[1], SECOND[1], *GRASP_OBJECTS}))
OUTCOMES = ("primitive_created", "primitive_updated", "failed")


@dataclass
class DemoConfig:
    data_dir: Path | None = None
    """Data folder (library database, learner outbox, log); None: a fresh temporary folder."""
    viewer: Viewer = field(default_factory=Viewer)
    """The stack's Rerun viewer (the launcher's ``--viewer``, ``--save``, ``--viewer-port``)."""
    seed: int = 0
    verbose: bool = False
    startup_timeout_s: float = 180.0
    warm_up_timeout_s: float = 900.0
    """Wall time for every service to say it is ready (its numba parts compile on a fresh install:
    the learner's take minutes on a loaded machine; later runs load them from numba's cache)."""
    learn_timeout_s: float = 600.0
    """Wall time from a demonstration request to the learner's outcome (lockstep on a slow machine)."""
    grasp_timeout_s: float = 600.0
    see_timeout_s: float = 120.0
    """Wall time until perception reports a freshly placed object."""
    services: tuple[str, ...] = keys.SERVICES
    lockstep_participants: str = "perception"
    """Services robot_sim waits for at each camera set (GC_LOCKSTEP_PARTICIPANTS)."""
    lockstep_tick_participants: str = "executor"
    """Services robot_sim waits for at every control tick (GC_LOCKSTEP_TICK_PARTICIPANTS): the
    executor, whose joint commands then come every 10 ms of simulated time (before, the simulation
    ran the ticks between two camera sets without it, and its commands came every 30–40 ms)."""
    lockstep_timeout_s: float = 10.0
    """Wall time robot_sim waits for the participants' acks of one camera set before it goes on
    (GC_LOCKSTEP_TIMEOUT; the service's default is 2 s). On a machine loaded ten times over its
    cores perception takes seconds for some sets, and every set the simulation went on without it
    is a gap in the tracks (36 in one demonstration at load 25): the demo's result must not depend
    on the machine. A dead perception (the fault scenarios) costs one such wait until it is back."""


@dataclass
class Step:
    name: str
    ok: bool = False
    seconds: float = 0.0
    detail: dict = field(default_factory=dict)
    error: str = ""
    cause: str = ""
    """Empty when ok, else one of :data:`CAUSES`."""


@dataclass
class DemoReport:
    steps: list[Step] = field(default_factory=list)
    wall_s: float = 0.0
    data_dir: str = ""
    log_file: str = ""
    recording: str = ""
    restarts: dict = field(default_factory=dict)
    """Service name → how often the launcher restarted it during the run."""
    library: dict = field(default_factory=dict)
    """What the library holds at the end: primitive name → its version numbers."""

    @property
    def ok(self) -> bool:
        return bool(self.steps) and all(s.ok for s in self.steps)

    def step(self, name: str) -> Step:
        return next(s for s in self.steps if s.name == name)

    def to_dict(self) -> dict:
        return asdict(self) | {"ok": self.ok}


CAUSES = ("machinery", "perception", "learning", "classification", "execution", "skipped")
"""Why a step failed. ``machinery``: the stack itself (a service not alive or not answering, a
refusal, stored data missing or inconsistent); the others are the science not (yet) reaching its
goal: ``perception`` (the robot did not see the object, or its tracks showed no demonstration the
learner's detector could cut out: hand or fingertips lost, ...), ``learning`` (the learner failed on
a cut-out demonstration, with its reason), ``classification`` (created where it should
have updated, or the other way round, or a wrong primitive), ``execution`` (the executor tried
and judged its grasp failed); ``skipped``: an earlier step did not produce this step's input."""
SCIENCE_CAUSES = frozenset(CAUSES[1:])


class StepFailed(RuntimeError):
    """A step did not reach its goal; the message says what was seen instead."""

    def __init__(self, message: str, cause: str = "machinery"):
        super().__init__(message)
        if cause not in CAUSES:
            raise ValueError(f"cause must be one of {CAUSES}, got {cause!r}")
        self.cause = cause


def free_port() -> int:
    """A free loopback TCP port (the demo's router and library must not clash with a running stack)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stack_environment(config: DemoConfig, library_port: int) -> dict[str, str]:
    """The ``GC_*`` settings the demo's stack runs with: lockstep robot_sim with the demo's scene
    objects and seed, the library on ``library_port``."""
    return {"GC_SIM_MODE": "lockstep", "GC_LOCKSTEP_PARTICIPANTS": config.lockstep_participants,
            "GC_LOCKSTEP_TICK_PARTICIPANTS": config.lockstep_tick_participants,
            "GC_LOCKSTEP_TIMEOUT": str(config.lockstep_timeout_s),
            "GC_SIM_OBJECTS": ",".join(SCENE_OBJECTS), "GC_SEED": str(config.seed),
            "GC_LIBRARY_PORT": str(library_port), "GC_LIBRARY_URL": f"http://127.0.0.1:{library_port}"}


class DemoRun:
    """One run of the script against a stack it starts and stops."""

    def __init__(self, config: DemoConfig, say: Callable[[str], None] = print):
        self.config = config
        self.say = say
        self.data_dir = config.data_dir or Path(tempfile.mkdtemp(prefix="graspcycle-demo-"))
        self.log_path = self.data_dir / "demo.log"
        self.events: list[LearnerEvent] = []
        self.objects: ObjectTrack | None = None
        self.status: dict[str, ServiceStatus] = {}
        """Latest status of each service (``status/{service}``)."""
        self.restarts: dict[str, int] = {}
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._log = None
        self.stack: Stack | None = None
        self.session = None
        self.client = None

    # ------------------------------------------------------------------ stack

    def start(self, step: Step) -> None:
        from services.library.client import LibraryClient

        t0 = time.monotonic()
        self.data_dir.mkdir(parents=True, exist_ok=True)
        self._log = log = self.log_path.open("a", buffering=1)
        verbose = self.config.verbose

        def echo(line: str) -> None:
            if log.closed:  # a child's last lines after the stack stopped
                return
            log.write(line + "\n")
            if verbose:
                self.say(line)

        endpoint = f"tcp/127.0.0.1:{free_port()}"
        library_port = free_port()
        library_url = f"http://127.0.0.1:{library_port}"
        env = stack_environment(self.config, library_port)
        self.stack = Stack(self.config.services, data_dir=self.data_dir, listen=endpoint, viewer=self.config.viewer,
                           restart=True, env=env, echo=echo)
        self.stack.start()
        threading.Thread(target=self._supervise, name="supervise", daemon=True).start()
        self.session = bus.open_session([endpoint])
        bus.subscribe(self.session, keys.learner_events(), LearnerEvent, self._on_event)
        bus.subscribe(self.session, keys.perception("objects"), ObjectTrack, self._on_objects)
        for service in self.config.services:
            bus.subscribe(self.session, keys.status(service), ServiceStatus, self._on_status)
        self.client = LibraryClient(library_url, stack_token(self.data_dir))
        step.detail |= {"router": endpoint, "library": f"{library_url}/v1", "data_dir": str(self.data_dir)}
        wanted = set(self.config.services)
        live = bus.wait_alive(self.session, keys.alive_all(), wanted, timeout_s=self.config.startup_timeout_s)
        deadline = time.monotonic() + self.config.startup_timeout_s
        while not self.client.ready() and time.monotonic() < deadline:
            time.sleep(0.5)
        missing = sorted(wanted - live)
        if missing:
            raise StepFailed(f"services not alive after {self.config.startup_timeout_s:.0f} s: {missing}")
        if not self.client.ready():
            raise StepFailed("the library is not ready")
        step.detail["startup_s"] = round(time.monotonic() - t0, 1)
        step.detail["warm_up_s"] = round(self.wait_ready(), 1)

    def wait_ready(self) -> float:
        """Until every service's status, published after this call began, says it is ready (its
        warm-ups finished); returns the seconds waited. A demonstration started while a service
        still compiles would be seen only in part: lockstep waits for perception, but a compiling
        learner or executor takes a core from it."""
        t0 = time.monotonic()
        deadline = t0 + self.config.warm_up_timeout_s
        with self._lock:
            self.status.clear()  # only statuses published from now on count (a restarted service's)
        told = False
        while True:
            with self._lock:
                waiting = sorted(s for s in self.config.services
                                 if s not in self.status or not self.status[s].ready)
                warming = sorted({w for s in waiting if s in self.status
                                  for w in self.status[s].detail.get("warming", [])})
            if not waiting:
                return time.monotonic() - t0
            if time.monotonic() > deadline:
                raise StepFailed(f"services not ready after {self.config.warm_up_timeout_s:.0f} s: {waiting}"
                                 + (f" (still warming up: {', '.join(warming)})" if warming else ""))
            if warming and not told and time.monotonic() - t0 > 2.0:
                self.say(f"  waiting for {', '.join(waiting)} to warm up ({', '.join(warming)}): compiled once "
                         "on a fresh install, loaded from the cache afterwards")
                told = True
            time.sleep(0.2)

    def _supervise(self) -> None:
        assert self.stack is not None
        while not self._stop.wait(0.2):
            before = {n: c.process.pid for n, c in self.stack.children.items()}
            self.stack.supervise()
            for name, child in self.stack.children.items():
                if before.get(name) != child.process.pid:
                    with self._lock:
                        self.restarts[name] = self.restarts.get(name, 0) + 1

    def stop(self) -> None:
        self._stop.set()
        if self.client is not None:
            self.client.close()
        if self.session is not None:
            self.session.close()
        if self.stack is not None:
            self.stack.stop()
        if self._log is not None:
            self._log.close()

    def _on_event(self, event: LearnerEvent, _key: str) -> None:
        with self._lock:
            self.events.append(event)

    def _on_objects(self, track: ObjectTrack, _key: str) -> None:
        self.objects = track

    def _on_status(self, status: ServiceStatus, _key: str) -> None:
        with self._lock:
            self.status[status.service] = status

    # ------------------------------------------------------------------ sim helpers

    def sim(self, query: str, message, timeout_s: float = 60.0) -> SimReply:
        reply = bus.request(self.session, keys.sim(query), message, SimReply, timeout_s=timeout_s)
        if not reply.ok:
            raise StepFailed(f"robot_sim refused {query}: {reply.error}")
        return reply

    def place(self, object_id: str) -> dict:
        """A fresh scene (sim reset) with ``object_id`` at the default place, seen by perception."""
        from grasp import objects
        from services.robot_sim import scene

        self.sim("reset", SimReset(seed=self.config.seed))
        obj = objects.get_object(object_id)
        pose = objects.pose_matrix(scene.OBJECT_PLACE + [0.0, 0.0, obj.rest_height], np.array([1.0, 0, 0, 0]))
        spawned = self.sim("spawn", SimSpawn(object_ids=[object_id], poses=pose[None]))
        since = spawned.stamp_ns
        self.objects = None  # only a track of the new scene counts
        deadline = time.monotonic() + self.config.see_timeout_s
        while time.monotonic() < deadline:
            track = self.objects
            if track is not None and since <= track.stamp_ns and object_id in track.labels:
                return {"seen_at_s": track.stamp_ns * 1e-9,
                        "seen_m": [round(float(v), 4) for v in track.center[track.labels.index(object_id)]]}
            time.sleep(0.05)
        last = self.objects.labels if self.objects is not None else "nothing"
        raise StepFailed(f"perception did not report {object_id} within {self.config.see_timeout_s:.0f} s "
                         f"(last object track: {last})", "perception")

    def wait_demonstrator(self) -> dict:
        """Until the demonstrator has finished; returns the simulator's state then."""
        deadline = time.monotonic() + self.config.learn_timeout_s
        while time.monotonic() < deadline:
            state = self.sim("state", SimReset()).detail
            if not state.get("demonstration"):
                return state
            time.sleep(0.5)
        raise StepFailed("the demonstrator did not finish its demonstration")

    def lockstep_timeouts(self) -> int | None:
        """Camera sets robot_sim went on with without perception's ack (it slows the stack down,
        and perception skips frames: its tracks get gaps)."""
        return self.sim("state", SimReset()).detail.get("lockstep", {}).get("timeouts")

    # ------------------------------------------------------------------ steps

    def learn(self, step: Step, grasp_type: str, object_id: str, seed: int, hand_scale: float,
              expect: str, primitive: str = "") -> None:
        """A demonstration without a label; the learner's outcome must be ``expect`` (created /
        updated), of ``primitive`` when given, and stored in the library."""
        seen, t0 = self.demonstrate(step, grasp_type, object_id, seed, hand_scale)
        outcome = self.learned(step, seen, t0)
        if outcome.kind != expect:
            raise StepFailed(f"expected {expect}, the learner reported {outcome.kind} of {outcome.primitive!r}",
                             "classification")
        if primitive and outcome.primitive != primitive:
            raise StepFailed(f"expected {expect} of {primitive!r}, the learner chose {outcome.primitive!r}",
                             "classification")

    def demonstrate(self, step: Step, grasp_type: str, object_id: str, seed: int,
                    hand_scale: float) -> tuple[int, float]:
        """Place the object, start the demonstration; returns (events seen before it, wall start)."""
        step.detail |= {"grasp_type": grasp_type, "object": object_id, "label": None, "hand_scale": hand_scale}
        step.detail |= self.place(object_id)
        with self._lock:
            seen = len(self.events)
        t0 = time.monotonic()
        reply = self.sim("demonstrate", SimDemonstrate(grasp_type=grasp_type, object_id=object_id,
                                                       hand_scale=hand_scale, seed=seed))
        step.detail["demonstration_s"] = round(float(reply.detail.get("duration_s", 0.0)), 2)
        return seen, t0

    def learned(self, step: Step, seen: int, t0: float) -> LearnerEvent:
        """The stored outcome of the demonstration started after event ``seen``, checked in the
        library; the demonstrator has finished when this returns."""
        outcome = self._outcome(seen, t0 + self.config.learn_timeout_s)
        step.detail["lockstep_timeouts_total"] = self.lockstep_timeouts()
        perception = self.status.get("perception")
        step.detail["perception_status"] = {k: v for k, v in (perception.detail if perception else {}).items()
                                            if isinstance(v, (int, float, str))}
        with self._lock:
            step.detail["learner_events"] = [f"{e.demonstration_id} {e.kind}{': ' + e.reason if e.reason else ''}"
                                             for e in self.events[seen:]]
        if outcome is None:
            raise StepFailed(f"no learner outcome within {self.config.learn_timeout_s:.0f} s "
                             f"(events: {step.detail['learner_events'] or 'none'})",
                             "machinery" if step.detail["learner_events"] else "perception")
        step.detail["wall_to_outcome_s"] = round(time.monotonic() - t0, 2)
        if outcome.kind == "failed":
            # the detector's failures carry a code: the tracks showed no demonstration it could cut out
            code = outcome.detail.get("code")
            raise StepFailed(f"the learner failed{f' ({code})' if code else ''}: {outcome.reason}",
                             "perception" if code else "learning")
        step.detail |= {"outcome": outcome.kind, "primitive": outcome.primitive, "version": outcome.version,
                        "learn_latency_s": round(float(outcome.detail.get("latency_s", 0.0)), 3)}
        classified = next((e for e in self.events[seen:] if e.kind == "classified"
                           and e.demonstration_id == outcome.demonstration_id), None)
        if classified is not None:
            step.detail["classifier"] = classified.reason
        segmented = next((e for e in self.events[seen:] if e.kind == "segmented"
                          and e.demonstration_id == outcome.demonstration_id), None)
        if segmented is not None:
            step.detail["closing_tracked"] = segmented.detail.get("closing_tracked")
        self.check_stored(step, outcome)
        self.wait_demonstrator()
        return outcome

    def _outcome(self, seen: int, deadline: float) -> LearnerEvent | None:
        """The learner's verdict on the demonstration requested after event ``seen``: the first
        primitive created or updated; else, once the demonstrator has finished and every
        demonstration the learner started has an outcome, the last failure; None on timeout."""
        next_state = 0.0
        demonstrator_done = False
        while time.monotonic() < deadline:
            with self._lock:
                new = self.events[seen:]
            stored = next((e for e in new if e.kind in ("primitive_created", "primitive_updated")), None)
            if stored is not None:
                return stored
            if not demonstrator_done and time.monotonic() > next_state:
                demonstrator_done = not self.sim("state", SimReset()).detail.get("demonstration")
                next_state = time.monotonic() + 1.0
            failed = [e for e in new if e.kind == "failed"]
            started = {e.demonstration_id for e in new if e.kind == "demonstration_started"}
            decided = {e.demonstration_id for e in new if e.kind in OUTCOMES}
            if demonstrator_done and failed and started <= decided:
                return failed[-1]
            time.sleep(0.05)
        return None

    def check_stored(self, step: Step, outcome: LearnerEvent) -> None:
        """The library holds the version the learner announced, with its demonstration."""
        version = self.client.version(outcome.primitive, outcome.version)
        if version is None:
            raise StepFailed(f"the library has no version {outcome.version} of {outcome.primitive!r}")
        meta = self.client.primitive(outcome.primitive)
        step.detail |= {"library_versions": len(self.client.versions(outcome.primitive)),
                        "library_primitives": sorted(p["name"] for p in self.client.primitives()),
                        "stored_grasp_type": meta["grasp_type"] if meta else None,
                        "provenance": version.get("demonstrations", [])}
        if not version.get("demonstrations"):
            raise StepFailed("the stored version has no demonstration as provenance")

    def grasp(self, step: Step, object_id: str, primitive: str) -> None:
        step.detail |= {"object": object_id, "primitive": primitive}
        step.detail |= self.place(object_id)
        request = GraspRequest(request_id=uuid.uuid4().hex[:12], object_id=object_id, primitive=primitive)
        result = bus.request(self.session, keys.executor_grasp(), request, GraspResult,
                             timeout_s=self.config.grasp_timeout_s)
        step.detail |= {"phase": result.phase, "sim_duration_s": round(result.duration_s, 2),
                        "final_hand_error_mm": round(result.final_hand_error_m * 1e3, 1),
                        "result": {k: v for k, v in result.detail.items() if isinstance(v, (str, int, float, bool))}}
        if not result.success:
            # a refusal is the stack's failure, except a learned grasp type the object has no annotation for
            cause = "execution" if result.phase != "refused" else (
                "classification" if "is not annotated for" in result.reason else "machinery")
            raise StepFailed(f"the grasp failed in {result.phase}: {result.reason}", cause)

    def library_snapshot(self) -> dict:
        """Primitive name → version numbers, as the library lists them now ({} if it cannot say)."""
        if self.client is None:
            return {}
        try:
            return {p["name"]: sorted(v["number"] for v in self.client.versions(p["name"]))
                    for p in self.client.primitives()}
        except Exception as exc:  # the report says so instead of failing the run
            self.say(f"library snapshot failed: {exc}")
            return {}

    # ------------------------------------------------------------------ script

    def run(self) -> DemoReport:
        t0 = time.monotonic()
        report = DemoReport(data_dir=str(self.data_dir), log_file=str(self.log_path),
                            recording=self.config.viewer.where())
        seed = self.config.seed * 100
        first: dict[str, str] = {}

        def learn_first(step: Step) -> None:
            self.learn(step, *FIRST, seed + 1, 1.0, "primitive_created")
            first["primitive"] = step.detail["primitive"]

        def needs_first(make: Callable[[Step, str], None]) -> Callable[[Step], None]:
            def run_step(step: Step) -> None:
                if "primitive" not in first:
                    raise StepFailed(f"skipped: needs the primitive of step {LEARN_TRIPOD!r}", "skipped")
                make(step, first["primitive"])
            return run_step

        def learn_second(step: Step) -> None:
            self.learn(step, *SECOND, seed + 2, 1.05, "primitive_created")
            if step.detail["primitive"] == first.get("primitive"):
                raise StepFailed(f"the second type was stored as {step.detail['primitive']!r}, the first primitive",
                                 "classification")

        plan: list[tuple[str, Callable[[Step], None]]] = [("start stack", self.start), (LEARN_TRIPOD, learn_first)]
        for obj in GRASP_OBJECTS:
            plan.append((f"grasp {obj}", needs_first(lambda step, p, obj=obj: self.grasp(step, obj, p))))
        plan.append((LEARN_SECOND, learn_second))
        plan.append((UPDATE_TRIPOD, needs_first(
            lambda step, p: self.learn(step, *FIRST, seed + 3, 0.95, "primitive_updated", primitive=p))))
        try:
            for name, action in plan:
                step = Step(name)
                step_t0 = time.monotonic()
                self.say(f"▶ {name}")
                if report.steps and not report.steps[0].ok:
                    step.error, step.cause = "skipped: the stack did not start", "skipped"
                else:
                    try:
                        action(step)
                        step.ok = True
                    except StepFailed as exc:
                        step.error, step.cause = str(exc), exc.cause
                    except Exception as exc:  # the step's failure, reported; the run goes on
                        step.error, step.cause = f"{type(exc).__name__}: {exc}", "machinery"
                step.seconds = time.monotonic() - step_t0
                report.steps.append(step)
                self.say(f"{'✔' if step.ok else '✘'} {name} ({step.seconds:.1f} s)"
                         f"{'' if step.ok else f' ({step.cause}): ' + step.error}")
        finally:
            report.library = self.library_snapshot()
            self.stop()
            with self._lock:
                report.restarts = dict(self.restarts)
            report.wall_s = time.monotonic() - t0
        return report


def run_demo(config: DemoConfig, say: Callable[[str], None] = print) -> DemoReport:
    """Start the stack, run the script, stop the stack; the report says what happened."""
    return DemoRun(config, say).run()


def render(report: DemoReport, console) -> None:
    """The report as a rich table plus where things are."""
    from rich.table import Table

    table = Table(title="graspcycle demo", show_lines=False)
    for column in ("step", "result", "time", "what happened"):
        table.add_column(column)
    for s in report.steps:
        table.add_row(s.name, "[green]ok[/]" if s.ok else f"[red]FAILED[/] ({s.cause})", f"{s.seconds:.1f} s",
                      _summary(s) if s.ok else s.error)
    console.print(table)
    console.print(f"total {report.wall_s:.1f} s · data {report.data_dir} · service log {report.log_file} · "
                  f"recording {report.recording}")
    if report.restarts:
        console.print(f"services restarted by the launcher: {report.restarts}")
    console.print("[bold green]every step succeeded[/]" if report.ok else "[bold red]the cycle did not complete[/]")


def _summary(step: Step) -> str:
    d = step.detail
    if "outcome" in d:
        closing = d.get("closing_tracked")
        seen = f"; fingertips tracked {np.mean(closing):.0%} of the closing" if closing else ""
        return (f"{d['outcome'].removeprefix('primitive_')} {d['primitive']} v{d['version']} "
                f"(stored as {d.get('stored_grasp_type')}); learned {d['learn_latency_s']:.2f} s after the "
                f"demonstration ended; {d.get('classifier', '')}{seen}")
    if "phase" in d:
        return f"{d['primitive']}: {d['phase']}, hand error {d['final_hand_error_mm']} mm, {d['sim_duration_s']} s sim"
    return ", ".join(f"{k} {v}" for k, v in d.items())


def write_json(report: DemoReport, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report.to_dict(), indent=2, default=str) + "\n")
