"""Parkour-v0's privileged scan (envs/parkour_scan.py): terrain, cone cells and route in the heading frame."""

import math

import gymnasium as gym
import numpy as np
import pytest
from conftest import flat_track

import awesomedog_gym  # noqa: F401  (registers the envs)
from awesomedog_gym.envs.parkour_scan import ParkourScan, ScanLayout
from awesomedog_gym.errors import UsageError
from awesomedog_gym.progress import CenterlineProgress
from awesomedog_gym.robot import NOMINAL_HEIGHT
from awesomedog_gym.track import Box


def _rotation(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _bound_scan(track):
    scan = ParkourScan()
    scan.bind(track, CenterlineProgress(track.centerline))
    return scan


def _grid(scan, vector, part):
    n_lat, n_fwd = len(scan.layout.pattern.lateral), len(scan.layout.pattern.forward)
    return vector[scan.layout.slices()[part]].reshape(n_lat, n_fwd)


def _cell(scan, forward, lateral):
    p = scan.layout.pattern
    return p.lateral.index(lateral), p.forward.index(forward)


@pytest.mark.parametrize("yaw", [0.0, math.pi / 2, -2.5])
def test_a_cone_marks_the_cell_it_stands_in_whatever_the_heading(yaw):
    """A cone 1.0 m ahead and 0.2 m to the left of the dog lands in that one cell, rotated with the dog."""
    c, s = math.cos(yaw), math.sin(yaw)
    x0, y0 = 2.0, -1.0
    cone = (x0 + c * 1.0 - s * 0.2, y0 + s * 1.0 + c * 0.2)
    far = (x0 + 5.0, y0 + 5.0)  # out of the grid
    scan = _bound_scan(flat_track(cones=[[*cone, 0.0], [*far, 0.0]]))
    vec = scan.observe(np.array([x0, y0, NOMINAL_HEIGHT]), _rotation(yaw), 0.0)
    cones = _grid(scan, vec, "cones")
    expected = np.zeros_like(cones)
    expected[_cell(scan, 1.0, 0.2)] = 1.0
    np.testing.assert_array_equal(cones, expected)


def test_heights_read_a_step_ahead_as_negative_and_level_ground_as_zero():
    """A 0.1 m block from 0.9 m ahead: the cells over it read -0.1, the others 0 (trunk at the nominal height)."""
    block = Box("step", 0.9, 3.0, -2.0, 2.0, 0.1)
    scan = _bound_scan(flat_track(boxes=[block]))
    heights = _grid(scan, scan.observe(np.array([0.0, 0.0, NOMINAL_HEIGHT]), _rotation(0.0), 0.0), "heights")
    forward = np.asarray(scan.layout.pattern.forward)
    np.testing.assert_allclose(heights[:, forward >= 0.9], -0.1, atol=1e-6)
    np.testing.assert_allclose(heights[:, forward < 0.9], 0.0, atol=1e-6)


def test_route_points_lie_along_the_centre_line_in_the_heading_frame():
    """The centre line runs east; a dog at progress 2 m facing north sees it to its right, 0.5..4 m on."""
    scan = _bound_scan(flat_track())  # centre line (0, 0) -> (10, 0)
    vec = scan.observe(np.array([2.0, 0.0, NOMINAL_HEIGHT]), _rotation(math.pi / 2), 2.0)
    route = vec[scan.layout.slices()["route"]].reshape(-1, 2)
    ahead = np.asarray(scan.layout.route_ahead)
    np.testing.assert_allclose(route[:, 0], 0.0, atol=1e-6)
    np.testing.assert_allclose(route[:, 1], -ahead, atol=1e-6)
    # at the end of the line the points stop there
    end = scan.observe(np.array([9.0, 0.0, NOMINAL_HEIGHT]), _rotation(0.0), 9.0)[scan.layout.slices()["route"]]
    np.testing.assert_allclose(end.reshape(-1, 2)[-1], [1.0, 0.0], atol=1e-6)


def test_the_env_observes_the_scan_only_when_asked():
    default = gym.make("AwesomeDog/Parkour-v0", depth=False)
    assert "scan" not in default.observation_space.spaces
    default.close()
    env = gym.make("AwesomeDog/Parkour-v0", depth=False, observe_scan=True)
    assert env.observation_space["scan"].shape == (ScanLayout().size,) == (252,)
    obs, _ = env.reset(seed=0)
    for _ in range(5):
        obs, *_ = env.step(np.array([0.5, 0.0, 1.0], dtype=np.float32))
    assert env.observation_space.contains(obs)
    scan = obs["scan"]
    layout = ScanLayout()
    # the original course: cones line the start corridor, so some cells near the spawn are occupied
    assert 0 < scan[layout.slices()["cones"]].sum() < layout.pattern.size
    # the route runs ahead of a dog spawned facing along it
    route = scan[layout.slices()["route"]].reshape(-1, 2)
    assert route[-1, 0] > 2.0
    env.close()


def test_observe_scan_must_be_a_bool():
    with pytest.raises(UsageError, match="observe_scan"):
        gym.make("AwesomeDog/Parkour-v0", depth=False, observe_scan="yes")


def test_the_route_observation_is_the_scans_route_from_the_observed_pose():
    both = gym.make("AwesomeDog/Parkour-v0", depth=False, observe_scan=True, observe_route=True)
    obs, _ = both.reset(seed=0)
    obs, *_ = both.step(np.array([0.5, 0.0, 1.0], dtype=np.float32))
    assert both.observation_space["route"].shape == (10,) and both.observation_space.contains(obs)
    np.testing.assert_allclose(obs["route"], obs["scan"][ScanLayout().slices()["route"]], atol=1e-5)
    both.close()
    drifting = gym.make("AwesomeDog/Parkour-v0", depth=False, observe_route=True, odometry_noise=0.5)
    obs, _ = drifting.reset(seed=3)
    for _ in range(100):
        obs, *_ = drifting.step(np.array([1.0, 0.0, 1.0], dtype=np.float32))
    assert "scan" not in obs
    u = drifting.unwrapped
    x, y, _, yaw = obs["pose"].astype(float)
    expected = ParkourScan.route_points(u._route, x, y, yaw, u._progress).ravel()
    np.testing.assert_allclose(obs["route"], expected, atol=1e-4)
    tx, ty, _, tyaw = u.true_pose()
    assert (
        np.abs(ParkourScan.route_points(u._route, tx, ty, tyaw, u._progress).ravel() - obs["route"]).max() > 0.01
    )  # drift shows
    drifting.close()
    with pytest.raises(UsageError, match="observe_route"):
        gym.make("AwesomeDog/Parkour-v0", depth=False, observe_route=1)
