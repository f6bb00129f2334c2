"""Sensors: the ray-cast depth camera of the course's dog.

The camera is the MJCF camera ``depth_camera`` on the trunk (0.25 m ahead of
the body centre, pitched 10 degrees down, course.md). Depth is cast with
``mujoco.mj_multiRay``, so it needs no OpenGL, and it ignores the robot's own
geoms (geom group 1). :class:`~awesomedog_gym.raycast.TiledRayCaster` makes the cast
several times faster (world geoms only, culled per image tile, tiles over threads) and
gives the very same doubles as one plain ``mj_multiRay`` call (``tests/test_raycast.py``).

Image convention (as a ROS depth camera, REP 118): float32 metres of *z-depth*
along the optical axis (not ray length); pixel (u, v) = (column, row), row 0
at the top; pinhole intrinsics fx = fy = (height / 2) / tan(fovy / 2),
cx = width / 2, cy = height / 2. The optical frame is z forward, x right,
y down. Pixels whose ray hits nothing within ``max_range`` (ray length, m) hold ``NO_HIT``
(0.0, "no return", as RealSense and Kinect drivers report it; finite, so RL pipelines take it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from awesomedog_gym.raycast import DEFAULT_TILE, TiledRayCaster
from awesomedog_gym.world import GROUP_CONES, GROUP_WORLD

NO_HIT = np.float32(0.0)


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels; ``max_range`` in metres."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    max_range: float = 10.0

    @classmethod
    def from_fovy(cls, width: int, height: int, fovy_deg: float = 90.0, max_range: float = 10.0) -> "CameraIntrinsics":
        if width <= 0 or height <= 0:
            raise ValueError(f"camera resolution must be positive, got {width}x{height}")
        f = (height / 2) / math.tan(math.radians(fovy_deg) / 2)
        return cls(int(width), int(height), f, f, width / 2, height / 2, float(max_range))

    def pixel_rays(self) -> np.ndarray:
        """(H*W, 3) ray directions in the optical frame with unit z (so ray length x = z-depth)."""
        u, v = np.meshgrid(np.arange(self.width, dtype=float), np.arange(self.height, dtype=float))
        return np.stack([(u - self.cx) / self.fx, (v - self.cy) / self.fy, np.ones_like(u)], axis=-1).reshape(-1, 3)


# MuJoCo cameras look along their -z with y up; the optical frame looks along +z with y down.
OPTICAL_TO_MUJOCO_CAMERA = np.diag([1.0, -1.0, -1.0])


class DepthCamera:
    """Casts a depth image from an ``MjModel`` camera with ``mj_multiRay``.

    ``threads``: threads of the cast (``None``: one per CPU; the image is the same for any
    number); ``tile``: culling tile edge in pixels (``None``: one plain ``mj_multiRay`` call on
    the simulation model, today's reference path; same image).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        camera_name: str = "depth_camera",
        width: int = 320,
        height: int = 240,
        max_range: float = 10.0,
        *,
        threads: int | None = None,
        tile: int | None = DEFAULT_TILE,
    ) -> None:
        self.camera_name = camera_name
        self.model = model
        self.camera_id = self._camera_id(model)
        fovy = float(model.cam_fovy[self.camera_id])
        self.intrinsics = CameraIntrinsics.from_fovy(width, height, fovy, max_range)
        rays_optical = self.intrinsics.pixel_rays()
        self._rays_cam = rays_optical @ OPTICAL_TO_MUJOCO_CAMERA  # rows in the MuJoCo camera frame
        self._norms = np.linalg.norm(rays_optical, axis=1)
        self._unit_cam = self._rays_cam / self._norms[:, None]
        self._groups = np.zeros(6, dtype=np.uint8)
        self._groups[[GROUP_WORLD, GROUP_CONES]] = 1
        self._caster = (
            None
            if tile is None
            else TiledRayCaster(model, self._unit_cam, width, height, self._groups, max_range, tile=tile, threads=threads)
        )

    def _camera_id(self, model: mujoco.MjModel) -> int:
        camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, self.camera_name)
        if camera_id < 0:
            raise ValueError(f"model has no camera named {self.camera_name!r}")
        return camera_id

    def bind(self, model: mujoco.MjModel) -> None:
        """Cast from now on in ``model`` (another world with the same robot, e.g. the env's next
        course), keeping the ray buffers; ``ValueError`` if its camera has another field of view."""
        camera_id = self._camera_id(model)
        fovy = float(model.cam_fovy[camera_id])
        expected = CameraIntrinsics.from_fovy(self.intrinsics.width, self.intrinsics.height, fovy, self.intrinsics.max_range)
        if expected != self.intrinsics:
            raise ValueError(f"camera {self.camera_name!r} of the new model has fovy {fovy} deg, not this camera's")
        if model is not self.model and self._caster is not None:
            self._caster.bind(model)
        self.model, self.camera_id = model, camera_id

    @property
    def shape(self) -> tuple[int, int]:
        return (self.intrinsics.height, self.intrinsics.width)

    def pose(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
        """World position (3,) and rotation (3, 3) of the *optical* frame (columns: x right, y down, z forward)."""
        pos = data.cam_xpos[self.camera_id].copy()
        rot = data.cam_xmat[self.camera_id].reshape(3, 3) @ OPTICAL_TO_MUJOCO_CAMERA
        return pos, rot

    def render(self, data: mujoco.MjData) -> np.ndarray:
        """(height, width) float32 z-depth in metres; ``NO_HIT`` (0.0) where nothing is hit in range.

        Needs ``mj_forward`` (or ``mj_step``) to have run on ``data`` (it reads the camera pose).
        """
        return self.render_batch([data])[0]

    def render_batch(self, datas: list[mujoco.MjData]) -> np.ndarray:
        """(n, height, width) float32 depth of several ``MjData`` of this camera's model at once
        (the envs of a vector env on one course): their tiles share the caster's threads.
        Each image is the one :meth:`render` gives for that ``data``."""
        n = len(self._norms)
        out = np.empty((len(datas), *self.shape), dtype=np.float32)
        vecs = np.empty((len(datas), n * 3))
        dists = np.empty((len(datas), n))
        geomids = np.empty((len(datas), n), dtype=np.int32)
        jobs = []
        for i, data in enumerate(datas):
            pnt = data.cam_xpos[self.camera_id]
            rot = data.cam_xmat[self.camera_id].reshape(3, 3)
            np.matmul(self._unit_cam, rot.T, out=vecs[i].reshape(-1, 3))
            if self._caster is None:
                mujoco.mj_multiRay(
                    self.model, data, pnt, vecs[i], self._groups, 1, -1, geomids[i], dists[i], None, n, self.intrinsics.max_range
                )
            else:
                jobs.append((data, pnt, rot, vecs[i], dists[i], geomids[i]))
        if jobs:
            self._caster.cast_many(jobs)
        for i in range(len(datas)):
            out[i] = self._to_depth(dists[i], geomids[i]).reshape(self.shape)
        return out

    def _to_depth(self, dist: np.ndarray, geomid: np.ndarray) -> np.ndarray:
        depth = dist / self._norms  # ray length -> z-depth
        depth[(geomid < 0) | (dist < 0) | (dist > self.intrinsics.max_range)] = NO_HIT
        return depth.astype(np.float32)
