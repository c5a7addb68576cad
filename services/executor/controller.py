"""The grasp controller: one 10 ms control tick from observations to joint commands (§7.5, §8.5).

:class:`GraspController` is the executor's core. It owns no I/O: each :meth:`GraspController.tick`
takes what the robot senses (joint encoders, the perceived object and hand marker, tactile and
wrist F/T readings) and returns the joint command of the tick (arm joints and the 8 hand
actuators of one hand), a status and, at the end, the result. Tests drive it against the MuJoCo
simulator directly; the service drives it from zenoh messages.

Phases (``GraspResult.phase`` is the last one reached):

``ready``     joint-space minimum-jerk move to a pre-grasp pose (the hand backed off its grasp pose
              along the palm normal), the start of the hand approach;
``approach``  DMP (hand pose, §4.4) and VSG (fingertips, §4.3) integrated tick by tick with RK4 on
              one canonical phase (``grasp.integrate``); arm IK for the hand pose, finger IK for the
              fingertips;
``servo``     in the last part of the approach, position-based visual servoing (Vahrenkamp et al.
              2008; ``servo.PositionServo``) corrects the hand target from the perceived marker and
              object until the hand is within tolerance or a timeout, while the distance coupling of
              Eq 7.10 holds the fingers back by the visual hand-object distance; a tactile contact
              on any digit or the palm ends the approach where it happens (no pushing the object);
``close``     the involved digits close further until their tactile sensors report contact, then
              squeeze by a margin;
``lift``      the hand rises 10 cm (minimum jerk); ``hold`` 2 s, then the grasp is judged from
              tactile (each digit's median over the last 0.2 s) and F/T
              (``grasp.reproduce.judge_grasp``).

Any failure (unreachable target, lost perception, cancel) goes to ``abort``: stop, open the hand,
back off along the palm normal and up, then report the reason.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
from scipy.spatial.transform import Rotation, Slerp

from grasp.adapt import adapt_contacts
from grasp.dmp import DMP, QuaternionDMP
from grasp.integrate import GraspIntegrator
from grasp.objects import ObjectModel
from grasp.reproduce import (adapt_primitive_vsg, grasp_yaws, judge_grasp, object_pose_from_track,
                             object_scale, scaled_annotation)
from grasp.vsg import VSGParameters
from proto import JointCommand, JointState, MarkerTrack, ObjectTrack, Tactile, Wrench
from services.executor.arm_ik import ArmIK
from services.executor.embodiment import HandEmbodiment, hand_embodiment
from services.executor.finger_ik import HandIK
from services.executor.placement import cylinder_wrap, disc_pinch, grip_line_lateral, sphere_power
from services.executor.servo import PositionServo, hand_from_marker
from services.robot_sim import model as robot_model

TOUCH_DIGITS = ("thumb", "index", "middle", "ring", "pinkie", "palm")
PLAN_REACH_SCREEN_M = 0.05
"""Grasp yaws whose quick IK misses by more than this (position error + 0.05 m/rad × orientation
error, m) are not tried further; among the others the most natural arm posture goes first."""
GRASP_PALM_RANGE = (0.0, 1.2)
"""Palm joint range the finger IK may use when grasping (rad): cupping only, never bent back."""


class GraspAbort(Exception):
    """A grasp cannot go on; the message is the reason reported to the caller."""


@dataclass(frozen=True)
class ExecutorOptions:
    """Timing and tolerances of a grasp (s, m, rad)."""

    servo: bool = True
    coupling: bool = True
    ready_s: float = 3.0
    ready_clearance_m: float = 0.12
    approach_s: float = 3.0
    servo_from: float = 0.7
    """Servoing starts at this fraction of the approach (its last phase)."""
    servo_timeout_s: float = 4.0
    servo_tolerance_m: float = 0.003
    servo_gain: float = 0.3
    hold_back_distance_m: float = 0.005
    pregrasp_backoff_m: float = 0.10
    pregrasp_lift_m: float = 0.04
    close_rate_rad_s: float = 1.2
    close_timeout_s: float = 1.5
    squeeze_rad: float = 0.35
    touch_threshold_n: float = 0.2
    lift_m: float = 0.10
    lift_s: float = 1.5
    hold_s: float = 2.0
    judge_window_s: float = 0.2
    """The hold is judged on each digit's median tactile force over its last this long (s): the
    simulated contacts of a held object flicker, and a single tick read all digits at zero with
    the small cylinder held by thumb and middle finger at 0.7 and 0.4 N the ticks around it."""
    retreat_s: float = 1.0
    perception_timeout_s: float = 0.5
    ready_occlusion_s: float = 2.0
    """During the move to the pre-grasp pose the arm crosses the cameras' view of the object and
    perception may drop it for a moment (over the service stack: the large cylinder for more than
    0.5 s); that move follows its plan for up to this long without a sighting (s), the approach
    needs one every ``perception_timeout_s``."""
    acquire_timeout_s: float = 3.0
    """How long the plan waits for a settled sighting of the object (s)."""
    settle_sightings: int = 3
    settle_m: float = 0.015
    """The plan takes the object once its last ``settle_sightings`` sightings agree within
    ``settle_m`` (m, each from the mean): perception's first sightings of a freshly placed object
    come before its stereo calibration has settled (measured over the service stack: the first
    three of a sphere 0.3, 0.14 and 0.07 m off, then within 2 cm)."""
    reach_tolerance_m: float = 0.005
    track_tolerance_m: float = 0.015
    """While the hand moves (to the pre-grasp pose, approach, servoing, lift) the arm may miss a
    target by this much (m): it does its best and the servo loop sees the rest; only a larger miss
    aborts."""
    servo_max_offset_m: float = 0.03
    """The integrated servo correction is bounded by this (m): a hand held up by contact does
    not wind the correction up."""
    touch_accept_m: float = 0.01
    """A touch ends the servoed approach only once the visual hand error is within this (m) or the
    servo has timed out: a digit brushing the object on the way in, with the hand still beside its
    grasp pose, is no reason to close there."""
    dt: float = 0.01


@dataclass
class Observation:
    """What the robot senses at one tick (any reading may be missing: None)."""

    stamp_ns: int
    joints: JointState
    objects: ObjectTrack | None = None
    marker: MarkerTrack | None = None
    tactile: Tactile | None = None
    wrench: Wrench | None = None


@dataclass
class Primitive:
    """A grasp primitive as stored in the library: VSG instance and hand approach DMPs."""

    name: str
    grasp_type: str
    vsg: VSGParameters
    position_dmp: dict
    orientation_dmp: dict

    @classmethod
    def from_payload(cls, name: str, payload: dict) -> "Primitive":
        """From a library version payload (learner format: ``vsg`` and ``dmp.position/orientation``)."""
        try:
            vsg = VSGParameters.from_dict(payload["vsg"])
            dmp = payload["dmp"]
            return cls(name=name, grasp_type=str(payload["grasp_type"]), vsg=vsg,
                       position_dmp=dict(dmp["position"]), orientation_dmp=dict(dmp["orientation"]))
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"primitive {name!r} has an unusable payload: {exc}") from exc


def _dmp_from(spec: dict, kind: type, start: np.ndarray, goal: np.ndarray, duration: float):
    """The primitive's DMP (forcing term, basis, the demonstrated start and goal) retargeted to
    the robot's start and goal (``retarget``: the demonstrated shape turned and scaled onto the
    robot's approach)."""
    keys = ("alpha", "stiffness", "damping")
    kwargs = {k: float(spec[k]) for k in keys if k in spec}
    weights = np.asarray(spec.get("weights", np.zeros((3, 1))), float)
    centres = np.asarray(spec.get("centres", [1.0]), float)
    widths = np.asarray(spec.get("widths", [1.0]), float)
    args = (3,) if kind is DMP else ()
    dmp = kind(*args, n_basis=len(centres), weights=weights, centres=centres, widths=widths,
               start=spec.get("start", start), goal=spec.get("goal", goal), duration=duration, **kwargs)
    dmp.retarget(start, goal)
    return dmp


