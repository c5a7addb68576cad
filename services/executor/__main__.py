"""``python -m services.executor``: grasp requests → joint commands (DESIGN §5 executor).

Wiring only; the grasp itself is :class:`services.executor.controller.GraspController`.

* ``gc/{robot}/executor/grasp`` (queryable): a GraspRequest is answered with a GraspResult when
  the grasp ends (the caller waits; ``graspcycle grasp`` does). While one runs, a second request is
  answered at once with ``success=False`` and the reason. Unknown objects, inapplicable grasp
  types, a missing primitive or a library outage without a cached primitive are refused the same
  way.
* ``gc/{robot}/executor/cancel`` (queryable): GraspCancel of the running request → ExecutorStatus;
  the grasp aborts safely (open the hand, back off) and its GraspResult says "cancelled".
* ``gc/{robot}/executor/status``: ExecutorStatus every control tick while busy, and once a second idle.
* Inputs: joint state (each message is one control tick: the controller runs, a JointCommand goes
  to ``joints/command``), ``perception/objects``, ``perception/marker``, ``tactile/{side}``,
  ``ft/{side}``; ``gc/library/events`` refresh the primitive cache.
* Lockstep: the executor acknowledges every joint-state stamp it has processed on
  ``sync/executor`` (after that tick's JointCommand went out), so robot_sim started with
  ``--lockstep-tick-participants executor`` waits for its command at every control tick: joint
  commands at 100 Hz of simulated time. When it falls behind (robot_sim not waiting for it) it
  skips to the newest joint state (a tick's work is done on the latest senses, never on a
  backlog).
"""

from __future__ import annotations

import argparse
import collections
import os
import threading
import time
from dataclasses import dataclass

import zenoh

from grasp import objects as catalog
from grasp import reproduce
from proto import (DecodeError, ExecutorStatus, GraspCancel, GraspRequest, GraspResult, JointState, LibraryEvent,
                   MarkerTrack, ObjectTrack, StepAck, Tactile, Wrench, keys)
from services import base
from services.executor import dashboard
from services.executor.controller import (ExecutorOptions, GraspAbort, GraspController, Observation, RobotModel,
                                          TickOutput)
from services.executor.primitives import PrimitiveSource, PrimitiveUnavailable
from services.library.client import DEFAULT_URL, LibraryClient


def add_arguments(parser: argparse.ArgumentParser) -> None:
    env = os.environ.get
    parser.add_argument("--library-url", default=env("GC_LIBRARY_URL", DEFAULT_URL), help="library base URL [GC_LIBRARY_URL]")
    parser.add_argument("--library-token", default=env("GC_LIBRARY_TOKEN", ""),
                        help="library bearer token with read scope [GC_LIBRARY_TOKEN]")
    parser.add_argument("--side", default=env("GC_EXECUTOR_SIDE", "right"), choices=["right"],
                        help="the grasping hand [GC_EXECUTOR_SIDE]")
    parser.add_argument("--approach-s", type=float, default=float(env("GC_EXECUTOR_APPROACH_S", "3.0")),
                        help="duration of the hand approach, s [GC_EXECUTOR_APPROACH_S]")
    parser.add_argument("--servo-timeout-s", type=float, default=float(env("GC_EXECUTOR_SERVO_TIMEOUT_S", "4.0")),
                        help="visual servoing gives up after this long, s [GC_EXECUTOR_SERVO_TIMEOUT_S]")
    parser.add_argument("--servo-tolerance-mm", type=float, default=float(env("GC_EXECUTOR_SERVO_TOLERANCE_MM", "3.0")),
                        help="servoing stops below this visual error, mm [GC_EXECUTOR_SERVO_TOLERANCE_MM]")


@dataclass
class Active:
    request: GraspRequest
    controller: GraspController
    query: zenoh.Query
    primitive: str
    from_cache: bool
    started_ns: int | None = None


