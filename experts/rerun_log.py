"""A time-scrubbable Rerun recording of a lap: what the expert saw and decided, as rviz showed the original stack.

:class:`RerunLapLogger` logs, on the ``sim`` timeline (sim time, s; ``step`` counts control steps):

- ``world/track/*`` (static, each toggleable): the true cones (cylinders), blocks (boxes), ramps
  (meshes), the finish line and the route; ``world/track/cones_hit``: the cones hit so far;
- ``world/dog`` (the true trunk pose, every step; ``world/follow``: its x, y, the 3D view's origin) with ``world/dog/body`` (trunk and head boxes of the
  MJCF) and ``world/dog/camera`` (the depth camera's frustum); ``world/feet``; ``world/trajectory``
  (true, at the mapping rate); ``world/pose_estimate`` (the pose the expert was given: with odometry
  drift it leaves the dog);
- at the mapping rate (the expert's ``perception.map_every``): ``world/cloud`` (the world point cloud the mapper
  inserted, coloured by height) and ``camera/depth`` (the depth image it came from);
- at the replanning rate (``planning.planner.plan_every``): ``world/voxels`` (occupied voxels), ``world/plan`` (the
  planned path; no strip when no path was found), ``world/goal`` (the route carrot), and map 1, map 2
  and the costmap as PNG images on the ground (``world/maps/<name>/image``, placed by a pinhole camera
  ``world/maps/<name>`` looking straight down from ``MAP_CAMERA_HEIGHT``, which also roots the 2D map
  views: the world's plan, dog and cones are drawn over them, projected);
- every step: ``world/target`` (the waypoint the controller steers to), ``world/detection`` (the seed's
  detection window on the path, points red where map 2 is occupied, labelled with the verdict),
  ``expert/state`` and ``expert/mode`` (state changes, for the state timeline, and as scalars under
  ``expert/state_id``, ``expert/mode_id``), ``expert/obstacle_ahead``, ``command/*`` (speed m/s,
  turn rad/s, amplitude), ``lap/cones_hit`` and ``lap/progress`` (m); ``expert/log``: a text line at
  each state or mode change and each no-path replan.

A policy that is not the expert gets the env side only (track, dog, trajectory, lap scalars, and its
action as the command on Parkour-v0). :func:`blueprint` is the default layout sent with the recording.
Costs nothing when off: nothing here runs unless a recording is opened (the expert calls it through
``ExpertPolicy.on_predict``, None by default) and ``rerun`` is imported only then.
World frame: x east, y north, z up, metres.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np

from awesomedog_gym.errors import UsageError
from awesomedog_gym.experts.occupancy_grid import OCCUPIED

#: The one line that says how to get Rerun.
RERUN_INSTALL_HINT = 'pip install "awesomedog-gym[viz]"'
#: The sim-time timeline (s) and the control-step timeline.
TIMELINE = "sim"
STEP_TIMELINE = "step"
APPLICATION_ID = "awesomedog_lap"

#: Heights (m) at which the map images lie in the 3D scene: just above the floor, one above the other
#: so that they never z-fight when shown together.
MAP_Z = {"map1": 0.004, "map2": 0.008, "costmap": 0.012}
#: Height (m) above its image of the top-down pinhole camera that places a map image in the world:
#: far enough that the 2D map views project the dog (0.3 m up) within 0.3 % of its distance from the map centre.
MAP_CAMERA_HEIGHT = 100.0
#: Height (m) at which 2D paths (plan, detection window, goal) are drawn: above the map quads.
PATH_Z = 0.03
#: Height range (m) of the point cloud's colour scale: the floor to just above a cone (0.187 m), the
#: tallest thing on the courses (blocks and stair tiers stand at most 0.14 m), so steps differ in colour.
CLOUD_Z_RANGE = (0.0, 0.25)

COLOURS = {
    "cone": (255, 120, 0),
    "cone_hit": (230, 0, 0),
    "block": (150, 105, 60),
    "ramp": (70, 140, 70),
    "finish": (20, 20, 20),
    "route": (120, 120, 200),
    "trunk": (235, 235, 242),
    "head": (40, 40, 46),
    "trajectory": (40, 90, 255),
    "estimate": (0, 200, 220),
    "plan": (20, 220, 60),
    "goal": (180, 0, 220),
    "target": (255, 30, 30),
    "window_free": (255, 215, 0),
    "window_occupied": (230, 0, 0),
    "voxel": (90, 90, 110),
    "feet": (20, 20, 20),
}


def import_rerun() -> Any:
    """The ``rerun`` module, or a :class:`UsageError` saying in one line how to install it."""
    try:
        import rerun
    except ImportError:
        raise UsageError(f"recording a lap needs Rerun (rerun-sdk): {RERUN_INSTALL_HINT}") from None
    return rerun


def _cloud_lut() -> np.ndarray:
    """(256, 3) uint8 turbo colour table for heights over ``CLOUD_Z_RANGE``."""
    from matplotlib import colormaps

    return (colormaps["turbo"](np.linspace(0.0, 1.0, 256))[:, :3] * 255).astype(np.uint8)


def height_colours(z: np.ndarray, lut: np.ndarray) -> np.ndarray:
    """(N, 3) uint8 colours of heights ``z`` (m) from ``lut`` over ``CLOUD_Z_RANGE``."""
    lo, hi = CLOUD_Z_RANGE
    idx = np.clip((np.asarray(z) - lo) * (255.0 / (hi - lo)), 0, 255).astype(np.intp)
    return lut[idx]


def _yaw_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a turn by ``yaw`` rad about +z."""
    return (0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2))


