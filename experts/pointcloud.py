"""Depth image -> point cloud -> world frame (the original's ``depth_image_proc`` step).

Frames (all metres):

- *optical* frame of the depth camera: x right, y down, z forward (REP 103/118);
- *body* (trunk) frame: x forward, y left, z up, origin at the trunk centre;
- *world* frame: x east, y north, z up.

The pinhole model is ``depth_image_proc``'s ``point_cloud_xyz`` (stack.md section 1):
for pixel column ``u`` and row ``v`` (integer coordinates, no +0.5) with z-depth ``z``,
``X = (u - cx) z / fx``, ``Y = (v - cy) z / fy``, ``Z = z``. Invalid depths (0, NaN,
+-inf, negative, or beyond ``intrinsics.max_range``) give no point.

The camera sits on the trunk (:class:`CameraMount`, by default the MJCF camera
``depth_camera``: 0.25 m ahead of and 0.02 m above the trunk centre, pitched 10 degrees
down). The expert only sees the pose observation ``(x, y, z, yaw)`` and the gravity
direction in the body frame, so :func:`body_rotation_from_yaw_gravity` rebuilds the
trunk rotation from those two.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from awesomedog_gym.sensors import CameraIntrinsics

# MuJoCo cameras look along their -z with y up; the optical frame looks along +z with y down.
_OPTICAL_TO_MUJOCO_CAMERA = np.diag([1.0, -1.0, -1.0])


# --------------------------------------------------------------------------- pinhole
@lru_cache(maxsize=16)
def _pixel_grids(intrinsics: CameraIntrinsics) -> tuple[np.ndarray, np.ndarray]:
    """(H, W) arrays of (u - cx) / fx and (v - cy) / fy (read-only, cached per intrinsics)."""
    u = (np.arange(intrinsics.width, dtype=np.float64) - intrinsics.cx) / intrinsics.fx
    v = (np.arange(intrinsics.height, dtype=np.float64) - intrinsics.cy) / intrinsics.fy
    gu, gv = np.meshgrid(u, v)
    gu.setflags(write=False)
    gv.setflags(write=False)
    return gu, gv


def _check_depth(depth: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    if not isinstance(depth, np.ndarray):
        raise ValueError(f"depth must be a numpy array, got {type(depth).__name__}")
    if depth.dtype.kind != "f":
        raise ValueError(f"depth must be a float32/float64 array of metres, got dtype {depth.dtype}")
    expected = (intrinsics.height, intrinsics.width)
    if depth.shape != expected:
        raise ValueError(f"depth has shape {depth.shape}, expected (height, width) = {expected} from the intrinsics")
    return depth


def valid_depth_mask(depth: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    """(H, W) bool: pixels that give a point (finite, > 0, <= ``intrinsics.max_range``)."""
    depth = _check_depth(depth, intrinsics)
    with np.errstate(invalid="ignore"):
        return np.isfinite(depth) & (depth > 0.0) & (depth <= intrinsics.max_range)


def depth_to_points(depth: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    """(N, 3) float64 points in the optical frame (m) from an (H, W) z-depth image (m).

    Points are in row-major pixel order (row 0 first); invalid pixels (0, NaN, inf,
    negative, beyond ``intrinsics.max_range``) are dropped. Raises ``ValueError`` if
    ``depth`` is not a float array of shape ``(intrinsics.height, intrinsics.width)``.
    """
    valid = valid_depth_mask(depth, intrinsics)
    gu, gv = _pixel_grids(intrinsics)
    z = depth[valid].astype(np.float64)
    points = np.empty((z.size, 3))
    np.multiply(gu[valid], z, out=points[:, 0])
    np.multiply(gv[valid], z, out=points[:, 1])
    points[:, 2] = z
    return points


# ---------------------------------------------------------------------- extrinsics
@dataclass(frozen=True)
class CameraMount:
    """Pose of the depth camera's optical frame in the trunk frame.

    ``offset``: optical-frame origin in the trunk frame (m; x forward, y left, z up).
    ``pitch_down_deg``: tilt of the optical axis below the trunk's x axis (degrees).
    The optical axes in the trunk frame are then x_opt = -y_body (right),
    y_opt = (-sin p, 0, -cos p) (down), z_opt = (cos p, 0, -sin p) (forward).
    ``rotation_override``: an exact (3, 3) trunk->optical rotation (columns = optical
    axes in the trunk frame), e.g. read from the MJCF by :meth:`from_model`; when
    given it is used instead of ``pitch_down_deg``.
    """

    offset: tuple[float, float, float] = (0.25, 0.0, 0.02)
    pitch_down_deg: float = 10.0
    rotation_override: tuple[tuple[float, ...], ...] | None = None

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) rotation, optical -> trunk frame (columns: optical x, y, z in the trunk frame)."""
        if self.rotation_override is not None:
            return np.array(self.rotation_override, dtype=float)
        p = math.radians(self.pitch_down_deg)
        s, c = math.sin(p), math.cos(p)
        return np.array([[0.0, -s, c], [-1.0, 0.0, 0.0], [0.0, -c, -s]])

    @classmethod
    def from_model(cls, model, camera_name: str = "depth_camera") -> "CameraMount":
        """The mount of an MJCF camera attached to the trunk (exact, from ``cam_pos``/``cam_quat``)."""
        import mujoco

        cid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera_name)
        if cid < 0:
            raise ValueError(f"model has no camera named {camera_name!r}")
        mat = np.empty(9)
        mujoco.mju_quat2Mat(mat, model.cam_quat[cid])
        rot = mat.reshape(3, 3) @ _OPTICAL_TO_MUJOCO_CAMERA
        pitch = math.degrees(math.atan2(-rot[2, 2], rot[0, 2]))
        return cls(tuple(float(v) for v in model.cam_pos[cid]), pitch, tuple(tuple(float(v) for v in row) for row in rot))


