"""The scene around the robot (issue item 5): light, a table in reach of the right hand, objects, floor.

World frame = the robot base frame at platform zero (reference §0: x right, y forward, z up,
origin on the floor under the platform centre). The table stands in front of the robot, its top
at :data:`TABLE_TOP_Z`; an object centre 6 cm above the default place (:data:`OBJECT_PLACE`) is
about 0.63 m from the right shoulder (reach to the TCP 0.72 m; a test checks the right TCP gets
there). The demonstrator stands on the far side of the table, facing the robot.

Every catalog object is a free body, built once; an object not in the scene is *parked* in the
air behind the robot, gravity compensated and out of every camera's view, so spawning, moving and
removing never recompile the model.
"""

from __future__ import annotations

import mujoco
import numpy as np

from grasp.objects import TABLE_RGB, ObjectModel

TABLE_TOP_Z = 0.90
TABLE_CENTER_XY = (0.15, 0.73)
TABLE_HALF_XY = (0.45, 0.30)
TABLE_THICKNESS = 0.04
TABLE_RGBA = (*TABLE_RGB, 1.0)
FLOOR_RGBA = (0.42, 0.42, 0.40, 1.0)
OBJECT_PLACE = np.array([0.20, 0.60, TABLE_TOP_Z])
"""Default object position on the table top (the object's bottom rests here)."""
GAZE_HOME = OBJECT_PLACE + np.array([0.0, 0.0, 0.06])
"""Where the robot looks at start: just above the default object place."""
OBJECT_BODY_PREFIX = "object_"
PARK_Y = -2.5
PARK_SPACING = 0.4
PARK_Z = 0.6
DEMONSTRATOR_START = np.array([0.10, 1.20, 1.05])
"""Where the demonstrator's hand starts and returns to: across the table, above its far edge."""
ROBOT_EYES = np.array([0.035, 0.295, 1.526])
"""Midpoint of the robot's foveal cameras with the head at its home gaze (looking at GAZE_HOME)."""
OBJECT_FRICTION = (1.0, 0.01, 0.0005)


def demonstrator_start_pose() -> np.ndarray:
    """The demonstrator's hand frame at rest across the table: palm towards the robot's eyes,
    fingers up (the open hand of the tracker's initialisation, thesis §8.2, shows the robot its palm).

    Hand frame (grasp.humanhand): x palm normal (towards :data:`ROBOT_EYES`), z distal (up, made
    orthogonal to x), y = z × x towards the thumb (+x world for a right hand facing the robot).
    """
    palm = ROBOT_EYES - DEMONSTRATOR_START
    palm /= np.linalg.norm(palm)
    distal = np.array([0.0, 0.0, 1.0]) - palm[2] * palm
    distal /= np.linalg.norm(distal)
    pose = np.eye(4)
    pose[:3, :3] = np.column_stack([palm, np.cross(distal, palm), distal])
    pose[:3, 3] = DEMONSTRATOR_START
    return pose


def add_floor_last(spec: mujoco.MjSpec) -> None:
    """Replace any floor plane of the robot file by one in a body added after everything else.

    MuJoCo draws opaque geoms in model order; drawing the floor last lets the software
    rasteriser's early depth test skip the floor wherever the table, robot or hand hide it
    (about 8 % of the render time of a wide view).
    """
    for geom in list(spec.geoms):
        if geom.type == mujoco.mjtGeom.mjGEOM_PLANE:
            spec.delete(geom)
    floor = spec.worldbody.add_body(name="floor")
    floor.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[6, 6, 0.5], rgba=FLOOR_RGBA)


def add_environment(spec: mujoco.MjSpec) -> None:
    """A light without shadows and the table (the floor comes last, :func:`add_floor_last`)."""
    world = spec.worldbody
    spec.visual.headlight.ambient = [0.15, 0.15, 0.15]
    spec.visual.headlight.diffuse = [0.25, 0.25, 0.25]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    world.add_light(name="ceiling", pos=[0.2, 0.6, 3.0], dir=[0.1, 0.3, -1],
                    type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL, castshadow=False, diffuse=[0.55, 0.55, 0.55], ambient=[0.2, 0.2, 0.2], specular=[0.05, 0.05, 0.05])
    table = world.add_body(name="table", pos=[*TABLE_CENTER_XY, 0.0])
    table.add_geom(
        name="table_top", type=mujoco.mjtGeom.mjGEOM_BOX, rgba=TABLE_RGBA,
        size=[*TABLE_HALF_XY, TABLE_THICKNESS / 2], pos=[0, 0, TABLE_TOP_Z - TABLE_THICKNESS / 2],
    )
    leg_half = (TABLE_TOP_Z - TABLE_THICKNESS) / 2
    for i, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        table.add_geom(
            name=f"table_leg{i}", type=mujoco.mjtGeom.mjGEOM_BOX, rgba=TABLE_RGBA, size=[0.02, 0.02, leg_half],
            pos=[sx * (TABLE_HALF_XY[0] - 0.03), sy * (TABLE_HALF_XY[1] - 0.03), leg_half],
        )


def park_position(index: int) -> np.ndarray:
    """Where parked object ``index`` floats (gravity compensated, touching nothing): a row behind the robot.

    Parked objects make no contacts, so they cost the solver nothing.
    """
    return np.array([-2.0 + PARK_SPACING * index, PARK_Y, PARK_Z])


def add_object(spec: mujoco.MjSpec, index: int, obj: ObjectModel) -> None:
    """One catalog object as a free body with its shape, colour and mass, parked."""
    body = spec.worldbody.add_body(name=OBJECT_BODY_PREFIX + obj.object_id, pos=park_position(index), gravcomp=1.0)
    body.add_freejoint(name=OBJECT_BODY_PREFIX + obj.object_id)
    geom = body.add_geom(name=OBJECT_BODY_PREFIX + obj.object_id, rgba=(*obj.rgb, 1.0), mass=obj.mass,
                         friction=OBJECT_FRICTION, condim=4)
    d = obj.dimensions
    if obj.shape == "box":
        geom.type = mujoco.mjtGeom.mjGEOM_BOX
        geom.size = np.asarray(d["half_extents"], float)
    elif obj.shape == "sphere":
        geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
        geom.size = [d["radius"], 0, 0]
    elif obj.shape in ("cylinder", "disc"):
        geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
        geom.size = [d["radius"], 0.5 * d["height" if obj.shape == "cylinder" else "thickness"], 0]
    else:
        raise ValueError(f"unknown object shape {obj.shape!r}")