def ramp_mesh(ramp: Any) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (8, 3) and triangles (10, 3) of a ramp: its inclined top and its sides down to the floor."""
    x0, x1, y0, y1 = ramp.x_min, ramp.x_max, ramp.y_start, ramp.y_end
    h0, h1 = ramp.height_start, ramp.height_end
    local = np.array(
        [[x0, y0, h0], [x1, y0, h0], [x1, y1, h1], [x0, y1, h1], [x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]]
    )
    cx, cy = ramp.center
    c, s = math.cos(ramp.yaw), math.sin(ramp.yaw)
    dx, dy = local[:, 0] - cx, local[:, 1] - cy
    verts = np.column_stack([cx + c * dx - s * dy, cy + s * dx + c * dy, local[:, 2]])
    tris = np.array(
        [[0, 1, 2], [0, 2, 3], [0, 4, 5], [0, 5, 1], [1, 5, 6], [1, 6, 2], [2, 6, 7], [2, 7, 3], [3, 7, 4], [3, 4, 0]],
        dtype=np.uint32,
    )
    return verts, tris


#: Optical axes of the top-down map camera in the world (columns): image x east, image y south (rows
#: run north to south, as ``OccupancyGrid.to_rgb`` and ``Costmap.to_rgb`` give them), viewing down.
MAP_CAMERA_AXES = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])


def map_camera(origin: tuple[float, float], width: int, height: int, resolution: float, z: float) -> tuple[np.ndarray, float]:
    """Position (3,) and focal length (px) of a pinhole camera looking straight down whose image plane,
    ``MAP_CAMERA_HEIGHT`` below it at height ``z``, covers the grid's footprint one pixel per cell."""
    x0, y0 = origin
    centre = np.array([x0 + width * resolution / 2, y0 + height * resolution / 2, z + MAP_CAMERA_HEIGHT])
    return centre, MAP_CAMERA_HEIGHT / resolution


