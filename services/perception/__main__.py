"""``python -m services.perception``: the robot's eyes as a service (DESIGN §5 perception).

Subscribes to the four cameras (``camera/*/*``), the joint state, the head IMU (the cameras'
tilt against gravity, :mod:`services.perception.head_tilt`) and the executor's status
(while a grasp runs the gaze attends to the robot's own hand and objects); assembles camera sets
by ``set_seq``; runs :class:`services.perception.pipeline.Perception` on each set in a
worker thread; publishes ``perception/{hand,fingertips,objects,marker}`` and, with active
gaze, a JointCommand for the head and eyes on ``joints/command``; then acknowledges the set
with a StepAck on ``sync/perception`` (lockstep). It never subscribes to ``gt/``.

Robustness: a set older than the last processed one is dropped as out of order (a jump
back by more than a second is a simulator reset and resets the trackers) and acknowledged all
the same, so that lockstep never waits for a set perception will not process (a reset early in a
run, a smaller jump back, used to stall the simulator for a lockstep timeout per set); a set that
stays incomplete for ``--set-timeout-ms`` is processed with the cameras it has; when
processing falls behind, only the newest set is processed and the skipped ones counted.
"""

from __future__ import annotations

import argparse
import threading
import time

import numpy as np

from proto import CameraFrame, ExecutorStatus, Imu, JointCommand, JointState, MarkerTrack, StepAck, keys
from services.base import Service, main
from services.dashboard import open_recording
from services.perception.dashboard import log_set
from services.perception.gaze import GAZE_JOINTS, GazeController
from services.perception.objects import priors_from_catalog
from services.perception.pipeline import Perception, PerceptionConfig, warm_up

CAMERAS = ("left_wide", "left_foveal", "right_wide", "right_foveal")
RESET_JUMP_NS = 1_000_000_000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--handedness", choices=("right", "left"), default="right",
                        help="the demonstrator's hand (labelling order)")
    parser.add_argument("--no-gaze", action="store_true", help="do not move the head and eyes")
    parser.add_argument("--objects-every", type=int, default=5, help="segment objects every n-th camera set")
    parser.add_argument("--set-timeout-ms", type=float, default=150.0,
                        help="process an incomplete camera set after this long (wall time)")


class SetAssembler:
    """Collects CameraFrames into camera sets keyed by ``set_seq`` (thread-safe)."""

    def __init__(self, timeout_s: float):
        self.timeout_s = timeout_s
        self.pending: dict[int, tuple[float, dict[str, CameraFrame]]] = {}
        self.last_stamp = -1
        self.out_of_order = 0
        self.skipped = 0
        self.reset_seen = False
        self.cond = threading.Condition()

    def add(self, frame: CameraFrame) -> bool:
        """Take ``frame`` into its set; False when it is dropped as out of order."""
        with self.cond:
            if self.last_stamp >= 0 and frame.stamp_ns <= self.last_stamp:
                if self.last_stamp - frame.stamp_ns > RESET_JUMP_NS:
                    self.pending.clear()
                    self.last_stamp = -1
                    self.reset_seen = True
                else:
                    self.out_of_order += 1
                    return False
            entry = self.pending.setdefault(frame.set_seq, (time.monotonic(), {}))
            entry[1][f"{frame.eye}_{frame.kind}"] = frame
            self.cond.notify_all()
            return True

    def take(self, stop: threading.Event) -> tuple[dict[str, CameraFrame], bool] | None:
        """The next set to process (newest complete, or an expired incomplete one) and whether a reset was seen."""
        with self.cond:
            while not stop.is_set():
                now = time.monotonic()
                complete = [s for s, (_, f) in self.pending.items() if len(f) == len(CAMERAS)]
                expired = [s for s, (t, _) in self.pending.items() if now - t > self.timeout_s]
                ready = complete + expired
                if ready:
                    seq = max(ready, key=lambda s: max(f.stamp_ns for f in self.pending[s][1].values()))
                    frames = self.pending.pop(seq)[1]
                    stamp = max(f.stamp_ns for f in frames.values())
                    stale = [s for s, (_, f) in self.pending.items() if max(x.stamp_ns for x in f.values()) <= stamp]
                    for s in stale:
                        del self.pending[s]
                    self.skipped += len(stale)
                    self.last_stamp = stamp
                    reset, self.reset_seen = self.reset_seen, False
                    return frames, reset
                self.cond.wait(timeout=0.02)
        return None


