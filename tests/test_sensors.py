"""The ray-cast depth camera against scenes whose geometry we know."""

import math

import mujoco
import numpy as np
import pytest
from conftest import flat_track

from awesomedog_gym.robot import DEFAULT_POSE, NOMINAL_HEIGHT
from awesomedog_gym.sensors import NO_HIT, CameraIntrinsics, DepthCamera
from awesomedog_gym.track import Box
from awesomedog_gym.world import build_world

WALL_X = 2.0  # near face of a wall across the camera's view


def _scene(with_wall: bool, yaw: float = 0.0):
    boxes = [Box("wall", WALL_X, WALL_X + 0.2, -3.0, 3.0, 1.5)] if with_wall else []
    model, _ = build_world(flat_track(boxes=boxes))
    data = mujoco.MjData(model)
    data.qpos[:3] = (0.0, 0.0, NOMINAL_HEIGHT)
    data.qpos[3:7] = (math.cos(yaw / 2), 0, 0, math.sin(yaw / 2))
    data.qpos[7:15] = DEFAULT_POSE
    mujoco.mj_forward(model, data)
    return model, data


def test_intrinsics_match_the_course_camera():
    k = CameraIntrinsics.from_fovy(320, 240, 90.0)
    assert (k.fx, k.fy, k.cx, k.cy) == pytest.approx((120.0, 120.0, 160.0, 120.0))


@pytest.mark.parametrize("size", [(320, 240), (80, 60)])
def test_depth_of_a_wall_matches_the_geometry(size):
    model, data = _scene(with_wall=True)
    cam = DepthCamera(model, width=size[0], height=size[1])
    depth = cam.render(data)
    assert depth.dtype == np.float32 and depth.shape == (size[1], size[0])
    origin, rot = cam.pose(data)
    # Expected z-depth where a pixel's ray meets the plane x = WALL_X (optical ray with unit z).
    rays_world = cam.intrinsics.pixel_rays() @ rot.T
    t = (WALL_X - origin[0]) / rays_world[:, 0]
    hit_z = origin[2] + t * rays_world[:, 2]
    on_wall = (hit_z > 0.01) & (hit_z < 1.49) & (t > 0)
    expected = t.reshape(depth.shape)
    mask = on_wall.reshape(depth.shape)
    assert mask.mean() > 0.3
    assert np.max(np.abs(depth[mask] - expected[mask])) < 0.01
    # Below the wall's foot the rays meet the floor, nearer than the wall.
    floor = ~mask & (depth != NO_HIT)
    assert np.all(depth[floor] <= expected[floor] + 1e-3)


def test_no_hit_is_inf_and_the_robot_is_invisible():
    model, data = _scene(with_wall=False)
    cam = DepthCamera(model, width=80, height=60, max_range=10.0)
    depth = cam.render(data)
    # Upper half looks above the horizon (pitched 10 degrees down, 45 degree half-FOV): nothing there.
    assert np.all(depth[:10] == NO_HIT)
    # Every pixel with a return is the floor: z-depth consistent with a ray from the camera height.
    origin, rot = cam.pose(data)
    rays_world = cam.intrinsics.pixel_rays() @ rot.T
    t_floor = -origin[2] / rays_world[:, 2]
    expected = np.where((rays_world[:, 2] < 0) & (t_floor * np.linalg.norm(rays_world, axis=1) <= 10.0), t_floor, NO_HIT)
    finite = depth != NO_HIT
    assert finite.sum() > 0.3 * depth.size
    # The legs and trunk never shadow the floor: everything finite is at floor depth.
    assert np.allclose(depth[finite], expected.reshape(depth.shape)[finite], atol=0.01)


def test_camera_needs_the_named_camera():
    model, _ = _scene(with_wall=False)
    with pytest.raises(ValueError, match="no camera named 'nope'"):
        DepthCamera(model, camera_name="nope")