class Executor:
    """The executor's state: latest senses, the running grasp, the primitive cache."""

    def __init__(self, service: base.Service, robot: RobotModel, primitives: PrimitiveSource,
                 options: ExecutorOptions):
        self.service, self.robot, self.primitives, self.options = service, robot, primitives, options
        self.lock = threading.Lock()
        self.objects: ObjectTrack | None = None
        self.marker: MarkerTrack | None = None
        self.tactile: Tactile | None = None
        self.wrench: Wrench | None = None
        self.active: Active | None = None
        self.ticks: collections.deque[JointState] = collections.deque(maxlen=16)
        self.wake = threading.Event()
        robot_name = service.robot
        self.pub_command = service.publisher(keys.joints_command(robot_name))
        self.pub_status = service.publisher(keys.executor_status(robot_name))
        self.pub_ack = service.publisher(keys.step_ack(service.name, robot_name))
        self.recording = dashboard.open_recording(service.config)

    # ------------------------------------------------------------------ inputs
    def on_joints(self, msg: JointState, _key: str) -> None:
        self.ticks.append(msg)
        self.wake.set()

    def on_objects(self, msg: ObjectTrack, _key: str) -> None:
        if self.objects is None:
            self.service.log.info("first object track: %s", msg.labels)
        self.objects = msg

    def on_marker(self, msg: MarkerTrack, _key: str) -> None:
        if msg.side == self.robot.side:
            self.marker = msg

    def on_tactile(self, msg: Tactile, _key: str) -> None:
        if msg.side == self.robot.side:
            self.tactile = msg

    def on_wrench(self, msg: Wrench, _key: str) -> None:
        if msg.side == self.robot.side:
            self.wrench = msg

    # ------------------------------------------------------------------ requests
    def on_grasp_query(self, query: zenoh.Query) -> None:
        """Decode, refuse or start a grasp; the reply is sent when the grasp ends."""
        try:
            request = GraspRequest.decode(query.payload.to_bytes() if query.payload is not None else b"")
        except DecodeError as exc:
            self.service.counters.add("dropped")
            self.service.drops.drop(str(query.key_expr), str(exc))
            query.reply_err(f"bad GraspRequest: {exc}".encode())
            return
        self.service.counters.add("messages_in")
        with self.lock:
            busy = self.active
        if busy is not None:
            self._reply(query, GraspResult(request_id=request.request_id, success=False, phase="refused",
                                           reason=f"busy with request {busy.request.request_id!r}; one grasp at a time"))
            return
        try:
            active = self._prepare(request, query)
        except (GraspAbort, PrimitiveUnavailable, ValueError) as exc:
            self._reply(query, GraspResult(request_id=request.request_id, success=False, phase="refused", reason=str(exc)))
            return
        with self.lock:
            if self.active is not None:
                self._reply(query, GraspResult(request_id=request.request_id, success=False, phase="refused",
                                               reason=f"busy with request {self.active.request.request_id!r}"))
                return
            self.active = active
        self.service.log.info("grasp %s: %s on %s with %s%s", request.request_id, active.controller.grasp_type,
                              request.object_id, active.primitive, " (cached: library unavailable)" if active.from_cache else "")

    def _prepare(self, request: GraspRequest, query: zenoh.Query) -> Active:
        models = catalog.catalog()
        if request.object_id not in models:
            raise GraspAbort(f"unknown object {request.object_id!r}; known: {sorted(models)}")
        obj = models[request.object_id]
        fetched = (self.primitives.for_type(request.grasp_type) if request.grasp_type
                   else self.primitives.get(request.primitive))
        grasp_type = request.grasp_type or fetched.primitive.grasp_type
        options = ExecutorOptions(**{**self.options.__dict__, "servo": request.servo, "coupling": request.coupling})
        reference = models[f"{obj.shape}_medium"]
        controller = GraspController(self.robot, fetched.primitive, obj, reference, grasp_type, options,
                                     request_id=request.request_id)
        return Active(request, controller, query, fetched.reference, fetched.from_cache)

    def on_cancel(self, cancel: GraspCancel) -> ExecutorStatus:
        with self.lock:
            active = self.active
            if active is None or (cancel.request_id and cancel.request_id != active.request.request_id):
                return ExecutorStatus(request_id=cancel.request_id, busy=active is not None,
                                      phase="idle" if active is None else active.controller.phase)
            active.controller.cancel("cancelled by request")
            return ExecutorStatus(request_id=active.request.request_id, busy=True, phase=active.controller.phase)

    def _reply(self, query: zenoh.Query, result: GraspResult) -> None:
        try:
            query.reply(query.key_expr, result.encode())
            query.drop()
            self.service.counters.add("messages_out")
        except Exception:
            self.service.log.warning("could not reply to grasp request %s", result.request_id, exc_info=True)

    # ------------------------------------------------------------------ control loop
    def run(self) -> None:
        last_idle = 0.0
        while not self.service.stopping.is_set():
            self.wake.wait(0.2)
            self.wake.clear()
            if self.ticks:
                latest = self.ticks[-1]  # behind the simulator: skip to the newest state, never lag further
                self.ticks.clear()
                self.tick(latest)
            if self.active is None and time.monotonic() - last_idle > 1.0:
                last_idle = time.monotonic()
                self.pub_status.put(ExecutorStatus(busy=False, phase="idle"))

    def tick(self, joints: JointState) -> None:
        with self.lock:
            active = self.active
        if active is not None:
            if active.started_ns is None:
                active.started_ns = joints.stamp_ns
            obs = Observation(stamp_ns=joints.stamp_ns, joints=joints, objects=self.objects, marker=self.marker,
                              tactile=self.tactile, wrench=self.wrench)
            try:
                out = active.controller.tick(obs)
            except Exception as exc:  # a bug must not leave the arm moving: stop and report
                self.service.log.exception("controller failed")
                out = TickOutput(command=None, phase=active.controller.phase, progress=0.0, hand_error_m=0.0,
                                 coupling_force=0.0, done=True, reason=f"executor error: {type(exc).__name__}: {exc}")
            if out.command is not None:
                self.pub_command.put(out.command)
            self.pub_status.put(ExecutorStatus(stamp_ns=joints.stamp_ns, request_id=active.request.request_id,
                                               busy=not out.done, phase=out.phase, progress=out.progress,
                                               hand_error_m=out.hand_error_m, coupling_force=out.coupling_force))
            dashboard.log_tick(self.recording, joints.stamp_ns, active.controller, out)
            if out.done:
                self._finish(active, out, joints.stamp_ns)
        self.pub_ack.put(StepAck(stamp_ns=joints.stamp_ns, frame="base", service=self.service.name))

    def _finish(self, active: Active, out: TickOutput, stamp_ns: int) -> None:
        detail = dict(out.detail, primitive=active.primitive, primitive_from_cache=active.from_cache)
        result = GraspResult(stamp_ns=stamp_ns, request_id=active.request.request_id, success=out.success,
                             phase=out.phase, reason=out.reason, final_hand_error_m=out.hand_error_m,
                             duration_s=(stamp_ns - (active.started_ns or stamp_ns)) * 1e-9, detail=detail)
        with self.lock:
            self.active = None  # before the reply: a caller's next request must not find the executor busy
        self._reply(active.query, result)
        dashboard.log_result(self.recording, stamp_ns, result)
        self.service.log.info("grasp %s: %s (%s) %s", result.request_id, "success" if result.success else "failed",
                              result.phase, result.reason)