def png_bytes(image: np.ndarray) -> bytes:
    """``image`` (H, W) or (H, W, 3) uint8 as PNG (fast compression: occupancy maps shrink ~40x)."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(image).save(buf, format="PNG", compress_level=1)
    return buf.getvalue()


class _Rows:
    """Per-step rows of small entities, buffered and sent as columns (one call per entity per flush:
    logging each row costs more than the step it records)."""

    def __init__(self) -> None:
        self.steps: list[int] = []
        self.values: dict[str, list[Any]] = {}

    def add(self, step: int, **values: Any) -> None:
        self.steps.append(step)
        for k, v in values.items():
            self.values.setdefault(k, []).append(v)

    def take(self) -> tuple[np.ndarray, dict[str, list[Any]]]:
        steps, values = np.asarray(self.steps, dtype=np.int64), self.values
        self.steps, self.values = [], {}
        return steps, values


def _points_rows(
    rr: Any,
    rows: list[np.ndarray],
    colour: tuple[int, int, int] | None = None,
    colours: list[np.ndarray] | None = None,
    labels: list[list[str]] | None = None,
) -> Any:
    """Points3D columns with a variable number of points per row (0 clears the entity at that row)."""
    lengths = [len(r) for r in rows]
    flat = np.concatenate([np.asarray(r, dtype=np.float32).reshape(-1, 3) for r in rows])
    kw: dict[str, Any] = {}
    if colours is not None:
        kw["colors"] = np.concatenate([np.asarray(c, dtype=np.uint8).reshape(-1, 3) for c in colours])
    elif colour is not None:
        kw["colors"] = np.tile(np.asarray(colour, dtype=np.uint8), (len(flat), 1))
    if labels is not None:
        kw["labels"] = [label for row in labels for label in row]
    return rr.Points3D.columns(positions=flat, **kw).partition(lengths)


class RerunLapLogger:
    """Logs one lap of ``env`` (a Parkour env, wrapped or not) into the recording stream ``rec``.

    ``expert``: the :class:`~awesomedog_gym.experts.expert_policy.ExpertPolicy` driving (None: another
    policy; only the env side is logged). :meth:`attach` hooks the expert (``on_predict``); pass
    :meth:`on_step` to :func:`awesomedog_gym.metrics.run_episode`; :meth:`flush` at the end. Per-step
    entities are sent every ``flush_every`` control steps (the expert's mapping rate by default).
    """

    def __init__(self, rec: Any, env: Any, expert: Any = None, flush_every: int | None = None) -> None:
        import mujoco

        self.rr = import_rerun()
        self.rec = rec
        self.env = env.unwrapped
        self.expert = expert
        self.flush_every = int(flush_every or (expert.config.perception.map_every if expert is not None else 10))
        model = self.env.model
        self._trunk = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "trunk")
        self._body_geoms = [
            g for g in (mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in ("trunk", "head")) if g >= 0
        ]
        self._feet = [
            s
            for s in (mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"{leg}_foot") for leg in ("FL", "FR", "RL", "RR"))
            if s >= 0
        ]
        self._lut = _cloud_lut()
        self._track: Any = None
        self._trail: list[np.ndarray] = []
        self._plan_seen: Any = None
        self._costmap_seen: Any = None
        self._frames_seen = 0
        self._state_seen: Any = None
        self._mode_seen: Any = None
        self._hits_seen = -1
        self._env_steps = 0
        self._expert_rows = _Rows()
        self._env_rows = _Rows()
        self.active = True  # False after detach: steps are no longer logged

    # ------------------------------------------------------------ hooks
    def attach(self) -> None:
        """Start receiving the expert's steps (``ExpertPolicy.on_predict``)."""
        if self.expert is not None:
            self.expert.on_predict = self.on_predict

    def detach(self) -> None:
        """Log no more steps."""
        self.active = False
        if self.expert is not None and self.expert.on_predict == self.on_predict:
            self.expert.on_predict = None

    def _at(self, step: int) -> None:
        self.rec.set_time(STEP_TIMELINE, sequence=step)
        self.rec.set_time(TIMELINE, duration=step * self.env.dt)

    def _indexes(self, steps: np.ndarray) -> list[Any]:
        rr = self.rr
        return [rr.TimeColumn(STEP_TIMELINE, sequence=steps), rr.TimeColumn(TIMELINE, duration=steps * self.env.dt)]

    def on_predict(self, expert: Any, observation: dict[str, np.ndarray]) -> None:
        """What the expert saw and decided at its last step (called at the end of ``predict``)."""
        step = expert.step_count - 1  # the observation of control step k is taken at sim time k * dt
        if step == 0:
            self._reset(expert)
        self._at(step)
        self._log_track(self.env.track)
        if expert.mapper.frames_inserted != self._frames_seen:  # the mapper inserted this step's cloud
            self._frames_seen = expert.mapper.frames_inserted
            self._log_perception(expert, observation)
        if expert.plan is not self._plan_seen:  # a replan this step
            self._plan_seen = expert.plan
            self._log_plan(expert)
        self._log_decision(expert, step, observation)

    def on_step(self, obs: dict[str, np.ndarray], action: np.ndarray, info: dict[str, Any]) -> None:
        """The env side after a step: the true dog, the trajectory, cones hit, progress (``run_episode``'s ``on_step``)."""
        if not self.active:
            return
        rr, rec, u = self.rr, self.rec, self.env
        self._env_steps += 1
        step = self._env_steps
        if self.expert is None:
            self._log_track(u.track)
            if getattr(u, "action_kind", None) == "command":  # another policy's command, at its observation's time
                self._expert_rows.add(step - 1, command=np.asarray(action, dtype=float).reshape(-1)[:3])
        d = u.data
        pos, q = d.xpos[self._trunk].copy(), d.xquat[self._trunk]  # MuJoCo quaternions are (w, x, y, z)
        self._env_rows.add(
            step,
            pos=pos,
            quat=(q[1], q[2], q[3], q[0]),
            feet=d.site_xpos[self._feet].copy(),
            cones_hit=float(info["cones_hit"]),
            progress=float(info["progress"]),
        )
        self._trail.append(pos.astype(np.float32))
        ended = bool(info.get("fallen") or info.get("finished"))
        if int(info["cones_hit"]) != self._hits_seen or ended or step % self.flush_every == 0:
            self._at(step)
        if step % self.flush_every == 0 or ended:
            rec.log("world/trajectory", rr.LineStrips3D([np.asarray(self._trail)], radii=0.012, colors=[COLOURS["trajectory"]]))
        if int(info["cones_hit"]) != self._hits_seen:
            self._hits_seen = int(info["cones_hit"])
            hit = np.asarray(u.cones_hit_mask)
            cones = np.asarray(u.track.cones)[hit]
            h = u.track.cone_shape.height
            rec.log("world/track/cones_hit", rr.Points3D(cones + [0.0, 0.0, h + 0.05], radii=0.06, colors=[COLOURS["cone_hit"]]))
            if self._hits_seen:
                rec.log("expert/log", rr.TextLog(f"cone hit ({self._hits_seen} so far)", level=rr.TextLogLevel.WARN))
        if info.get("fallen"):
            rec.log("expert/log", rr.TextLog(f"fell at {info['progress']:.2f} m", level=rr.TextLogLevel.ERROR))
        elif info.get("finished"):
            rec.log("expert/log", rr.TextLog(f"finished: lap {info['lap_time']:.2f} s"))
        if step % self.flush_every == 0 or ended:
            self.flush()

    def flush(self) -> None:
        """Send the buffered per-step rows (each buffer holds one set of keys)."""
        rr, rec = self.rr, self.rec
        steps, v = self._expert_rows.take()
        if len(steps):
            idx = self._indexes(steps)
            rec.send_columns("command", idx, rr.Scalars.columns(scalars=np.asarray(v["command"], dtype=float)))
            if "pose" in v:  # the expert's side, not only another policy's command
                rec.send_columns("world/pose_estimate", idx, _points_rows(rr, [p[None] for p in v["pose"]], COLOURS["estimate"]))
                for name in ("state_id", "mode_id", "obstacle_ahead"):
                    rec.send_columns(f"expert/{name}", idx, rr.Scalars.columns(scalars=np.asarray(v[name], dtype=float)))
                rec.send_columns("world/target", idx, _points_rows(rr, v["target"], COLOURS["target"]))
                rec.send_columns(
                    "world/detection", idx, _points_rows(rr, v["window"], colours=v["window_colours"], labels=v["window_labels"])
                )
        steps, v = self._env_rows.take()
        if len(steps):
            idx = self._indexes(steps)
            pos = np.asarray(v["pos"])
            rec.send_columns("world/dog", idx, rr.Transform3D.columns(translation=pos, quaternion=np.asarray(v["quat"])))
            follow = np.column_stack([pos[:, :2], np.zeros(len(pos))])  # the dog's x, y on the floor, not turned
            rec.send_columns("world/follow", idx, rr.Transform3D.columns(translation=follow))
            rec.send_columns("world/feet", idx, _points_rows(rr, v["feet"], COLOURS["feet"]))
            for name in ("cones_hit", "progress"):
                rec.send_columns(f"lap/{name}", idx, rr.Scalars.columns(scalars=np.asarray(v[name], dtype=float)))

    # ------------------------------------------------------------ parts
    def _reset(self, expert: Any) -> None:
        self._trail.clear()
        self._plan_seen = self._costmap_seen = None
        self._frames_seen = 0  # the mapper's count at its reset: step 0's cloud is new
        self._state_seen = self._mode_seen = None
        self._hits_seen = -1
        self._env_steps = 0
        self._expert_rows.take()
        self._env_rows.take()

    def _log_track(self, track: Any) -> None:
        """The course's truth, once per course, static (it holds at every time)."""
        if track is self._track:
            return
        self._track = track
        rr, rec = self.rr, self.rec
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        cones, shape = np.asarray(track.cones, dtype=float), track.cone_shape
        if len(cones):
            rec.log(
                "world/track/cones",
                rr.Cylinders3D(
                    lengths=np.full(len(cones), shape.height),
                    radii=np.full(len(cones), shape.base_diameter / 2),
                    centers=cones + [0.0, 0.0, shape.height / 2],
                    colors=[COLOURS["cone"]],
                    fill_mode=rr.components.FillMode.Solid,
                ),
                static=True,
            )
        if track.boxes:
            b = track.boxes
            rec.log(
                "world/track/blocks",
                rr.Boxes3D(
                    centers=[(*x.center, x.height / 2) for x in b],
                    half_sizes=[((x.x_max - x.x_min) / 2, (x.y_max - x.y_min) / 2, x.height / 2) for x in b],
                    quaternions=[_yaw_quaternion(x.yaw) for x in b],
                    labels=[x.name for x in b],
                    colors=[COLOURS["block"]],
                    fill_mode=rr.components.FillMode.Solid,
                ),
                static=True,
            )
        for k, ramp in enumerate(track.ramps):
            verts, tris = ramp_mesh(ramp)
            rec.log(
                f"world/track/ramps/{k}",
                rr.Mesh3D(vertex_positions=verts, triangle_indices=tris, albedo_factor=COLOURS["ramp"]),
                static=True,
            )
        f = track.finish
        rec.log(
            "world/track/finish",
            rr.LineStrips3D([[(*f.start, 0.01), (*f.end, 0.01)]], radii=0.02, colors=[COLOURS["finish"]]),
            static=True,
        )
        route = np.asarray(track.centerline, dtype=float)
        rec.log(
            "world/track/route",
            rr.LineStrips3D([np.column_stack([route, np.full(len(route), 0.015)])], radii=0.006, colors=[COLOURS["route"]]),
            static=True,
        )
        self._log_dog_model()
        if self.expert is not None:
            grid = self.expert.mapper.voxels.volume.empty_grid()  # map 1 and map 2 cover the mapped volume
            for name in ("map1", "map2"):
                self._log_map_camera(name, grid, static=True)

    def _log_dog_model(self) -> None:
        """The trunk and head boxes (from the MJCF geoms) and the camera frustum, in the trunk frame, static."""
        rr, rec, model = self.rr, self.rec, self.env.model
        if self._body_geoms:
            rec.log(
                "world/dog/body",
                rr.Boxes3D(
                    centers=model.geom_pos[self._body_geoms],
                    half_sizes=model.geom_size[self._body_geoms],
                    colors=[COLOURS["trunk"], COLOURS["head"]][: len(self._body_geoms)],
                    fill_mode=rr.components.FillMode.Solid,
                ),
                static=True,
            )
        cam = getattr(self.env, "camera", None)
        if cam is not None and self.expert is not None:
            mount, k = self.expert.mount, cam.intrinsics
            rec.log("world/dog/camera", rr.Transform3D(translation=mount.offset, mat3x3=mount.rotation), static=True)
            rec.log(
                "world/dog/camera",
                rr.Pinhole(
                    focal_length=[k.fx, k.fy],
                    principal_point=[k.cx, k.cy],
                    width=k.width,
                    height=k.height,
                    image_plane_distance=0.3,
                ),
                static=True,
            )  # frustum drawn 0.3 m deep: a marker

    def _log_perception(self, expert: Any, observation: dict[str, np.ndarray]) -> None:
        rr, rec = self.rr, self.rec
        pts = expert.last_points if expert.last_points is not None else np.zeros((0, 3))
        rec.log("world/cloud", rr.Points3D(pts.astype(np.float32), colors=height_colours(pts[:, 2], self._lut), radii=0.01))
        depth = np.asarray(observation["depth"], dtype=np.float32)
        rec.log("camera/depth", rr.DepthImage(np.where(np.isfinite(depth), depth, 0.0), meter=1.0))

    def _log_plan(self, expert: Any) -> None:
        rr, rec = self.rr, self.rec
        plan = expert.plan
        if plan is not None and plan.found and len(plan.path):
            p = plan.path
            rec.log(
                "world/plan",
                rr.LineStrips3D([np.column_stack([p, np.full(len(p), PATH_Z)])], radii=0.02, colors=[COLOURS["plan"]]),
            )
        else:
            rec.log("world/plan", rr.LineStrips3D([]))
            why = f": {plan.reason}" if plan is not None and plan.reason else ""
            rec.log("expert/log", rr.TextLog(f"no path{why}", level=rr.TextLogLevel.WARN))
        rec.log("expert/no_path", rr.Scalars(float(bool(expert.no_path))))
        rec.log("world/goal", rr.Points3D([[*expert.goal, PATH_Z]], radii=0.06, colors=[COLOURS["goal"]], labels=["goal"]))
        centres, sizes = expert.mapper.voxels.occupied_voxels()
        half = sizes[:1] / 2 if len(sizes) and np.all(sizes == sizes[0]) else sizes / 2  # one size: sent once, broadcast
        rec.log(
            "world/voxels",
            rr.Boxes3D(
                centers=centres.astype(np.float32),
                half_sizes=np.repeat(half[:, None], 3, axis=1),
                colors=[COLOURS["voxel"]],
                fill_mode=rr.components.FillMode.Solid,
            ),
        )
        self._log_map("map1", expert.mapper.map1)
        self._log_map("map2", expert.mapper.map2)
        if expert.costmap is not None and expert.costmap is not self._costmap_seen:  # kept when no path was found
            self._costmap_seen = expert.costmap
            self._log_map_camera("costmap", expert.costmap, static=False)  # the planning window moves
            self._log_map("costmap", expert.costmap)

    def _log_map_camera(self, name: str, grid: Any, static: bool) -> None:
        """The pinhole that places ``name``'s image on the grid's footprint (and roots its 2D view)."""
        rr = self.rr
        position, focal = map_camera(grid.origin, grid.width, grid.height, grid.resolution, MAP_Z[name])
        self.rec.log(f"world/maps/{name}", rr.Transform3D(translation=position, mat3x3=MAP_CAMERA_AXES), static=static)
        self.rec.log(
            f"world/maps/{name}",
            rr.Pinhole(focal_length=focal, width=grid.width, height=grid.height, image_plane_distance=MAP_CAMERA_HEIGHT),
            static=static,
        )

    def _log_map(self, name: str, grid: Any) -> None:
        """A grid (OccupancyGrid: grey; Costmap: RGB) as a PNG image under its map camera."""
        rgb = grid.to_rgb()
        image = np.ascontiguousarray(rgb[:, :, 0]) if name != "costmap" else rgb
        self.rec.log(f"world/maps/{name}/image", self.rr.EncodedImage(contents=png_bytes(image), media_type="image/png"))

    def _log_decision(self, expert: Any, step: int, observation: dict[str, np.ndarray]) -> None:
        rr, rec = self.rr, self.rec
        state, mode = expert.state, expert.mode
        if state is not self._state_seen or mode is not self._mode_seen:
            if state is not self._state_seen:
                rec.log("expert/state", rr.StateChange(state=state.name))
            if mode is not self._mode_seen:
                rec.log("expert/mode", rr.StateChange(state=mode.name))
            rec.log("expert/log", rr.TextLog(f"state {state.name}, mode {mode.name}"))
            self._state_seen, self._mode_seen = state, mode
        tel = expert.telemetry
        tx, ty = tel.targets[-1]
        target = np.array([[tx, ty, PATH_Z]]) if math.isfinite(tx) else np.zeros((0, 3))
        inputs, window = expert.fsm_inputs, expert.detection_window
        if window is not None and len(window):
            occupied = np.atleast_1d(expert.mapper.map2.value_at(window[:, 0], window[:, 1]) == OCCUPIED)
            verdict = (
                (inputs.obstacle_kind.name if inputs.obstacle_kind.name != "NONE" else "obstacle")
                if inputs.obstacle_ahead
                else "clear"
            )
            points = np.column_stack([window, np.full(len(window), PATH_Z)])
            colours = np.where(occupied[:, None], COLOURS["window_occupied"], COLOURS["window_free"])
            labels = [verdict] + [""] * (len(window) - 1)
        else:
            points, colours, labels = np.zeros((0, 3)), np.zeros((0, 3)), []
        x, y, z, _ = (float(v) for v in observation["pose"])
        self._expert_rows.add(
            step,
            pose=np.array([x, y, z]),
            command=tel.commands[-1],
            state_id=int(state),
            mode_id=int(mode),
            obstacle_ahead=float(bool(inputs is not None and inputs.obstacle_ahead)),
            target=target,
            window=points,
            window_colours=colours,
            window_labels=labels,
        )


def _series_styles(rr: Any, rec: Any, expert: bool) -> None:
    """Names and colours of the scalar series (static); the expert's only with the expert."""
    rec.log(
        "command",
        rr.SeriesLines(names=["speed [m/s]", "turn [rad/s]", "amplitude"], colors=[(40, 90, 255), (255, 120, 0), (20, 170, 60)]),
        static=True,
    )
    series = [("lap/cones_hit", "cones hit"), ("lap/progress", "progress [m]")]
    if expert:
        series += [
            ("expert/state_id", "FSM state"),
            ("expert/mode_id", "controller mode"),
            ("expert/obstacle_ahead", "obstacle ahead"),
            ("expert/no_path", "no path"),
        ]
    for path, name in series:
        rec.log(path, rr.SeriesLines(names=name), static=True)


#: What the 2D map views draw over their map, projected from the world.
MAP_OVERLAY = (
    "world/plan",
    "world/target",
    "world/goal",
    "world/detection",
    "world/trajectory",
    "world/dog/body",
    "world/pose_estimate",
    "world/track/cones",
    "world/track/cones_hit",
    "world/track/blocks",
    "world/track/finish",
)


def blueprint(track: Any = None) -> Any:
    """The default layout: the 3D scene; map 1 and map 2 side by side (top-down, with the plan, the
    target, the detection window, the dog and the true cones over them); the depth image; the plots.

    The 3D view is rooted at ``world/follow`` (the dog's x, y on the floor, not turned): its eye follows the
    dog, from behind and above the spawn's heading (``track``; None: the viewer's default eye)."""
    import rerun.blueprint as rrb

    eye = None
    if track is not None:
        ahead = np.array([math.cos(track.spawn.yaw), math.sin(track.spawn.yaw)])
        eye = rrb.EyeControls3D(position=(*(-2.5 * ahead), 2.2), look_target=(*(1.0 * ahead), 0.0), eye_up=(0.0, 0.0, 1.0))
    # In 3D: map images on the ground without their cameras' frustums; map 1 shown, map 2 and the costmap to toggle.
    scene_overrides = {f"world/maps/{n}": rrb.EntityBehavior(visible=False) for n in MAP_Z}
    scene_overrides.update({f"world/maps/{n}/image": rrb.EntityBehavior(visible=n == "map1") for n in MAP_Z})
    scene = rrb.Spatial3DView(
        name="scene (3D, following the dog)",
        origin="world/follow",
        contents=["/world/**"],
        eye_controls=eye,
        overrides=scene_overrides,
    )

    def map_view(name: str, title: str, extra: tuple[str, ...] = ()) -> Any:
        return rrb.Spatial2DView(
            name=title, origin=f"world/maps/{name}", contents=["$origin/**", *extra, *(f"/{p}" for p in MAP_OVERLAY)]
        )

    maps = rrb.Horizontal(map_view("map1", "map 1 (planning: cones)"), map_view("map2", "map 2 (ground filtered: steps, slopes)"))
    plots = rrb.Vertical(
        rrb.TimeSeriesView(name="command", origin="command"),
        rrb.StateTimelineView(name="FSM state, controller mode", contents=["expert/state", "expert/mode"]),
        rrb.TimeSeriesView(name="lap", contents=["lap/**", "expert/obstacle_ahead", "expert/no_path"]),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(scene, plots, row_shares=[3, 2]),
            rrb.Vertical(
                maps,
                rrb.Horizontal(
                    rrb.Spatial2DView(name="depth image", origin="camera/depth"),
                    rrb.TextLogView(name="events", origin="expert/log"),
                ),
                row_shares=[3, 2],
            ),
            column_shares=[1, 1],
        ),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        collapse_panels=True,
    )