def _quat_wxyz(R: np.ndarray) -> np.ndarray:
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return np.array([w, x, y, z])


def _matrix(q_wxyz: np.ndarray) -> np.ndarray:
    w, x, y, z = q_wxyz
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def _pose(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, p
    return T


def flex_within_limits(desired: np.ndarray, upper: float) -> np.ndarray:
    """A unit's joint targets clipped to [0, upper], the flexion a saturated joint cannot take
    passed on to the unit's other joints (proximal first), so a digit whose distal joint is at
    its stop still squeezes."""
    out = np.clip(desired, 0.0, upper)
    spare = float(np.sum(np.maximum(desired - upper, 0.0)))
    for i in range(len(out)):
        add = min(spare, upper - out[i])
        out[i] += add
        spare -= add
    return out


def _min_jerk(u: float) -> float:
    u = min(max(u, 0.0), 1.0)
    return u ** 3 * (10 - 15 * u + 6 * u * u)


@dataclass
class TickOutput:
    command: JointCommand | None
    phase: str
    progress: float
    hand_error_m: float
    coupling_force: float
    done: bool = False
    success: bool = False
    reason: str = ""
    detail: dict = field(default_factory=dict)


class RobotModel:
    """The executor's kinematic models of one arm and hand, built once and shared by grasps."""

    def __init__(self, side: str = "right", include_hip: bool = True):
        self.side = side
        self.arm = ArmIK(side, include_hip=include_hip)
        self.hand = HandIK(side=side, palm_range=GRASP_PALM_RANGE)
        self.embodiment: HandEmbodiment = hand_embodiment(side)
        self.arm_joints = list(self.arm.joint_names)
        self.hand_actuators = list(robot_model.HAND_ACTUATORS[side])
        self.touch_sensors = [f"{side}_{d}_touch" for d in TOUCH_DIGITS]

    def configuration(self, joints: JointState) -> np.ndarray:
        """Pinocchio configuration from the encoder readings (unknown joints stay at zero)."""
        q = pin.neutral(self.arm.model)
        index = {n: i for i, n in enumerate(joints.names)}
        for name in self.arm.model.names[1:]:
            if name in index:
                joint = self.arm.model.getJointId(name)
                if self.arm.model.nqs[joint] == 1:
                    q[self.arm.model.idx_qs[joint]] = joints.position[index[name]]
        return q


class GraspController:
    """One grasp of one perceived object with one primitive (see the module docstring)."""

    def __init__(self, robot: RobotModel, primitive: Primitive, object_model: ObjectModel, reference: ObjectModel,
                 grasp_type: str, options: ExecutorOptions | None = None, request_id: str = ""):
        if grasp_type not in reference.grasps:
            raise GraspAbort(f"{grasp_type!r} is not annotated for {object_model.object_id}; "
                             f"applicable: {list(object_model.grasp_types)}")
        self.robot = robot
        self.primitive = primitive
        self.object = object_model
        self.reference = reference
        self.grasp_type = grasp_type
        self.options = options or ExecutorOptions()
        self.request_id = request_id
        self.servo = PositionServo(gain=self.options.servo_gain, tolerance_m=self.options.servo_tolerance_m)
        self.phase = "plan"
        self.phase_start_ns = 0
        self.start_ns: int | None = None
        self._last_tick_ns: int | None = None
        self._tick_s = self.options.dt
        """Simulated time since the previous tick (s): ``dt`` when the controller keeps up; more
        when it runs behind the robot (a loaded executor skips to the newest joint state), and
        what is integrated per tick follows the time that passed, not the tick count."""
        self.abort_reason = ""
        self.yaw: float | None = None
        """The object yaw of the planned grasp (rad); None before the plan."""
        self.success = False
        self.hand_error_m = math.nan
        self.coupling_force = 0.0
        self.log: dict[str, list] = {k: [] for k in ("t", "phase", "planned", "executed", "servo_error",
                                                     "coupling_force", "fingertips")}
        """Per approach tick: time (s), phase, planned and executed hand positions and the fingertip
        targets (base frame, m), servo error (m), coupling force: for dashboards and tests."""
        self._object_seen = False
        self._object_stamp_ns = -1
        self._new_object = False
        self._sightings: collections.deque[np.ndarray] = collections.deque(maxlen=self.options.settle_sightings)
        self._last_object_ns = 0
        """Stamp of the latest sighting of the object; perception segments objects only
        every few camera sets, so the latest sighting, not the latest message, is what counts."""
        self._last_marker_ns = 0
        self._marker_seen_ns = -1
        self._cancel = ""
        self._new_marker = False
        self._palm_hint: float | None = None
        self._hand_targets = np.zeros(len(robot.hand_actuators))
        self._arm_target: np.ndarray | None = None
        self._fingertip_targets: np.ndarray | None = None

    # ------------------------------------------------------------------ public
    def cancel(self, reason: str = "cancelled by request") -> None:
        self._cancel = reason

    def tick(self, obs: Observation) -> TickOutput:
        """One control tick: read ``obs``, advance the phase, return the command."""
        if self.start_ns is None:
            self.start_ns = obs.stamp_ns
        if self._last_tick_ns is not None:
            self._tick_s = max((obs.stamp_ns - self._last_tick_ns) * 1e-9, 0.0)
        self._last_tick_ns = obs.stamp_ns
        self._note_perception(obs)
        try:
            if self._cancel and self.phase not in ("abort", "done"):
                raise GraspAbort(self._cancel)
            handler = getattr(self, f"_{self.phase}")
            return handler(obs)
        except GraspAbort as exc:
            return self._begin_abort(obs, str(exc))

    # ------------------------------------------------------------------ perception bookkeeping
    def _find_object(self, track: ObjectTrack | None) -> tuple[np.ndarray, np.ndarray] | None:
        if track is None:
            return None
        for label, centre, size in zip(track.labels, track.center, track.size):
            if label == self.object.object_id:
                return np.asarray(centre, float), np.asarray(size, float)
        return None

    def _note_perception(self, obs: Observation) -> None:
        seen = self._find_object(obs.objects)
        if seen is not None:
            self._object_centre, self._object_size = seen
            self._object_seen, self._last_object_ns = True, obs.stamp_ns
            self._new_object = obs.objects.stamp_ns != self._object_stamp_ns
            self._object_stamp_ns = obs.objects.stamp_ns
            if self._new_object:
                self._sightings.append(self._object_centre.copy())
        if obs.marker is not None and not obs.marker.lost and obs.marker.side == self.robot.side:
            if obs.marker.stamp_ns != self._marker_seen_ns:
                self._marker_seen_ns = obs.marker.stamp_ns
                self._marker = np.asarray(obs.marker.position, float)
                self._last_marker_ns = obs.stamp_ns
                self._new_marker = True

    def _require_perception(self, obs: Observation, marker: bool, object_timeout_s: float | None = None) -> None:
        timeout = self.options.perception_timeout_s * 1e9
        object_timeout = (self.options.perception_timeout_s if object_timeout_s is None else object_timeout_s) * 1e9
        if obs.stamp_ns - self._last_object_ns > object_timeout:
            raise GraspAbort(f"perception lost the object {self.object.object_id} during {self.phase}")
        if marker and obs.stamp_ns - self._last_marker_ns > timeout:
            raise GraspAbort(f"perception lost the hand marker during {self.phase}")

    # ------------------------------------------------------------------ helpers
    def _elapsed(self, obs: Observation) -> float:
        return (obs.stamp_ns - self.phase_start_ns) * 1e-9

    def _enter(self, phase: str, obs: Observation) -> None:
        self.phase = phase
        self.phase_start_ns = obs.stamp_ns

    def _command(self, obs: Observation) -> JointCommand | None:
        if self._arm_target is None:
            return None
        names = self.robot.arm_joints + self.robot.hand_actuators
        position = np.concatenate([self._arm_target, self._hand_targets])
        return JointCommand(stamp_ns=obs.stamp_ns, source="executor", names=names, position=position)

    def _output(self, obs: Observation, progress: float) -> TickOutput:
        return TickOutput(command=self._command(obs), phase=self.phase, progress=float(min(max(progress, 0.0), 1.0)),
                          hand_error_m=float(self.hand_error_m) if np.isfinite(self.hand_error_m) else 0.0,
                          coupling_force=float(self.coupling_force))

    def _measured_hand(self, obs: Observation) -> np.ndarray:
        """The hand actuator positions as measured, clipped into the grasping ranges (rad)."""
        measured = dict(zip(obs.joints.names, obs.joints.position))
        return np.clip([measured.get(n, 0.0) for n in self.robot.hand_actuators],
                       [0.0] * 7 + [GRASP_PALM_RANGE[0]], [np.pi / 2] * 7 + [GRASP_PALM_RANGE[1]])

    def _solve_arm(self, q: np.ndarray, T_base_robot_hand: np.ndarray, what: str, follow: bool = False
                   ) -> np.ndarray:
        """Arm joints for a hand pose: a warm-started tracking step, then full IK if that misses
        by more than the reach tolerance.

        At plan time (``follow=False``) the full IK keeps the natural posture θ̃ of Eq 7.1 (with
        random restarts if needed) and the pose must be reached within the reach tolerance. While
        the hand follows a moving target tick by tick (``follow=True``: the move to the pre-grasp
        pose, the approach, the lift) the full IK, needed when the tracking step stalls at a joint
        limit, takes the arm's current joints as its posture reference and no restarts: the
        nearest solution, as a jump to another branch swings the arm while its position-controlled
        joints get there at different speeds (θ̃'s branch, 0.2–0.7 rad away for a 15 mm step: on
        a box's thumb-4-finger approach the hand left its path by 10 cm and the thumb shoved the
        box 5 cm); a miss up to ``track_tolerance_m`` is accepted then (the servo loop sees the
        rest). Aborts if the solution misses by more."""
        seed = q.copy()
        if self._arm_target is not None:
            seed[self.robot.arm.q_index] = self._arm_target
        arm, tolerance = self.robot.arm, self.options.reach_tolerance_m
        result = arm.track(seed, T_base_robot_hand)
        if follow and not result.reached(tolerance, 0.05):
            result = arm.solve(seed, T_base_robot_hand, posture=seed[arm.q_index], restarts=0, max_iterations=30)
        if not follow and not result.reached(tolerance, 0.05):
            result = arm.solve(seed, T_base_robot_hand, restarts=0, max_iterations=30)
        if not follow and not result.reached(tolerance, 0.05):
            result = arm.solve(seed, T_base_robot_hand, restarts=4)
        if not result.reached(self.options.track_tolerance_m if follow else tolerance, 0.05):
            raise GraspAbort(f"{what} is out of reach (IK misses it by {result.position_error_m * 1e3:.0f} mm, "
                             f"{math.degrees(result.orientation_error_rad):.0f}°)")
        return result.joints

    def grasp_hand_pose(self, T_base_human: np.ndarray) -> np.ndarray:
        """The robot hand pose for a human hand pose, moved by this grasp's ``hand_correction``."""
        return self.robot.embodiment.robot_hand_pose(T_base_human) @ self.hand_correction

    def _to_robot(self, points_human: np.ndarray) -> np.ndarray:
        C = self.hand_correction
        return (self.robot.embodiment.to_robot(points_human) - C[:3, 3]) @ C[:3, :3]

    def _place_hand(self, annotation) -> None:
        """Where the robot hand sits relative to the human hand's annotated pose
        (``hand_correction``, 4×4 in the robot hand frame), and the contacts of a pinch on the table.

        A disc is pinched across its rim (``placement.disc_pinch``), a sphere's power grasp holds it
        with thumb and fingers below the equator (``placement.sphere_power``): the hand pose and
        the contacts replace the annotated ones, the VSG takes the new contacts (finger-spring and
        stabilisation lengths follow them, the latter × r_R as in §8.5.2). A cylinder's wrap keeps
        its contacts and moves the hand, turned in its palm plane and raised, until its body
        clears the table (``placement.cylinder_wrap``). Other fingertip grasps keep their contacts
        and move the hand (``_fit_hand_offset``).
        """
        dims = self.reference.dimensions
        if self.reference.shape == "cylinder" and self.vsg.volar:
            T_object_robot = self.robot.embodiment.robot_hand_pose(annotation.hand_pose)
            wrap = cylinder_wrap(self.robot.embodiment, T_object_robot, dims["height"] * self.scale)
            self.hand_correction = np.linalg.inv(T_object_robot) @ wrap
            return
        if self.reference.shape == "disc":
            pinch = disc_pinch(self.robot.hand, self.robot.embodiment, dims["radius"] * self.scale,
                               dims["thickness"] * self.scale)
        elif self.reference.shape == "sphere" and self.vsg.volar:
            pinch = sphere_power(self.robot.hand, self.robot.embodiment, dims["radius"] * self.scale)
        else:
            centre = np.linalg.inv(self.robot.embodiment.robot_hand_pose(annotation.hand_pose))[:3, 3]
            self.hand_correction = _pose(np.eye(3), self._fit_hand_offset(self.vsg.contacts, centre))
            return
        T_object_human = annotation.hand_pose
        self.hand_correction = np.linalg.inv(self.robot.embodiment.robot_hand_pose(T_object_human)) @ pinch.T_object_hand
        to_hand = np.linalg.inv(T_object_human)
        moved = adapt_contacts(self.vsg, pinch.contacts @ to_hand[:3, :3].T + to_hand[:3, 3])
        self.vsg = moved.replace(stabilisation_lengths=self.robot.embodiment.hand_length_ratio
                                 * moved.stabilisation_lengths)

    def _fit_hand_offset(self, contacts_human: np.ndarray, centre_robot: np.ndarray) -> np.ndarray:
        """Where the robot hand should sit, relative to the human hand's annotated pose, so that
        its fingertips reach the contacts of a non-volar grasp (m, robot hand frame);
        ``centre_robot`` is the object's centre in the robot hand frame at the annotated pose.

        A fingertip grasp holds the object with the fingertips, whose reach differs between the
        human and the robot hand (ARMAR-IIIb's thumb is shorter and sits nearer the wrist), so the
        hand is moved along its finger axis and away from the palm to where the finger IK
        reproduces the involved contacts best (a grid search, finger IK inside), and sideways so
        that the line from the thumb to the involved fingers passes over the object's centre
        (``placement.grip_line_lateral``; the annotated pose centres the object on the human palm,
        which on this hand puts the thumb at the edge of a small box). Volar grasps keep the
        annotated placement: the object rests on the palm as annotated.
        """
        if self.vsg.volar:
            return np.zeros(3)
        involved = self.vsg.fingers_involved
        dy = float(centre_robot[1]) - grip_line_lateral(self.robot.hand, involved)
        best, best_cost = np.zeros(3), np.inf
        for dz in np.arange(-0.04, 0.091, 0.01):
            for dx in (0.0, 0.01, 0.02):
                offset = np.array([dx, dy, dz])
                targets = self.robot.embodiment.to_robot(contacts_human) - offset
                reached = self.robot.hand.fingertips(self.robot.hand.solve(targets, involved=involved))
                cost = float(np.sum(np.linalg.norm(reached - targets, axis=1)[involved] ** 2))
                if cost < best_cost:
                    best, best_cost = offset, cost
        return best

    def _hand_from_fingertips(self, fingertips_human: np.ndarray) -> np.ndarray:
        """Finger IK of the VSG fingertips; solved again once a target has moved by 0.5 mm."""
        solved = getattr(self, "_fingertips_solved", None)
        if solved is not None and np.abs(fingertips_human - solved).max() < 5e-4:
            return self._hand_targets
        self._fingertips_solved = fingertips_human.copy()
        targets = self.robot.hand.solve(self._to_robot(fingertips_human),
                                        involved=self.vsg.fingers_involved, palm_hint=self._palm_hint)
        self._palm_hint = targets[self.robot.hand_actuators[-1]]
        return np.array([targets[n] for n in self.robot.hand_actuators])

    # ------------------------------------------------------------------ phases
    def _plan(self, obs: Observation) -> TickOutput:
        """Adapt the primitive to the perceived object and find a reachable grasp (§7.5)."""
        if not self._settled():
            waited = (obs.stamp_ns - self.start_ns) * 1e-9
            if waited >= self.options.acquire_timeout_s:
                what = "a settled estimate of" if self._object_seen else "the object"
                raise GraspAbort(f"perception does not see {what} {self.object.object_id} "
                                 f"(waited {waited:.1f} s)")
            return self._output(obs, 0.0)  # no command yet: the robot stays as it is
        centre, size = self._object_centre, self._object_size
        options, embodiment = self.options, self.robot.embodiment
        self.scale = object_scale(size, self.reference)
        annotation = scaled_annotation(self.reference, self.grasp_type, self.scale)
        self.vsg = adapt_primitive_vsg(self.primitive.vsg, self.reference, self.grasp_type, self.scale,
                                       embodiment.hand_length_ratio)
        self._place_hand(annotation)
        q = self.robot.configuration(obs.joints)
        self._arm_target = np.clip(q[self.robot.arm.q_index], self.robot.arm.lower, self.robot.arm.upper)
        half = self.reference.bounding_half_extents * self.scale
        candidates = []
        for yaw in grasp_yaws(self.reference.shape, half):
            T_obj = object_pose_from_track(centre, yaw)
            T_human = T_obj @ annotation.hand_pose
            T_robot = self.grasp_hand_pose(T_human)
            result = self.robot.arm.solve(q, T_robot, restarts=0, max_iterations=40)
            miss = result.position_error_m + 0.05 * result.orientation_error_rad
            posture = 0.02 * float(np.linalg.norm(result.joints - self.robot.arm.posture))
            candidates.append((miss, miss + posture, yaw, T_obj, T_human, T_robot))
        closest = min(c[0] for c in candidates)
        if closest > PLAN_REACH_SCREEN_M:
            raise GraspAbort(f"the grasp pose is out of reach (IK misses it by at least "
                             f"{closest * 1e3:.0f} mm at every yaw)")
        candidates = sorted((c for c in candidates if c[0] <= PLAN_REACH_SCREEN_M), key=lambda c: c[1])
        last_error = ""
        for *_, yaw, T_obj, T_human, T_robot in candidates[:4]:
            try:
                back = T_robot.copy()
                back[:3, 3] += options.pregrasp_backoff_m * T_robot[:3, 0] + [0.0, 0.0, options.pregrasp_lift_m]
                self._solve_arm(q, back, "the pre-grasp pose")
                self._goal_joints = self._solve_arm(q, T_robot, "the grasp pose")
            except GraspAbort as exc:
                last_error = str(exc)
                continue
            self.object_pose, self.goal_human, self.goal_robot, self.pregrasp_robot = T_obj, T_human, T_robot, back
            self.yaw = yaw
            break
        else:
            raise GraspAbort(last_error or "no reachable grasp pose")
        start = self.robot.arm.hand_pose(q)
        clearance = max(self.pregrasp_robot[2, 3], start[2, 3]) + options.ready_clearance_m
        above_start, above_pregrasp = start.copy(), self.pregrasp_robot.copy()
        above_start[2, 3] = above_pregrasp[2, 3] = clearance
        above_start[:3, :3] = self.pregrasp_robot[:3, :3]
        self._waypoints = [start, above_start, above_pregrasp, self.pregrasp_robot]
        self._segment_s = options.ready_s / 3
        self._start_hand = self._measured_hand(obs)
        self.visual_offset = np.zeros(3)
        self.object_shift = np.zeros(3)
        self.servo_offset = np.zeros(3)
        self._wrist_force_before = self._wrist_force(obs, q)
        """The wrist force (base frame, N) while the plan is made, the arm at rest and the hand free
        of contact: the hand's own weight, the reference the hold's load is measured from (at the
        close the hand may press on the object; at the end of the move to the pre-grasp pose the
        arm still decelerates, 0.3–0.5 N of a small object's 0.5 N weight)."""
        self._enter("ready", obs)
        return self._ready(obs)

    def _settled(self) -> bool:
        """Whether the last ``settle_sightings`` sightings of the object agree (see ExecutorOptions)."""
        if len(self._sightings) < self.options.settle_sightings:
            return False
        sightings = np.array(self._sightings)
        return bool(np.linalg.norm(sightings - sightings.mean(axis=0), axis=1).max() <= self.options.settle_m)

    def _ready(self, obs: Observation) -> TickOutput:
        """Task-space move to the pre-grasp pose over the table: up from where the hand is, across
        above the pre-grasp pose, down onto it (min-jerk segments, slerped orientation, IK each tick)."""
        self._require_perception(obs, marker=False, object_timeout_s=self.options.ready_occlusion_s)
        elapsed = self._elapsed(obs)
        segments = len(self._waypoints) - 1
        k = min(int(elapsed / self._segment_s), segments - 1)
        u = _min_jerk((elapsed - k * self._segment_s) / self._segment_s)
        a, b = self._waypoints[k], self._waypoints[k + 1]
        rotation = Slerp([0.0, 1.0], Rotation.from_matrix([a[:3, :3], b[:3, :3]]))([u]).as_matrix()[0]
        target = _pose(rotation, a[:3, 3] + u * (b[:3, 3] - a[:3, 3]))
        q = self.robot.configuration(obs.joints)
        if self.options.servo:
            # the views are followed from the first marker sighting on and the correction blended in
            # on the way down onto the pre-grasp pose: applied at the waypoints above (the common
            # camera error can be 6 cm) it put them out of the arm's reach
            self._follow_views(q)
            if k == segments - 1:
                target[:3, 3] += u * self._correction()
        self._arm_target = self._solve_arm(q, target, "the move to the pre-grasp pose", follow=True)
        overall = elapsed / (segments * self._segment_s)
        self._hand_targets = max(0.0, 1 - 2 * overall) * self._start_hand
        if overall >= 1.0:
            self._begin_approach(obs)
        return self._output(obs, overall)

    def _begin_approach(self, obs: Observation) -> None:
        options, embodiment = self.options, self.robot.embodiment
        C = self.hand_correction
        start_human = self.pregrasp_robot @ np.linalg.inv(C) @ embodiment.T_robot_human
        position = _dmp_from(self.primitive.position_dmp, DMP, start_human[:3, 3], self.goal_human[:3, 3],
                             options.approach_s)
        orientation = _dmp_from(self.primitive.orientation_dmp, QuaternionDMP, _quat_wxyz(start_human[:3, :3]),
                                _quat_wxyz(self.goal_human[:3, :3]), options.approach_s)
        fingertips = embodiment.to_human(embodiment.fingertips_open @ C[:3, :3].T + C[:3, 3])
        self.integrator = GraspIntegrator(self.vsg, fingertips, duration=options.approach_s, hand=position,
                                          orientation=orientation, dt=options.dt,
                                          coupling_gain="default" if options.coupling else None)
        self._servo_started = False
        self.detail_servo = "converged"
        self._enter("approach", obs)

    def _hand_target_from_integrator(self) -> np.ndarray:
        T_human = _pose(_matrix(self.integrator.hand_orientation), self.integrator.hand_position)
        return self.grasp_hand_pose(T_human)

    def _approach(self, obs: Observation) -> TickOutput:
        options = self.options
        elapsed = self._elapsed(obs)
        servoing = options.servo and elapsed >= options.servo_from * options.approach_s
        if servoing and not self._servo_started:
            self._servo_started, self._servo_start_ns = True, obs.stamp_ns
            self.phase = "servo"
        self._require_perception(obs, marker=options.servo)
        q = self.robot.configuration(obs.joints)
        planned = self._hand_target_from_integrator()
        if options.servo:
            planned = self._servo_step(obs, q, planned, integrate=servoing)
        distance = self._hand_goal_distance(q)
        if options.coupling:
            self.integrator.set_hand_object_distance(distance)
            self.coupling_force = float(self.vsg.contact_constants[0] * distance)
        for _ in range(max(1, round(self._tick_s / options.dt))):
            fingertips = self.integrator.step()
        self._fingertip_targets = fingertips
        self._arm_target = self._solve_arm(q, planned, "the hand approach", follow=True)
        self._hand_targets = self._hand_from_fingertips(fingertips)
        if options.coupling:
            self._hand_targets = self._hold_back(self._hand_targets, distance)
        self._log(obs, planned, q)
        progress = elapsed / options.approach_s
        touched = [d for d, f in self._touch(obs).items() if f >= options.touch_threshold_n]
        timed_out = self._servo_started and (obs.stamp_ns - self._servo_start_ns) * 1e-9 >= options.servo_timeout_s
        if touched and (not options.servo or timed_out or self.hand_error_m <= options.touch_accept_m):
            self.detail_servo = f"touched ({', '.join(touched)}) during {self.phase}"
            self._finish_approach(obs, q)
        elif elapsed >= options.approach_s:
            if not options.servo:
                self._finish_approach(obs, q)
            elif self.servo.converged(*self._visual(q)) or timed_out:
                self._finish_approach(obs, q)
        return self._output(obs, progress)

    def _hand_goal_distance(self, q: np.ndarray) -> float:
        """d_g of Eq 7.10: the hand's distance from its grasp pose, as the robot knows it — the
        kinematic hand moved by the visual offset (servoing) or the kinematic hand alone (m)."""
        goal = self._visual_target()
        hand = self.robot.arm.hand_pose(q)[:3, 3] + self.visual_offset
        return float(np.linalg.norm(goal - hand))

    def _hold_back(self, targets: np.ndarray, distance: float) -> np.ndarray:
        """The joint-level side of the distance coupling for ARMAR-IIIb's hand: no digit flexes
        beyond (1 − d_g / d_0) of its range while the hand is d_g from its grasp pose.

        Eq 7.10 holds the VSG fingertips back; on this hand that alone is not enough, because its
        thumb, mounted on the proximal palm, sweeps through the space in front of the palm while
        it flexes, where the object arrives: the cap keeps it (and the fingers) open until the hand
        is within ``hold_back_distance_m`` of the grasp pose.
        """
        cap = (np.pi / 2) * (1.0 - min(max(distance / self.options.hold_back_distance_m, 0.0), 1.0))
        return np.minimum(targets, cap)

    _servo = _approach  # the servo phase is the last part of the approach, ticked the same way

    def _visual_target(self) -> np.ndarray:
        """The grasp position of the hand frame from the perceived object (base frame, m)."""
        T_obj = object_pose_from_track(self._object_centre, self.yaw)
        annotation = scaled_annotation(self.reference, self.grasp_type, self.scale)
        return self.grasp_hand_pose(T_obj @ annotation.hand_pose)[:3, 3]

    def _visual(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(target, hand) as the cameras see them: the grasp pose from the perceived object, the
        hand frame from the perceived marker (base frame, m)."""
        R_hand = self.robot.arm.hand_pose(q)[:3, :3]
        hand = hand_from_marker(self._marker, R_hand, self.robot.embodiment.marker_in_hand)
        return self._visual_target(), hand

    def _follow_views(self, q: np.ndarray) -> None:
        """Keep the plan in the cameras' frame, where object and hand are seen alike.

        The plan (pre-grasp pose, approach, grasp pose) was made from the object as perceived; the
        head's calibration error and the arm's encoder offsets put the perceived object and the
        kinematic hand in different frames. Each new marker sighting updates the offset of the
        visual from the kinematic hand (``visual_offset``), each new sighting of the object its
        shift since the plan (``object_shift``: the perceived object moves as the head turns), both
        low-passed with the servo gain, so that the kinematic target ``planned + object_shift −
        visual_offset`` puts the hand, as the cameras see it, where the plan wants it relative to
        the object as the cameras see it (the common error cancels in the difference, §7.5.1).
        """
        gain = self.servo.gain
        if self._new_marker:
            self._new_marker = False
            R_hand = self.robot.arm.hand_pose(q)
            hand_visual = hand_from_marker(self._marker, R_hand[:3, :3], self.robot.embodiment.marker_in_hand)
            self.visual_offset += gain * (hand_visual - R_hand[:3, 3] - self.visual_offset)
        if self._new_object:
            self._new_object = False
            self.object_shift += gain * (self._visual_target() - self.goal_robot[:3, 3] - self.object_shift)

    def _servo_step(self, obs: Observation, q: np.ndarray, planned: np.ndarray, integrate: bool) -> np.ndarray:
        """Correct the hand target by what the cameras see (PBVS after Vahrenkamp et al. 2008).

        The plan follows the views (:meth:`_follow_views`) from the move to the pre-grasp pose on,
        so the hand does not arrive beside the object. In the servo phase (the last part of the
        approach) the remaining visual error e = target − hand is integrated as well
        (``servo_offset`` += clip(λ e) on each new marker sighting), which absorbs the arm's own
        steady tracking error.
        """
        target_visual, hand_visual = self._visual(q)
        error = self.servo.error(target_visual, hand_visual)
        self.hand_error_m = float(np.linalg.norm(error))
        if integrate and self._new_marker:
            offset = self.servo.command(target_visual, hand_visual, self.servo_offset)
            norm = float(np.linalg.norm(offset))
            bound = self.options.servo_max_offset_m
            self.servo_offset = offset if norm <= bound else offset * (bound / norm)
        self._follow_views(q)
        corrected = planned.copy()
        corrected[:3, 3] += self._correction()
        return corrected

    def _correction(self) -> np.ndarray:
        """The visual correction of the kinematic hand target (m)."""
        return self.object_shift + self.servo_offset - self.visual_offset

    def _log(self, obs: Observation, planned: np.ndarray, q: np.ndarray) -> None:
        self.log["t"].append(obs.stamp_ns * 1e-9)
        self.log["phase"].append(self.phase)
        self.log["planned"].append(planned[:3, 3].copy())
        self.log["executed"].append(self.robot.arm.hand_pose(q)[:3, 3].copy())
        self.log["servo_error"].append(self.hand_error_m)
        self.log["coupling_force"].append(self.coupling_force)
        tips = self._to_robot(self._fingertip_targets)
        self.log["fingertips"].append(tips @ planned[:3, :3].T + planned[:3, 3])

    def _finish_approach(self, obs: Observation, q: np.ndarray) -> None:
        if self.options.servo and self.detail_servo == "converged" and not self.servo.converged(*self._visual(q)):
            self.detail_servo = "timeout"
        self._close_base = self._hand_targets.copy()
        self._close_extra = np.zeros_like(self._hand_targets)
        self._touched_at: dict[int, float] = {}
        self._enter("close", obs)

    def _wrist_force(self, obs: Observation, q: np.ndarray) -> np.ndarray | None:
        """The wrist F/T force in the base frame (N): the sensor's reading, in the hand frame's
        orientation (``robot_sim.model.FT_SENSORS``), turned by the kinematic hand orientation."""
        if obs.wrench is None:
            return None
        return self.robot.arm.hand_pose(q)[:3, :3] @ np.asarray(obs.wrench.force, float)

    def _touch(self, obs: Observation) -> dict[str, float]:
        if obs.tactile is None:
            return {}
        forces = dict(zip(obs.tactile.sensors, np.asarray(obs.tactile.force, float)))
        return {d: float(forces.get(f"{self.robot.side}_{d}_touch", 0.0)) for d in TOUCH_DIGITS}

    def _closing_units(self) -> list[tuple[tuple[str, ...], list[int]]]:
        """(touch sensors, actuator indices) of each involved unit the close phase flexes: thumb,
        index, middle, and ring + pinkie (one actuator)."""
        names, code = self.robot.hand_actuators, "R" if self.robot.side == "right" else "L"
        involved = self.vsg.fingers_involved
        units = [(("thumb",), [f"Thumb_{code}_J0", f"Thumb_{code}_J1"], involved[0]),
                 (("index",), [f"Index_{code}_J0", f"Index_{code}_J1"], involved[1]),
                 (("middle",), [f"Middle_{code}_J0", f"Middle_{code}_J1"], involved[2]),
                 (("ring", "pinkie"), [f"Ring_Pinkie_{code}"], involved[3] or involved[4])]
        return [(sensors, [names.index(a) for a in actuators]) for sensors, actuators, used in units if used]

    def _close(self, obs: Observation) -> TickOutput:
        """Enclose: flex each involved unit until its tactile sensor reports contact, then squeeze
        it by ``squeeze_rad`` more (or stop at the close timeout)."""
        options = self.options
        elapsed = self._elapsed(obs)
        touch = self._touch(obs)
        rate = options.close_rate_rad_s
        for k, (sensors, actuators) in enumerate(self._closing_units()):
            if k not in self._touched_at and max(touch.get(s, 0.0) for s in sensors) >= options.touch_threshold_n:
                self._touched_at[k] = elapsed
            if k in self._touched_at:
                squeeze = min(options.squeeze_rad, rate * (elapsed - self._touched_at[k]))
                desired = self._close_base[actuators] + self._close_extra[actuators] + squeeze
            else:
                self._close_extra[actuators] += rate * self._tick_s
                desired = self._close_base[actuators] + self._close_extra[actuators]
            self._hand_targets[actuators] = flex_within_limits(desired, np.pi / 2)
        units = len(self._closing_units())
        squeezed = len(self._touched_at) == units and elapsed - max(self._touched_at.values()) >= options.squeeze_rad / rate
        if squeezed or elapsed >= options.close_timeout_s:
            # the lift starts where the arm was told to hold the hand while it closed: an approach a
            # touch ended short of the grasp pose (by up to ``touch_accept_m``) has its hand there,
            # and a lift from the grasp pose shoved the closed hand that far through the object
            # at the lift's first tick (all contacts lost, the small cylinder's wrap then slipping
            # out during the hold)
            q = self.robot.configuration(obs.joints)
            q[self.robot.arm.q_index] = self._arm_target
            self._lift_from = self.robot.arm.hand_pose(q)
            self._enter("lift", obs)
        return self._output(obs, elapsed / options.close_timeout_s)

    def _lift(self, obs: Observation) -> TickOutput:
        options = self.options
        u = _min_jerk(self._elapsed(obs) / options.lift_s)
        target = self._lift_from.copy()
        target[2, 3] += u * options.lift_m
        q = self.robot.configuration(obs.joints)
        self._arm_target = self._solve_arm(q, target, "the lift", follow=True)
        if u >= 1.0:
            self._held_touch: list[dict[str, float]] = []
            self._enter("hold", obs)
        return self._output(obs, u)

    def _hold(self, obs: Observation) -> TickOutput:
        options = self.options
        elapsed = self._elapsed(obs)
        if elapsed >= options.hold_s - options.judge_window_s:
            self._held_touch.append(self._touch(obs))
        if elapsed < options.hold_s:
            return self._output(obs, elapsed / options.hold_s)
        unsensed = np.zeros(3)
        before = unsensed if self._wrist_force_before is None else self._wrist_force_before
        holding = self._wrist_force(obs, self.robot.configuration(obs.joints))
        holding = unsensed if holding is None else holding
        touch = {d: float(np.median([t.get(d, 0.0) for t in self._held_touch])) for d in TOUCH_DIGITS}
        judgement = judge_grasp(touch, self.vsg.fingers_involved, self.vsg.volar, before, holding,
                                self.object.mass, options.touch_threshold_n)
        self.success = judgement.success
        out = self._output(obs, 1.0)
        out.done, out.success, out.reason = True, judgement.success, judgement.reason
        out.detail = {"touching": list(judgement.touching), "load_n": judgement.load_n, "scale": self.scale,
                      "yaw": float(self.yaw), "servo": self.detail_servo}
        self.phase = "done"
        return out

    def _done(self, obs: Observation) -> TickOutput:
        out = self._output(obs, 1.0)
        out.done = True
        out.success = self.success
        return out

    # ------------------------------------------------------------------ abort
    def _begin_abort(self, obs: Observation, reason: str) -> TickOutput:
        self.abort_reason = reason
        self.aborted_in = self.phase
        q = self.robot.configuration(obs.joints)
        if self._arm_target is None:
            self._arm_target = np.clip(q[self.robot.arm.q_index], self.robot.arm.lower, self.robot.arm.upper)
        self._retreat_from = self.robot.arm.hand_pose(q)
        self._retreat_joints = self._arm_target.copy()
        self._hand_targets = np.zeros(len(self.robot.hand_actuators))
        self._enter("abort", obs)
        return self._abort(obs)

    def _abort(self, obs: Observation) -> TickOutput:
        """Stop, open the hand, back off along the palm normal and up, then report."""
        u = _min_jerk(self._elapsed(obs) / self.options.retreat_s)
        back = self._retreat_from.copy()
        back[:3, 3] += u * (0.08 * back[:3, 0] + np.array([0.0, 0.0, 0.05]))
        q = self.robot.configuration(obs.joints)
        result = self.robot.arm.solve(q, back, restarts=0, max_iterations=30)
        if result.reached(0.01, 0.1):
            self._arm_target = result.joints
        out = self._output(obs, u)
        if u >= 1.0:
            out.done, out.success, out.reason = True, False, self.abort_reason
            out.phase = self.aborted_in
            if self.yaw is not None:  # planned: which grasp was tried (a yaw may hide the wrist marker)
                out.detail = {"scale": self.scale, "yaw": float(self.yaw)}
        return out
