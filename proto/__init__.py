"""Wire contract of graspcycle (DESIGN §4): message types, msgpack codec, key expressions, zenoh helpers.

Each message type is a dataclass with ``encode()`` and ``decode()``; decoding validates
everything and raises :class:`DecodeError`. Key expressions are in :mod:`proto.keys`,
zenoh helpers in :mod:`proto.bus`.
"""

from proto.errors import DecodeError
from proto.message import Message, decode_any, message_types
from proto.messages import (
    Clock,
    CameraFrame,
    JointState,
    JointCommand,
    Wrench,
    Tactile,
    Imu,
    HandTrack,
    FingertipTrack,
    ObjectTrack,
    MarkerTrack,
    StepAck,
    LearnerEvent,
    LibraryEvent,
    GraspRequest,
    GraspCancel,
    GraspResult,
    ExecutorStatus,
    ServiceStatus,
    SimReset,
    SimSpawn,
    SimDemonstrate,
    SimInjectErrors,
    SimReply,
    GtDemonstrator,
    GtObjects,
    GtRobotHand,
    GtImagePoints,
)

__all__ = [
    "DecodeError",
    "Message",
    "decode_any",
    "message_types",
    'Clock', 'CameraFrame', 'JointState', 'JointCommand', 'Wrench', 'Tactile', 'Imu', 'HandTrack', 'FingertipTrack', 'ObjectTrack', 'MarkerTrack', 'StepAck', 'LearnerEvent', 'LibraryEvent', 'GraspRequest', 'GraspCancel', 'GraspResult', 'ExecutorStatus', 'ServiceStatus', 'SimReset', 'SimSpawn', 'SimDemonstrate', 'SimInjectErrors', 'SimReply', 'GtDemonstrator', 'GtObjects', 'GtRobotHand', 'GtImagePoints',
]
