"""Depth image -> point cloud -> world frame (experts/pointcloud.py)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from awesomedog_gym.experts.pointcloud import (
    CameraMount,
    body_rotation_from_yaw_gravity,
    camera_pose_world,
    camera_to_world,
    depth_to_points,
    depth_to_world,
)
from awesomedog_gym.robot import DEFAULT_POSE
from awesomedog_gym.sensors import CameraIntrinsics, DepthCamera
from awesomedog_gym.track import Track
from awesomedog_gym.world import build_world


@pytest.fixture(scope="module")
def scene():
    track = Track.load("course")
    model, ids = build_world(track)
    return track, model, ids, mujoco.MjData(model)


def quat_zyx(yaw: float, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """(w, x, y, z) of Rz(yaw) Ry(pitch) Rx(roll)."""
    q = np.empty(4)
    t = np.empty(4)
    mujoco.mju_mulQuat(t, [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)], [math.cos(pitch / 2), 0, math.sin(pitch / 2), 0])
    mujoco.mju_mulQuat(q, t, [math.cos(roll / 2), math.sin(roll / 2), 0, 0])
    return q


def place(model, data, pos, quat) -> None:
    data.qpos[:3] = pos
    data.qpos[3:7] = quat
    data.qpos[7:15] = DEFAULT_POSE
    mujoco.mj_forward(model, data)


# ----------------------------------------------------------------------------- pinhole
def test_pinhole_matches_hand_computed_points():
    intr = CameraIntrinsics(width=3, height=2, fx=2.0, fy=4.0, cx=1.0, cy=0.5, max_range=10.0)
    depth = np.array([[1.0, 2.0, 0.0], [4.0, np.nan, 12.0]], dtype=np.float32)
    pts = depth_to_points(depth, intr)
    # (u, v, z): (0, 0, 1), (1, 0, 2), (0, 1, 4); (2, 0) is 0, (1, 1) NaN, (2, 1) beyond 10 m.
    expected = np.array(
        [
            [(0 - 1.0) * 1 / 2.0, (0 - 0.5) * 1 / 4.0, 1.0],
            [(1 - 1.0) * 2 / 2.0, (0 - 0.5) * 2 / 4.0, 2.0],
            [(0 - 1.0) * 4 / 2.0, (1 - 0.5) * 4 / 4.0, 4.0],
        ]
    )
    np.testing.assert_allclose(pts, expected, atol=1e-12)
    assert pts.dtype == np.float64


def test_invalid_depth_gives_no_points():
    intr = CameraIntrinsics.from_fovy(4, 3, 90.0, max_range=5.0)
    depth = np.array([[0.0, np.nan, np.inf, -np.inf], [-1.0, 5.0001, 100.0, 0.0], [np.nan, 0.0, np.inf, 0.0]], dtype=np.float32)
    assert depth_to_points(depth, intr).shape == (0, 3)
    depth[1, 0] = 5.0  # exactly at max range counts
    assert depth_to_points(depth, intr).shape == (1, 3)


def test_depth_shape_and_dtype_are_checked():
    intr = CameraIntrinsics.from_fovy(8, 6)
    with pytest.raises(ValueError, match="shape"):
        depth_to_points(np.ones((5, 8), np.float32), intr)
    with pytest.raises(ValueError, match="shape"):
        depth_to_points(np.ones((6, 8, 1), np.float32), intr)
    with pytest.raises(ValueError, match="dtype"):
        depth_to_points(np.ones((6, 8), np.int32), intr)
    with pytest.raises(ValueError, match="numpy array"):
        depth_to_points([[1.0] * 8] * 6, intr)


# --------------------------------------------------------------------------- extrinsics
def test_camera_pose_matches_depth_camera_for_tilted_yawed_trunk(scene):
    _, model, ids, data = scene
    cam = DepthCamera(model, width=8, height=6)
    exact = CameraMount.from_model(model)
    assert exact.offset == pytest.approx((0.25, 0.0, 0.02))
    assert exact.pitch_down_deg == pytest.approx(10.0, abs=1e-6)
    for yaw, pitch, roll in [(0.0, 0.0, 0.0), (2.3, -0.15, 0.08), (-1.1, 0.3, -0.25)]:
        place(model, data, [1.2, -0.4, 0.31], quat_zyx(yaw, pitch, roll))
        pos, rot = cam.pose(data)
        body_pos = data.xpos[ids.trunk_body].copy()
        body_rot = data.xmat[ids.trunk_body].reshape(3, 3).copy()
        o, r = camera_pose_world(body_pos, body_rot, exact)
        np.testing.assert_allclose(o, pos, atol=1e-12)
        np.testing.assert_allclose(r, rot, atol=1e-12)
        o, r = camera_pose_world(body_pos, body_rot)  # the default mount: the MJCF's rounded numbers
        np.testing.assert_allclose(o, pos, atol=1e-12)
        np.testing.assert_allclose(r, rot, atol=1e-8)
        # ... and from the observation the expert has: position, yaw and gravity in the body frame
        yaw_obs = math.atan2(body_rot[1, 0], body_rot[0, 0])
        gravity_body = -body_rot[2, :]
        o, r = camera_pose_world(body_pos, body_rotation_from_yaw_gravity(yaw_obs, gravity_body))
        np.testing.assert_allclose(o, pos, atol=1e-10)
        np.testing.assert_allclose(r, rot, atol=1e-8)


def test_body_rotation_from_yaw_gravity_recovers_rotations():
    rng = np.random.default_rng(3)
    for _ in range(50):
        yaw, pitch, roll = rng.uniform(-math.pi, math.pi), rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2)
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, quat_zyx(yaw, pitch, roll))
        rot = rot.reshape(3, 3)
        g = -rot[2, :] * rng.uniform(0.5, 10.0)  # any length, e.g. an accelerometer in m/s^2
        np.testing.assert_allclose(body_rotation_from_yaw_gravity(math.atan2(rot[1, 0], rot[0, 0]), g), rot, atol=1e-12)
    level = body_rotation_from_yaw_gravity(0.5, np.array([0.0, 0.0, -1.0]))
    np.testing.assert_allclose(level[:, 0], [math.cos(0.5), math.sin(0.5), 0.0], atol=1e-15)
    with pytest.raises(ValueError, match="finite"):
        body_rotation_from_yaw_gravity(float("nan"), np.array([0.0, 0.0, -1.0]))
    with pytest.raises(ValueError, match="finite"):
        body_rotation_from_yaw_gravity(0.0, np.array([0.0, np.inf, -1.0]))
    with pytest.raises(ValueError, match="zero length"):
        body_rotation_from_yaw_gravity(0.0, np.zeros(3))
    with pytest.raises(ValueError, match="shape"):
        body_rotation_from_yaw_gravity(0.0, np.zeros(2))


def test_non_finite_or_malformed_poses_raise():
    pts = np.ones((4, 3))
    with pytest.raises(ValueError, match="body_position must be finite"):
        camera_to_world(pts, np.array([0.0, np.nan, 0.3]), np.eye(3))
    with pytest.raises(ValueError, match="body_rotation must be finite"):
        camera_pose_world(np.zeros(3), np.full((3, 3), np.inf))
    with pytest.raises(ValueError, match="shape"):
        camera_pose_world(np.zeros(2), np.eye(3))
    with pytest.raises(ValueError, match="rotation matrix"):
        camera_pose_world(np.zeros(3), 2 * np.eye(3))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        camera_to_world(np.ones((4, 2)), np.zeros(3), np.eye(3))


def test_world_points_lie_on_the_course_surfaces(scene):
    """End to end: every point of a real frame lies on the floor, a box, a ramp or a cone."""
    track, model, ids, data = scene
    cam = DepthCamera(model, width=80, height=60)
    for pos, yaw in [((0.0, -0.7), math.pi / 2), ((5.54, 1.0), math.pi / 2), ((5.2, 3.1), 1.3)]:
        z = 0.27 + float(track.ground_height(*pos))
        place(model, data, [pos[0], pos[1], z], quat_zyx(yaw, 0.05, -0.04))
        depth = cam.render(data)
        pts, origin = depth_to_world(depth, cam.intrinsics, data.xpos[ids.trunk_body], data.xmat[ids.trunk_body].reshape(3, 3))
        assert len(pts) > 1000
        np.testing.assert_allclose(origin, cam.pose(data)[0], atol=1e-9)
        on_ground = np.abs(pts[:, 2] - track.ground_height(pts[:, 0], pts[:, 1])) < 2e-3
        d_cone = np.min(np.hypot(pts[:, None, 0] - track.cones[None, :, 0], pts[:, None, 1] - track.cones[None, :, 1]), axis=1)
        on_cone = d_cone < track.cone_shape.base_diameter / 2 + 2e-3

        # Box and ramp side faces: within their footprint (+ a hair) and below their top.
        def in_box(x0, x1, y0, y1, top, eps=2e-3, pts=pts):
            return (
                (pts[:, 0] > x0 - eps)
                & (pts[:, 0] < x1 + eps)
                & (pts[:, 1] > y0 - eps)
                & (pts[:, 1] < y1 + eps)
                & (pts[:, 2] <= top + eps)
            )

        on_side = np.zeros(len(pts), dtype=bool)
        for b in track.boxes:
            on_side |= in_box(b.x_min, b.x_max, b.y_min, b.y_max, b.height)
        for r in track.ramps:
            lo, hi = sorted((r.y_start, r.y_end))
            on_side |= in_box(r.x_min, r.x_max, lo, hi, max(r.height_start, r.height_end))
        assert np.all(on_ground | on_cone | on_side)
        assert np.mean(on_ground) > 0.5