def _check_pose(body_position: np.ndarray, body_rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pos = np.asarray(body_position, dtype=float)
    rot = np.asarray(body_rotation, dtype=float)
    if pos.shape != (3,):
        raise ValueError(f"body_position must have shape (3,), got {pos.shape}")
    if rot.shape != (3, 3):
        raise ValueError(f"body_rotation must be a (3, 3) rotation matrix, got shape {rot.shape}")
    if not np.all(np.isfinite(pos)):
        raise ValueError(f"body_position must be finite, got {pos.tolist()}")
    if not np.all(np.isfinite(rot)):
        raise ValueError("body_rotation must be finite, got non-finite entries")
    if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-4):
        raise ValueError("body_rotation is not a rotation matrix (R^T R != I)")
    return pos, rot


def camera_pose_world(
    body_position: np.ndarray, body_rotation: np.ndarray, mount: CameraMount = CameraMount()
) -> tuple[np.ndarray, np.ndarray]:
    """World position (3,) and rotation (3, 3) of the optical frame (columns: x right, y down, z forward).

    ``body_position``: trunk centre in the world frame (m); ``body_rotation``: trunk -> world
    rotation (columns: body x, y, z axes in the world frame). Same convention as
    :meth:`awesomedog_gym.sensors.DepthCamera.pose`.
    """
    pos, rot = _check_pose(body_position, body_rotation)
    origin = pos + rot @ np.asarray(mount.offset, dtype=float)
    return origin, rot @ mount.rotation


def camera_to_world(
    points_optical: np.ndarray, body_position: np.ndarray, body_rotation: np.ndarray, mount: CameraMount = CameraMount()
) -> np.ndarray:
    """(N, 3) world points (m) from (N, 3) optical-frame points (m) seen from the given trunk pose."""
    pts = np.asarray(points_optical, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points_optical must have shape (N, 3), got {pts.shape}")
    origin, rot = camera_pose_world(body_position, body_rotation, mount)
    return pts @ rot.T + origin


def body_rotation_from_yaw_gravity(yaw: float, gravity_body: np.ndarray) -> np.ndarray:
    """Trunk -> world rotation (3, 3) from the pose's yaw (rad) and the gravity direction in the body frame.

    ``yaw`` is the heading of the trunk's x axis, ``atan2(R[1, 0], R[0, 0])`` (the ZYX Euler
    yaw, as :func:`awesomedog_gym.physics.yaw_of`), 0 along +x, counter-clockwise positive.
    ``gravity_body`` is the direction of gravity in the body frame (``(0, 0, -1)`` when
    level; any positive length, it is normalised): it fixes roll and pitch, since the
    third row of R is ``-gravity_body``. The result is ``Rz(yaw) Ry(pitch) Rx(roll)`` and
    equals the true rotation whenever yaw and gravity are exact.
    """
    g = np.asarray(gravity_body, dtype=float)
    if g.shape != (3,):
        raise ValueError(f"gravity_body must have shape (3,), got {g.shape}")
    if not (np.isfinite(g).all() and math.isfinite(float(yaw))):
        raise ValueError(f"yaw and gravity_body must be finite, got yaw={yaw}, gravity={g.tolist()}")
    norm = float(np.linalg.norm(g))
    if norm < 1e-6:
        raise ValueError("gravity_body has zero length")
    up = -g / norm  # world z axis in the body frame = third row of R
    roll = math.atan2(up[1], up[2])
    pitch = math.atan2(-up[0], math.hypot(up[1], up[2]))
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return rz @ ry @ rx


def depth_to_world(
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    body_position: np.ndarray,
    body_rotation: np.ndarray,
    mount: CameraMount = CameraMount(),
) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) of a depth image (row-major pixel order, invalid pixels dropped) and
    the sensor origin (3,), in metres. Same as ``camera_to_world(depth_to_points(...), ...)``."""
    origin, rot = camera_pose_world(body_position, body_rotation, mount)
    valid = valid_depth_mask(depth, intrinsics)
    gu, gv = _pixel_grids(intrinsics)
    z = depth[valid].astype(np.float64)
    pts_t = np.empty((3, z.size))  # (3, N) is much faster to rotate than (N, 3)
    np.multiply(gu[valid], z, out=pts_t[0])
    np.multiply(gv[valid], z, out=pts_t[1])
    pts_t[2] = z
    world_t = rot @ pts_t
    world_t += origin[:, None]
    return np.ascontiguousarray(world_t.T), origin
