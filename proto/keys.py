"""Key expressions of the wire contract (DESIGN §4), with the robot name as a parameter.

Several robots share one router by name: every robot-specific key starts with
``gc/{robot}/``. The library is shared by all robots (``gc/library/events``).
"""

from __future__ import annotations

import re

from proto.messages import CAMERA_KINDS, EYES, SIDES

DEFAULT_ROBOT = "armar3b"
SERVICES = ("robot_sim", "perception", "learner", "library", "executor")
"""The services of the stack, in start order."""

SIM_QUERIES = ("reset", "spawn", "demonstrate", "inject_errors", "state")
PERCEPTION_TRACKS = ("hand", "fingertips", "objects", "marker")

_NAME = re.compile(r"^[a-z0-9][a-z0-9_\-]{0,62}$")


def _name(value: str, what: str = "robot") -> str:
    if not _NAME.match(value):
        raise ValueError(f"{what} name {value!r} must be 1–63 lower-case letters, digits, '_' or '-'")
    return value


def _one_of(value: str, allowed: tuple[str, ...], what: str) -> str:
    if value not in allowed:
        raise ValueError(f"{what} must be one of {list(allowed)}, got {value!r}")
    return value


def robot_prefix(robot: str = DEFAULT_ROBOT) -> str:
    return f"gc/{_name(robot)}"


def clock(robot: str = DEFAULT_ROBOT) -> str:
    return f"{robot_prefix(robot)}/clock"


def camera(eye: str, kind: str, robot: str = DEFAULT_ROBOT) -> str:
    return f"{robot_prefix(robot)}/camera/{_one_of(eye, EYES, 'eye')}/{_one_of(kind, CAMERA_KINDS, 'camera kind')}"


def cameras(robot: str = DEFAULT_ROBOT) -> str:
    """All four cameras."""
    return f"{robot_prefix(robot)}/camera/*/*"


def joints_state(robot: str = DEFAULT_ROBOT) -> str:
    return f"{robot_prefix(robot)}/joints/state"


def joints_command(robot: str = DEFAULT_ROBOT) -> str:
    return f"{robot_prefix(robot)}/joints/command"


def ft(side: str, robot: str = DEFAULT_ROBOT) -> str:
    return f"{robot_prefix(robot)}/ft/{_one_of(side, SIDES, 'side')}"


def tactile(side: str, robot: str = DEFAULT_ROBOT) -> str:
    return f"{robot_prefix(robot)}/tactile/{_one_of(side, SIDES, 'side')}"


def imu(robot: str = DEFAULT_ROBOT) -> str:
    return f"{robot_prefix(robot)}/imu"


def sim(query: str, robot: str = DEFAULT_ROBOT) -> str:
    """A robot_sim queryable: reset, spawn, demonstrate, inject_errors, state."""
    return f"{robot_prefix(robot)}/sim/{_one_of(query, SIM_QUERIES, 'sim query')}"


def gt(what: str = "**", robot: str = DEFAULT_ROBOT) -> str:
    """Ground truth (benchmarks and tests only): e.g. ``demonstrator``, ``objects``, ``hand/right``."""
    return f"{robot_prefix(robot)}/gt/{what}"


def perception(track: str, robot: str = DEFAULT_ROBOT) -> str:
    return f"{robot_prefix(robot)}/perception/{_one_of(track, PERCEPTION_TRACKS, 'perception track')}"


def step_ack(service: str, robot: str = DEFAULT_ROBOT) -> str:
    """Lockstep acknowledgement of a camera set by ``service``."""
    return f"{robot_prefix(robot)}/sync/{_name(service, 'service')}"


def step_acks(robot: str = DEFAULT_ROBOT) -> str:
    return f"{robot_prefix(robot)}/sync/*"


def learner_events(robot: str = DEFAULT_ROBOT) -> str:
    return f"{robot_prefix(robot)}/learner/events"


def library_events() -> str:
    return "gc/library/events"


def executor_grasp(robot: str = DEFAULT_ROBOT) -> str:
    return f"{robot_prefix(robot)}/executor/grasp"


def executor_cancel(robot: str = DEFAULT_ROBOT) -> str:
    return f"{robot_prefix(robot)}/executor/cancel"


def executor_status(robot: str = DEFAULT_ROBOT) -> str:
    return f"{robot_prefix(robot)}/executor/status"


def alive(service: str, robot: str = DEFAULT_ROBOT) -> str:
    """Liveliness token of a service."""
    return f"{robot_prefix(robot)}/alive/{_name(service, 'service')}"


def alive_all(robot: str = DEFAULT_ROBOT) -> str:
    return f"{robot_prefix(robot)}/alive/*"


def status(service: str, robot: str = DEFAULT_ROBOT) -> str:
    """Health counters (ServiceStatus) of a service."""
    return f"{robot_prefix(robot)}/status/{_name(service, 'service')}"
