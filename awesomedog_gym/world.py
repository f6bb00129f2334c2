"""World builder: a :class:`Track` plus the robot, compiled into one ``MjModel``.

The floor is a plane at z = 0; steps and stair tiers are boxes standing on it
(turned by their ``yaw`` about z); each ramp is a box tilted about its local x axis
(then turned by its ``yaw``) whose top face is the ramp plane; cones are truncated-cone meshes (convex, so cheap to
collide and exact to ray-cast). World frame: x east, y north, z up, metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources

import mujoco
import numpy as np

from awesomedog_gym.track import Track

ROBOT_XML = "robot.xml"
GROUP_WORLD = 0
GROUP_ROBOT = 1
GROUP_CONES = 2
CONE_SIDES = 16
RAMP_THICKNESS = 0.04  # half-thickness of a ramp box, m


@dataclass(frozen=True)
class WorldIds:
    """Ids the env needs to read the compiled world quickly."""

    trunk_body: int
    robot_geoms: np.ndarray  # geom ids of the robot
    cone_geoms: np.ndarray  # geom id of cone i at position i
    cone_bodies: np.ndarray  # body id of cone i (world body 0 when static)
    floor_geom: int
    camera: int


def robot_spec() -> mujoco.MjSpec:
    """The robot alone, from the packaged MJCF."""
    ref = resources.files("awesomedog_gym") / "assets" / ROBOT_XML
    if not ref.is_file():
        raise FileNotFoundError(f"robot model {ref} is missing from the package installation")
    return mujoco.MjSpec.from_string(ref.read_text(encoding="utf-8"))


def _cone_vertices(base_radius: float, top_radius: float, height: float, sides: int = CONE_SIDES) -> np.ndarray:
    angles = np.linspace(0.0, 2 * math.pi, sides, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    bottom = np.column_stack([ring * base_radius, np.zeros(sides)])
    top = np.column_stack([ring * top_radius, np.full(sides, height)])
    return np.vstack([bottom, top])


def _yaw_quat(yaw: float) -> list[float]:
    """(w, x, y, z) of a turn by ``yaw`` rad about +z."""
    return [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]


def build_spec(track: Track, dynamic_cones: bool = False, timestep: float | None = None) -> mujoco.MjSpec:
    """The MjSpec of track + robot (edit it further before compiling if you like)."""
    spec = robot_spec()
    if timestep is not None:
        if not 0.0005 <= timestep <= 0.01:
            raise ValueError(f"timestep must be within [0.0005, 0.01] s, got {timestep}")
        spec.option.timestep = timestep
    spec.modelname = f"awesomedog_{track.name}"
    spec.visual.global_.offwidth = 1920  # offscreen framebuffer: renders up to 1920x1080
    spec.visual.global_.offheight = 1080
    spec.stat.center = [3.0, 4.5, 0.0]
    spec.stat.extent = 6.0

    spec.add_texture(
        name="grid",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        rgb1=[0.32, 0.36, 0.40],
        rgb2=[0.26, 0.30, 0.34],
        width=300,
        height=300,
    )
    spec.add_material(name="floor", textures=["", "grid"], texrepeat=[2, 2], texuniform=True)
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.55, 0.7, 0.9],
        rgb2=[0.1, 0.12, 0.18],
        width=256,
        height=256,
    )
    world = spec.worldbody
    light = world.add_light(pos=[3.0, 4.0, 8.0], dir=[0.0, 0.0, -1.0], castshadow=False)
    light.diffuse = [0.8, 0.8, 0.8]

    b = track.bounds
    floor = world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[(b.x_max - b.x_min) / 2 + 1, (b.y_max - b.y_min) / 2 + 1, 0.05],
        pos=[(b.x_min + b.x_max) / 2, (b.y_min + b.y_max) / 2, 0.0],
        material="floor",
        group=GROUP_WORLD,
    )
    floor.friction = [1.0, 0.02, 0.01]

    for box in track.boxes:
        cx, cy = box.center
        world.add_geom(
            name=box.name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            group=GROUP_WORLD,
            size=[(box.x_max - box.x_min) / 2, (box.y_max - box.y_min) / 2, box.height / 2],
            pos=[cx, cy, box.height / 2],
            quat=_yaw_quat(box.yaw),
            rgba=[0.55, 0.50, 0.42, 1.0],
            friction=[1.0, 0.02, 0.01],
        )
    for ramp in track.ramps:
        angle = ramp.angle
        run = abs(ramp.y_end - ramp.y_start)
        half_len = run / math.cos(angle) / 2
        cx, cy = ramp.center
        top_centre = np.array([cx, cy, (ramp.height_start + ramp.height_end) / 2])
        c, s = math.cos(ramp.yaw), math.sin(ramp.yaw)
        normal = np.array([s * math.sin(angle), -c * math.sin(angle), math.cos(angle)])  # yaw-turned (0, -sin, cos)
        centre = top_centre - RAMP_THICKNESS * normal
        tilt = [math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0]
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, np.asarray(_yaw_quat(ramp.yaw)), np.asarray(tilt))  # yaw after tilt
        world.add_geom(
            name=ramp.name,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            group=GROUP_WORLD,
            size=[(ramp.x_max - ramp.x_min) / 2, half_len, RAMP_THICKNESS],
            pos=centre.tolist(),
            quat=quat.tolist() if ramp.yaw != 0.0 else tilt,
            rgba=[0.50, 0.55, 0.45, 1.0],
            friction=[1.0, 0.02, 0.01],
        )

    shape = track.cone_shape
    mesh = spec.add_mesh(name="cone")
    mesh.uservert = _cone_vertices(shape.base_diameter / 2, shape.top_diameter / 2, shape.height).reshape(-1).tolist()
    for i, (x, y, z) in enumerate(track.cones):
        name = f"cone{i:03d}"
        geom_kwargs = dict(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname="cone",
            group=GROUP_CONES,
            rgba=[1.0, 0.45, 0.0, 1.0],
            friction=[0.6, 0.02, 0.01],
        )
        if dynamic_cones:
            body = world.add_body(name=name, pos=[x, y, z])
            body.add_freejoint()
            body.add_geom(mass=shape.mass, **geom_kwargs)
        else:
            world.add_geom(pos=[x, y, z], **geom_kwargs)
    return spec


def build_world(track: Track, dynamic_cones: bool = False, timestep: float | None = None) -> tuple[mujoco.MjModel, WorldIds]:
    """Compile track + robot into an ``MjModel`` and return it with the ids the env needs."""
    model = build_spec(track, dynamic_cones, timestep).compile()
    return model, world_ids(model, len(track.cones))


def world_ids(model: mujoco.MjModel, n_cones: int) -> WorldIds:
    name2id = lambda kind, name: mujoco.mj_name2id(model, kind, name)  # noqa: E731
    trunk = name2id(mujoco.mjtObj.mjOBJ_BODY, "trunk")
    robot_bodies = {trunk} | {b for b in range(model.nbody) if model.body_rootid[b] == trunk}
    robot_geoms = np.array([g for g in range(model.ngeom) if model.geom_bodyid[g] in robot_bodies], dtype=np.int32)
    cone_geoms = np.array([name2id(mujoco.mjtObj.mjOBJ_GEOM, f"cone{i:03d}") for i in range(n_cones)], dtype=np.int32)
    return WorldIds(
        trunk_body=trunk,
        robot_geoms=robot_geoms,
        cone_geoms=cone_geoms,
        cone_bodies=model.geom_bodyid[cone_geoms].astype(np.int32),
        floor_geom=name2id(mujoco.mjtObj.mjOBJ_GEOM, "floor"),
        camera=name2id(mujoco.mjtObj.mjOBJ_CAMERA, "depth_camera"),
    )