def run(service: Service) -> None:
    cfg = service.config
    extra = cfg.extra
    robot = cfg.robot
    perception = Perception(priors_from_catalog(),
                            PerceptionConfig(handedness=extra.handedness, objects_every=extra.objects_every))
    gaze = None if extra.no_gaze else GazeController()
    recording = open_recording(cfg)
    assembler = SetAssembler(extra.set_timeout_ms / 1000.0)
    joints: dict[str, float] = {}
    joints_lock = threading.Lock()
    robot_grasping = threading.Event()
    """Set while the executor reports a grasp in progress: the gaze then attends to the robot's workspace."""

    pub_hand = service.publisher(keys.perception("hand", robot))
    pub_tips = service.publisher(keys.perception("fingertips", robot))
    pub_objects = service.publisher(keys.perception("objects", robot))
    pub_marker = service.publisher(keys.perception("marker", robot))
    pub_command = service.publisher(keys.joints_command(robot))
    pub_ack = service.publisher(keys.step_ack(service.name, robot))

    def on_frame(frame: CameraFrame, _key: str) -> None:
        if not assembler.add(frame):  # dropped: dealt with, as far as lockstep is concerned
            pub_ack.put(StepAck(stamp_ns=frame.stamp_ns, frame="base", service=service.name))

    def on_joints(state: JointState, _key: str) -> None:
        with joints_lock:  # every joint: the eyes' for the cameras' tilt and the gaze, the arms' for the wrist markers
            joints.update(zip(state.names, map(float, state.position)))

    imu: dict[str, np.ndarray] = {}
    """The head IMU's latest orientation (w, x, y, z): the cameras' tilt against gravity."""

    def on_imu(message: Imu, _key: str) -> None:
        imu["orientation"] = np.asarray(message.orientation, float)

    def on_executor(status: ExecutorStatus, _key: str) -> None:
        if status.busy:
            robot_grasping.set()
        else:
            robot_grasping.clear()

    service.subscribe(keys.cameras(robot), CameraFrame, on_frame)
    service.subscribe(keys.executor_status(robot), ExecutorStatus, on_executor)
    service.subscribe(keys.joints_state(robot), JointState, on_joints)
    service.subscribe(keys.imu(robot), Imu, on_imu)
    last_stamp = None
    while not service.stopping.is_set():
        taken = assembler.take(service.stopping)
        if taken is None:
            break
        frames, reset = taken
        stamp = max(f.stamp_ns for f in frames.values())
        if reset:
            service.log.info("simulation time jumped back: resetting the trackers")
            perception.reset()
            if gaze is not None:
                gaze.targets = {}
            last_stamp = None
        try:
            with joints_lock:
                readings = dict(joints)
            result = perception.process(frames, robot_grasping.is_set(), imu.get("orientation"), readings)
            pub_hand.put(result.hand)
            pub_tips.put(result.fingertips)
            if result.objects is not None:
                pub_objects.put(result.objects)
            seen = {m.side for m in result.markers}
            for m in result.markers:
                pub_marker.put(m)
            for side in ("right", "left"):
                if side not in seen:
                    pub_marker.put(MarkerTrack(stamp_ns=stamp, frame="base", side=side, lost=True))
            if gaze is not None and result.gaze_target is not None:
                _command_gaze(gaze, result, frames, joints, joints_lock, last_stamp, stamp, pub_command)
            log_set(recording, stamp, frames, result, perception)
        except Exception:  # a bug on one set must not stop the eyes
            service.counters.add("errors")
            service.log.exception("perception failed on the camera set at %d ns", stamp)
        finally:
            pub_ack.put(StepAck(stamp_ns=stamp, frame="base", service=service.name))
        last_stamp = stamp
        service.detail.update(sets=perception.sets, out_of_order=assembler.out_of_order, skipped=assembler.skipped)


def _command_gaze(gaze, result, frames, joints, joints_lock, last_stamp, stamp, pub_command) -> None:
    cams = {eye: (frames[f"{eye}_foveal"].K, frames[f"{eye}_foveal"].T_base_cam)
            for eye in ("left", "right") if f"{eye}_foveal" in frames}
    if not cams:
        return
    if not gaze.ready:
        with joints_lock:
            if not all(n in joints for n in GAZE_JOINTS):
                return
            gaze.reset(dict(joints))
    dt = 0.04 if last_stamp is None else max((stamp - last_stamp) * 1e-9, 1e-3)
    targets = gaze.update(result.gaze_target, cams, dt)
    pub_command.put(JointCommand(stamp_ns=stamp, frame="joints", source="perception",
                                 names=list(GAZE_JOINTS), position=np.array([targets[n] for n in GAZE_JOINTS])))


if __name__ == "__main__":
    raise SystemExit(main("perception", run, add_arguments=add_arguments,
                          description="stereo hand, fingertip, object and marker tracking; active gaze",
                          warm_ups={"the fingertip tracker": warm_up}))
