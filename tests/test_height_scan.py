"""Height scan: its readings equal downward mj_ray hits on the compiled world (course and Walk-v0
terrain), its points follow the heading, Walk-v0 observes it, Parkour-v0 and simulate fill it
for a gait that asks, bad patterns are refused."""

import math

import mujoco
import numpy as np
import pytest

from awesomedog_gym.envs.walk import HEIGHT_SCAN_SCALE, WalkEnv, observation_dim
from awesomedog_gym.gait import ScriptedGait
from awesomedog_gym.height_scan import HeightScanner, HeightScanPattern
from awesomedog_gym.robot import NOMINAL_HEIGHT
from awesomedog_gym.track import Track
from awesomedog_gym.world import GROUP_WORLD, build_world


def _yaw_rotation(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _ray_heights(model: mujoco.MjModel, points: np.ndarray) -> np.ndarray:
    """Terrain height under each (x, y) by a vertical ray from 2 m down onto the world geoms (cones excluded)."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    groups = np.zeros(6, dtype=np.uint8)
    groups[GROUP_WORLD] = 1
    geom = np.zeros(1, dtype=np.int32)
    out = []
    for x, y in points:
        dist = mujoco.mj_ray(model, data, np.array([x, y, 2.0]), np.array([0.0, 0.0, -1.0]), groups, 1, -1, geom)
        out.append(2.0 - dist)
    return np.array(out)


def _near_edge(points: np.ndarray, track: Track, margin: float = 2e-3) -> np.ndarray:
    """Points within ``margin`` of a box or ramp edge, where one ray's answer depends on rounding."""
    near = np.zeros(len(points), dtype=bool)
    for b in list(track.boxes) + list(track.ramps):
        ys = (b.y_min, b.y_max) if hasattr(b, "y_min") else (b.y_start, b.y_end)
        for edge in ys:
            near |= np.abs(points[:, 1] - edge) < margin
        for edge in (b.x_min, b.x_max):
            near |= np.abs(points[:, 0] - edge) < margin
    return near


def test_course_scan_equals_downward_rays_on_the_step_slope_and_stair():
    track = Track.load("course")
    model, _ = build_world(track)
    scanner = HeightScanner(track.ground_height)
    rng = np.random.default_rng(0)
    checked = 0
    for y in np.linspace(1.2, 7.2, 25):  # over the step, the slope and the stair
        pos = np.array([rng.uniform(4.6, 6.4), y, 0.3])
        rot = _yaw_rotation(rng.uniform(-math.pi, math.pi))
        pts = scanner.points(pos, rot)
        keep = ~_near_edge(pts, track)
        rays = _ray_heights(model, pts[keep])
        np.testing.assert_allclose(scanner.scan(pos, rot)[keep], pos[2] - NOMINAL_HEIGHT - rays, atol=1e-6)
        checked += int(np.sum(rays > 1e-3))
    assert checked > 100  # most readings were on raised ground, not the floor


def test_walk_terrain_scan_equals_downward_rays():
    env = WalkEnv(terrain="mix", n_terrains=3, observe_height_scan=True)
    for v in env.variants[1:]:  # a steps and a slopes variant
        scanner = v.scanner
        for y in np.linspace(-6.0, 6.0, 13):
            pos = np.array([0.3, y, 0.4])
            rot = _yaw_rotation(math.pi / 2 + 0.2)
            pts = scanner.points(pos, rot)
            keep = ~_near_edge(pts, v.track)
            np.testing.assert_allclose(
                scanner.scan(pos, rot)[keep], pos[2] - NOMINAL_HEIGHT - _ray_heights(v.model, pts[keep]), atol=1e-6
            )


def test_scan_points_follow_the_heading_and_ignore_roll_and_pitch():
    pattern = HeightScanPattern(forward=(0.0, 0.5), lateral=(0.2, -0.2))
    assert pattern.size == 4
    np.testing.assert_allclose(pattern.offsets(), [[0.0, 0.2], [0.5, 0.2], [0.0, -0.2], [0.5, -0.2]])
    scanner = HeightScanner(lambda x, y: np.zeros(np.shape(x)), pattern)
    pos = np.array([1.0, 2.0, NOMINAL_HEIGHT])
    north = _yaw_rotation(math.pi / 2)
    np.testing.assert_allclose(scanner.points(pos, north), [[0.8, 2.0], [0.8, 2.5], [1.2, 2.0], [1.2, 2.5]], atol=1e-12)
    pitched = north @ np.array([[math.cos(0.4), 0, math.sin(0.4)], [0, 1, 0], [-math.sin(0.4), 0, math.cos(0.4)]])
    np.testing.assert_allclose(scanner.points(pos, pitched), scanner.points(pos, north), atol=1e-12)
    np.testing.assert_allclose(scanner.scan(pos, north), 0.0)  # level ground at the nominal height
    riser = HeightScanner(lambda x, y: np.where(y > 2.3, 0.1, 0.0), pattern)
    np.testing.assert_allclose(riser.scan(pos, north), [0.0, -0.1, 0.0, -0.1])  # ground rising ahead reads negative


@pytest.mark.parametrize("bad", [dict(forward=()), dict(lateral=(float("nan"),)), dict(forward=(0.0, 9.0))])
def test_bad_pattern_is_refused(bad):
    with pytest.raises(ValueError, match="height scan"):
        HeightScanPattern(**bad)
    with pytest.raises(ValueError, match="height scan pattern"):
        HeightScanPattern.from_dict({"forward": [0.1]})


def test_walk_observes_the_scan_of_the_riser_ahead():
    env = WalkEnv(terrain="steps", n_terrains=1, observe_height_scan=True, residual=True)
    assert env.observation_space.shape == (observation_dim(True, height_scan=True),) == (64,)
    obs, _ = env.reset(seed=0)
    v = env._v
    first = v.ys[np.argmax(v.zs > 0)]  # the first riser north of the spawn
    # walk the dog's trunk (kinematically) to 0.3 m short of the riser, facing north
    d = env.data
    d.qpos[v.root_qpos : v.root_qpos + 3] = (0.0, first - 0.3, NOMINAL_HEIGHT)
    d.qpos[v.root_qpos + 3 : v.root_qpos + 7] = (math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4))
    mujoco.mj_forward(env.model, d)
    env._state = state = env._read_state()
    rise = float(v.zs[np.argmax(v.zs > 0)])
    forward = np.array(env.height_scan_pattern.forward)
    expected = np.where(forward > 0.3, -rise, 0.0)
    keep = np.abs(forward - 0.3) > 1e-6
    np.testing.assert_allclose(state.height_scan[:9][keep], expected[keep], atol=1e-9)
    np.testing.assert_allclose(state.height_scan[9:][keep], expected[keep], atol=1e-9)
    obs = env._observation()
    np.testing.assert_allclose(obs[-18:][:9][keep], HEIGHT_SCAN_SCALE * expected[keep], atol=1e-6)