class LapRecording:
    """A recording of one lap: to ``path`` (an ``.rrd`` file, written as ``<path>.tmp`` and renamed into
    place by :meth:`close`) and/or streamed to the Rerun web viewer on localhost (``serve``).

    Made before the env (it checks that Rerun is installed: a :class:`UsageError` saying how, else);
    :meth:`observe` opens the stream for the lap's env and policy and returns the ``on_step`` to give
    :func:`~awesomedog_gym.metrics.run_episode`; :meth:`stop` after the lap (later laps are not
    recorded); :meth:`close` finishes the file. ``web_port``: the web viewer's HTTP port (its gRPC
    port is a free one)."""

    def __init__(self, path: str | Path | None = None, serve: bool = False, web_port: int = 9090) -> None:
        self.rr = import_rerun()
        if path is None and not serve:
            raise UsageError("a lap recording needs a file (--rerun FILE) or the web viewer (--rerun-serve)")
        self.path = Path(path) if path is not None else None
        self.serve = bool(serve)
        self.web_port = int(web_port)
        self.viewer_url: str | None = None
        self.rec: Any = None
        self.logger: RerunLapLogger | None = None

    @property
    def _tmp(self) -> Path | None:
        return self.path.with_name(self.path.name + ".tmp") if self.path is not None else None

    def observe(self, env: Any, policy: Any, also: Any = None, echo: Callable[[str], None] | None = None) -> Any:
        """Open the stream for ``env`` and ``policy`` (the expert is hooked; any other policy gets the
        env side); the returned ``on_step`` logs each step and then calls ``also`` (if given).
        ``echo``: told the web viewer's URL when serving."""
        from awesomedog_gym.experts.expert_policy import ExpertPolicy

        rr = self.rr
        self.rec = rr.RecordingStream(APPLICATION_ID)
        sinks: list[Any] = []
        if self._tmp is not None:
            self._tmp.parent.mkdir(parents=True, exist_ok=True)
            sinks.append(rr.FileSink(str(self._tmp)))
        server = None
        if self.serve:
            server = rr.GrpcServerSink(bind_ip="127.0.0.1", port=_free_port())
            sinks.append(server)
        self.rec.set_sinks(*sinks, default_blueprint=blueprint(env.unwrapped.track))
        if server is not None:
            rr.serve_web_viewer(web_port=self.web_port, open_browser=False, connect_to=server.uri)
            self.viewer_url = f"http://localhost:{self.web_port}/?url={server.uri}"
            if echo is not None:
                echo(f"Rerun web viewer (the lap streams live): {self.viewer_url}")
        expert = policy if isinstance(policy, ExpertPolicy) else None
        _series_styles(rr, self.rec, expert is not None)
        self.logger = RerunLapLogger(self.rec, env, expert)
        self.logger.attach()
        log_step = self.logger.on_step
        if also is None:
            return log_step

        def on_step(obs: dict[str, np.ndarray], action: np.ndarray, info: dict[str, Any]) -> None:
            log_step(obs, action, info)
            also(obs, action, info)

        return on_step

    def stop(self) -> None:
        """Log nothing more (the recorded lap is over) and send what is buffered."""
        if self.logger is not None:
            self.logger.detach()
            self.logger.flush()
            self.rec.flush()

    def serve_until_interrupted(self) -> None:
        """Keep the web viewer's data server up until Ctrl-C or SIGTERM (only with ``serve``).

        A process started in the background by a non-interactive shell (``cmd &``, ``nohup``, CI)
        inherits SIGINT ignored, and Python then leaves it ignored: Ctrl-C would never end the serving.
        So while serving, SIGINT gets Python's own handler back and SIGTERM stops the serving the same
        way (the recording is then finished, not lost); both handlers are restored afterwards.
        """
        import signal
        import threading
        import time

        def interrupt(signum: int, frame: object) -> None:
            raise KeyboardInterrupt

        saved: dict[int, Any] = {}
        if threading.current_thread() is threading.main_thread():  # signal.signal works only there
            for signum, handler in ((signal.SIGINT, signal.default_int_handler), (signal.SIGTERM, interrupt)):
                saved[signum] = signal.signal(signum, handler)
        try:
            while True:
                time.sleep(0.5)
        except KeyboardInterrupt:
            pass
        finally:
            for signum, handler in saved.items():
                signal.signal(signum, handler)

    def finish(self, echo: Callable[[str], None] = print) -> Path | None:
        """After the lap: when serving, keep serving until Ctrl-C; then :meth:`close`. ``echo`` is told both."""
        if self.viewer_url:
            echo(f"serving the recording at {self.viewer_url} until Ctrl-C")
            self.serve_until_interrupted()
        path = self.close()
        if path is not None:
            echo(f"wrote {path} (open it with: rerun {path})")
        return path

    def close(self) -> Path | None:
        """Finish: stop serving, complete the file and rename it into place; returns the file written."""
        self.stop()
        if self.rec is not None:
            self.rec.disconnect()
        tmp = self._tmp
        if tmp is not None and tmp.exists():
            os.replace(tmp, self.path)
            return self.path
        return None


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _chunks(path: str | Path, blueprint: bool = False) -> Any:
    from rerun.chunk import RrdReader

    reader = RrdReader(str(path))
    store = reader.store(store=reader.blueprints()[0]) if blueprint else reader.store()
    return store.stream().to_chunks()


