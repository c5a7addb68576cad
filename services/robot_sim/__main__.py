"""``python -m services.robot_sim``: the simulator as a service (thin wiring over :class:`Simulator`).

Publishes every DESIGN §4 robot_sim key (clock, cameras, joints, F/T, tactile, IMU and, unless
``--no-ground-truth``, ``gt/**``), takes JointCommands and lockstep StepAcks, and answers the sim
queries ``gc/{robot}/sim/{reset,spawn,demonstrate,inject_errors,state}`` with a SimReply.
Bad input is answered with ``SimReply(ok=False, error=...)`` or counted and dropped; the
simulator itself never stops on it.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from pathlib import Path

import services.robot_sim  # noqa: F401  (selects EGL before mujoco is imported)
from proto import (
    DecodeError,
    JointCommand,
    Message,
    SimDemonstrate,
    SimInjectErrors,
    SimReply,
    SimReset,
    SimSpawn,
    StepAck,
    bus,
    keys,
)
from proto.messages import CLOCK_MODES
from services import base
from services.dashboard import open_recording
from services.robot_sim.dashboard import SceneLogger
from services.robot_sim.injection import ErrorLevels
from services.robot_sim.layout import CAMERA_NAMES
from services.robot_sim.lockstep import LockstepBarrier
from services.robot_sim.runner import SimLoop
from services.robot_sim.simulator import FOVEAL_MODES, SimConfig, Simulator, SimInputError

STATUS_EVERY_TICKS = 100


def _env(name: str, default: str) -> str:
    return os.environ.get(f"GC_{name}", default)


def _names(text: str) -> tuple[str, ...]:
    return tuple(n.strip() for n in text.split(",") if n.strip())


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--mode", choices=CLOCK_MODES, default=_env("SIM_MODE", "realtime"),
                        help="clock mode (DESIGN §4 Time) [GC_SIM_MODE]")
    parser.add_argument("--lockstep-participants", default=_env("LOCKSTEP_PARTICIPANTS", "perception"),
                        help="services whose StepAck lockstep waits for, comma separated [GC_LOCKSTEP_PARTICIPANTS]")
    parser.add_argument("--lockstep-tick-participants", default=_env("LOCKSTEP_TICK_PARTICIPANTS", ""),
                        help="services whose StepAck lockstep waits for after every control tick, comma separated "
                             "(the executor: its commands at the control rate in simulated time) "
                             "[GC_LOCKSTEP_TICK_PARTICIPANTS]")
    parser.add_argument("--lockstep-timeout", type=float, default=float(_env("LOCKSTEP_TIMEOUT", "2.0")),
                        help="wall seconds to wait for the acks of one camera set [GC_LOCKSTEP_TIMEOUT]")
    parser.add_argument("--lockstep-startup-wait", type=float, default=float(_env("LOCKSTEP_STARTUP_WAIT", "10")),
                        help="wall seconds to wait for the participants to come alive before the first tick")
    parser.add_argument("--physics-hz", type=float, default=500.0)
    parser.add_argument("--control-hz", type=float, default=100.0)
    parser.add_argument("--camera-hz", type=float, default=25.0)
    parser.add_argument("--cameras", default=",".join(CAMERA_NAMES), help="cameras to render, comma separated")
    parser.add_argument("--foveal", choices=FOVEAL_MODES, default=_env("SIM_FOVEAL", "always"),
                        help="render the foveal cameras always or only while the demonstrator acts [GC_SIM_FOVEAL]")
    parser.add_argument("--objects", default=_env("SIM_OBJECTS", "cylinder_medium"),
                        help="catalog objects on the table at start, comma separated [GC_SIM_OBJECTS]")
    parser.add_argument("--image-noise", type=float, default=2.0, help="camera noise σ, grey levels")
    parser.add_argument("--joint-noise", type=float, default=0.0, help="encoder noise σ, rad")
    parser.add_argument("--ft-noise", type=float, default=0.0, help="F/T and tactile noise σ, N and N·m")
    parser.add_argument("--encoder-offset", type=float, default=0.0, help="encoder offset σ per joint, rad")
    parser.add_argument("--camera-translation", type=float, default=0.0, help="camera extrinsic error, m")
    parser.add_argument("--camera-rotation", type=float, default=0.0, help="camera extrinsic error, rad")
    parser.add_argument("--seed", type=int, default=int(_env("SEED", "0")), help="seed of error draws and noise")
    parser.add_argument("--c3d-dir", type=Path, default=None, help="write every demonstration's markers as C3D here")
    parser.add_argument("--no-ground-truth", action="store_true", help="do not publish gt/** keys")


def sim_config(args: argparse.Namespace) -> SimConfig:
    return SimConfig(
        physics_hz=args.physics_hz,
        control_hz=args.control_hz,
        camera_hz=args.camera_hz,
        cameras=_names(args.cameras),
        objects=_names(args.objects),
        errors=ErrorLevels(
            encoder_offset_std_rad=args.encoder_offset, camera_translation_m=args.camera_translation,
            camera_rotation_rad=args.camera_rotation, image_noise_std=args.image_noise,
            joint_noise_std_rad=args.joint_noise, ft_noise_std=args.ft_noise, seed=args.seed,
        ),
        c3d_dir=args.c3d_dir,
        foveal=args.foveal,
    )


def channel_key(channel: tuple, robot: str) -> str:
    """The proto key of a :mod:`runner` channel."""
    kind, *rest = channel
    if kind == "clock":
        return keys.clock(robot)
    if kind == "joints":
        return keys.joints_state(robot)
    if kind == "imu":
        return keys.imu(robot)
    if kind == "ft":
        return keys.ft(rest[0], robot)
    if kind == "tactile":
        return keys.tactile(rest[0], robot)
    if kind == "camera":
        return keys.camera(rest[0], rest[1], robot)
    if kind == "gt":
        return keys.gt("/".join(rest), robot)
    raise ValueError(f"unknown channel {channel!r}")


class SimService:
    """Queries, commands and acks of one running simulator."""

    def __init__(self, service: base.Service, sim: Simulator, barrier: LockstepBarrier | None):
        self.service = service
        self.sim = sim
        self.barrier = barrier
        self._publishers: dict[tuple, bus.Publisher] = {}
        recording = open_recording(service.config)
        self.scene = None if recording is None else SceneLogger(recording, sim)

    def publish(self, channel: tuple, message: Message) -> None:
        if self.scene is not None and channel[0] == "camera":
            self.scene.log(message.stamp_ns, message.set_seq)
        publisher = self._publishers.get(channel)
        if publisher is None:
            publisher = self.service.publisher(channel_key(channel, self.service.robot))
            self._publishers[channel] = publisher
        try:
            publisher.put(message)
        except DecodeError as exc:  # a reading the wire contract refuses is dropped, not fatal
            self.service.counters.add("errors")
            self.service.drops.drop(publisher.key, f"not published: {exc}")

    def _reply(self, action: Callable[[], dict]) -> SimReply:
        try:
            return SimReply(stamp_ns=self.sim.stamp_ns, ok=True, detail=action()).validate()
        except (SimInputError, ValueError) as exc:
            return SimReply(stamp_ns=self.sim.stamp_ns, ok=False, error=str(exc))
        except Exception as exc:  # the simulator must answer, not die
            self.service.counters.add("errors")
            self.service.log.exception("sim query failed")
            return SimReply(stamp_ns=self.sim.stamp_ns, ok=False, error=f"internal error: {type(exc).__name__}: {exc}")

    def on_reset(self, request: SimReset) -> SimReply:
        def action() -> dict:
            self.sim.reset(request.seed)
            return {"stamp_ns": self.sim.stamp_ns}
        return self._reply(action)

    def on_spawn(self, request: SimSpawn) -> SimReply:
        return self._reply(lambda: self.sim.spawn(request.object_ids, request.poses, request.replace))

    def on_demonstrate(self, request: SimDemonstrate) -> SimReply:
        return self._reply(lambda: self.sim.demonstrate(
            request.grasp_type, request.object_id, request.speed, request.hand_scale, request.seed))

    def on_inject_errors(self, request: SimInjectErrors) -> SimReply:
        def action() -> dict:
            levels = ErrorLevels(
                encoder_offset_std_rad=request.encoder_offset_std_rad,
                camera_translation_m=request.camera_translation_m,
                camera_rotation_rad=request.camera_rotation_rad,
                image_noise_std=request.image_noise_std,
                joint_noise_std_rad=request.joint_noise_std_rad,
                ft_noise_std=request.ft_noise_std,
                seed=request.seed,
            )
            return self.sim.inject_errors(levels)
        return self._reply(action)

    def on_state(self, _request: SimReset) -> SimReply:
        def action() -> dict:
            state = self.sim.state()
            if self.barrier is not None:
                state["lockstep"] = {"participants": sorted(self.barrier.participants),
                                     "tick_participants": sorted(self.barrier.tick_participants),
                                     "timeouts": self.barrier.timeouts, "stale_acks": self.barrier.stale_acks}
            return state
        return self._reply(action)

    def on_command(self, command: JointCommand, _key: str) -> None:
        outcome = self.sim.command(command)
        if outcome.rejected or outcome.unknown:
            self.service.counters.add("dropped")

    def on_ack(self, ack: StepAck, key: str) -> None:
        service = ack.service or key.rsplit("/", 1)[-1]
        if self.barrier is not None:
            self.barrier.ack(service, ack.stamp_ns)


def run(service: base.Service) -> None:
    args = service.config.extra
    try:
        sim = Simulator(sim_config(args))
    except ValueError as exc:
        raise SystemExit(f"robot_sim: bad configuration: {exc}") from None
    barrier = None
    if args.mode == "lockstep":
        participants = _names(args.lockstep_participants)
        tick_participants = _names(args.lockstep_tick_participants)
        barrier = LockstepBarrier(participants, args.lockstep_timeout, tick_participants)
        participants = tuple(dict.fromkeys(participants + tick_participants))
        if args.lockstep_startup_wait > 0 and participants:
            live = bus.wait_alive(service.session, keys.alive_all(service.robot), participants,
                                  timeout_s=args.lockstep_startup_wait)
            missing = sorted(set(participants) - live)
            if missing:
                service.log.warning("lockstep participants %s are not alive; starting anyway", missing)
    wiring = SimService(service, sim, barrier)
    robot = service.robot
    handles = [
        service.subscribe(keys.joints_command(robot), JointCommand, wiring.on_command),
        service.subscribe(keys.step_acks(robot), StepAck, wiring.on_ack),
        service.serve(keys.sim("reset", robot), SimReset, wiring.on_reset),
        service.serve(keys.sim("spawn", robot), SimSpawn, wiring.on_spawn),
        service.serve(keys.sim("demonstrate", robot), SimDemonstrate, wiring.on_demonstrate),
        service.serve(keys.sim("inject_errors", robot), SimInjectErrors, wiring.on_inject_errors),
        service.serve(keys.sim("state", robot), SimReset, wiring.on_state),
    ]
    loop = SimLoop(sim, wiring.publish, args.mode, barrier, ground_truth=not args.no_ground_truth)
    service.log.info("simulating in %s mode, cameras %s, objects %s", args.mode, ",".join(sim.config.cameras),
                     ",".join(sim.config.objects) or "none")
    try:
        while not service.stopping.is_set():
            loop.run(service.stopping, max_ticks=STATUS_EVERY_TICKS)
            service.detail.update(
                stamp_ns=sim.stamp_ns, rtf=round(loop.rtf, 3), commands=dict(sim.commands.counts),
                lockstep_timeouts=barrier.timeouts if barrier else 0,
            )
    finally:
        for handle in handles:
            handle.undeclare()
        sim.close()


def main(argv: list[str] | None = None) -> int:
    return base.main("robot_sim", run, argv, add_arguments, description=__doc__.splitlines()[0])


if __name__ == "__main__":
    raise SystemExit(main())