class _ScanGait(ScriptedGait):
    """The scripted gait, recording the height scans it is given."""

    def __init__(self) -> None:
        super().__init__()
        self.height_scan_pattern = HeightScanPattern()
        self.scans: list[np.ndarray | None] = []

    def targets(self, command, state):
        self.scans.append(state.height_scan)
        return super().targets(command, state)


def test_parkour_and_simulate_fill_the_scan_for_a_gait_that_asks():
    import gymnasium as gym

    from awesomedog_gym.gait_sim import simulate

    gait = _ScanGait()
    env = gym.make("AwesomeDog/Parkour-v0", depth=False, gait=gait)
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.array([0.5, 0.0, 1.0], dtype=np.float32))
    assert len(gait.scans) == 20 and all(s is not None and s.shape == (18,) for s in gait.scans)
    assert np.all(np.abs(gait.scans[-1]) < 0.1)  # flat floor at the start, trunk near its nominal height
    plain = ScriptedGait()
    env2 = gym.make("AwesomeDog/Parkour-v0", depth=False, gait=plain)
    env2.reset(seed=0)
    assert env2.unwrapped._state.height_scan is None  # not read for a gait that does not ask

    track = Track.load("course")
    model, _ = build_world(track)
    sim_gait = _ScanGait()
    simulate(model, sim_gait, np.array([0.4, 0.0, 1.0]), 1.0, start_pose=(5.5, 1.2, math.pi / 2), track=track)
    assert sim_gait.scans and min(float(s.min()) for s in sim_gait.scans) < -0.03  # the step 0.54 m ahead is seen


def test_the_expert_refuses_a_scanning_gait_on_the_joint_env():
    import gymnasium as gym

    from awesomedog_gym.experts.expert_policy import ExpertPolicy

    env = gym.make("AwesomeDog/ParkourJoint-v0")
    with pytest.raises(ValueError, match="height scan.*Parkour-v0"):
        ExpertPolicy.for_env(env.unwrapped, gait=_ScanGait())