def recording_times(path: str | Path) -> dict[str, np.ndarray]:
    """Sim times (s) of every temporal row of each entity in an ``.rrd`` file (Rerun's own reader),
    sorted; static entities map to an empty array."""
    out: dict[str, list[np.ndarray]] = {}
    for chunk in _chunks(path):
        batch = chunk.to_record_batch()
        times = out.setdefault(chunk.entity_path, [])
        if TIMELINE in batch.schema.names:
            times.append(batch.column(TIMELINE).cast("int64").to_numpy() / 1e9)
    return {k: np.sort(np.concatenate(v)) if v else np.zeros(0) for k, v in out.items()}


def recording_column(path: str | Path, entity: str, column: str) -> list[tuple[float | None, Any]]:
    """``(sim time s, value)`` of each row of ``entity``'s ``column`` (e.g. ``"Points3D:positions"``),
    sorted by time (static rows first, time None)."""
    rows: list[tuple[float | None, Any]] = []
    for chunk in _chunks(path):
        batch = chunk.to_record_batch()
        if chunk.entity_path != entity or column not in batch.schema.names:
            continue
        times = batch.column(TIMELINE).cast("int64").to_pylist() if TIMELINE in batch.schema.names else [None] * batch.num_rows
        rows += [(None if t is None else t / 1e9, v) for t, v in zip(times, batch.column(column).to_pylist())]
    return sorted(rows, key=lambda r: -math.inf if r[0] is None else r[0])


def recording_views(path: str | Path) -> dict[str, tuple[str, str]]:
    """The default layout sent with a recording: ``{view name: (kind, origin)}``, e.g. ``("3D", "world")``."""
    views: dict[str, tuple[str, str]] = {}
    for chunk in _chunks(path, blueprint=True):
        batch = chunk.to_record_batch()
        if "ViewBlueprint:display_name" in batch.schema.names:
            row = {n: batch.column(n).to_pylist()[0] for n in batch.schema.names if n.startswith("ViewBlueprint:")}
            views[row["ViewBlueprint:display_name"][0]] = (
                row["ViewBlueprint:class_identifier"][0],
                row["ViewBlueprint:space_origin"][0],
            )
    return views