def run(service: base.Service) -> None:
    extra = service.config.extra
    options = ExecutorOptions(approach_s=extra.approach_s, servo_timeout_s=extra.servo_timeout_s,
                              servo_tolerance_m=extra.servo_tolerance_mm * 1e-3)
    primitives = PrimitiveSource(LibraryClient(extra.library_url, extra.library_token))
    executor = Executor(service, RobotModel(extra.side), primitives, options)
    robot = service.robot
    handles = [
        service.subscribe(keys.joints_state(robot), JointState, executor.on_joints),
        service.subscribe(keys.perception("objects", robot), ObjectTrack, executor.on_objects),
        service.subscribe(keys.perception("marker", robot), MarkerTrack, executor.on_marker),
        service.subscribe(keys.tactile(extra.side, robot), Tactile, executor.on_tactile),
        service.subscribe(keys.ft(extra.side, robot), Wrench, executor.on_wrench),
        service.subscribe(keys.library_events(), LibraryEvent, primitives.on_event),
        service.session.declare_queryable(keys.executor_grasp(robot), executor.on_grasp_query),
        service.serve(keys.executor_cancel(robot), GraspCancel, executor.on_cancel),
    ]
    try:
        executor.run()
    finally:
        for handle in handles:
            handle.undeclare()


def main(argv: list[str] | None = None) -> int:
    return base.main("executor", run, argv, add_arguments, __doc__,
                     warm_ups={"the grasp integrator": reproduce.warm_up})


if __name__ == "__main__":
    raise SystemExit(main())
