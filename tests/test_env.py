"""The Gymnasium environments: spaces, API checks, bad input, seeding, physics errors,
cone hits, the finish line, falls against the local ground, rendering, pickling."""

import math
import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import awesomedog_gym  # noqa: F401  (registers the envs)
from awesomedog_gym.envs.parkour_joint import joint_action_from_targets
from awesomedog_gym.observation import STATE_DIM
from awesomedog_gym.robot import NOMINAL_HEIGHT
from awesomedog_gym.track import TrackError

ENV_IDS = ["AwesomeDog/Parkour-v0", "AwesomeDog/ParkourJoint-v0"]


def _make(env_id="AwesomeDog/ParkourJoint-v0", **kw):
    kw.setdefault("depth", False)
    return gym.make(env_id, **kw)


def _teleport(env, x, y, yaw, z=None, vel=(0.0, 0.0)):
    """Put the trunk at (x, y) facing yaw with a horizontal velocity (m/s)."""
    import mujoco

    u = env.unwrapped
    q = u.data.qpos
    q[0:3] = (x, y, NOMINAL_HEIGHT + float(u.track.ground_height(x, y)) if z is None else z)
    q[3:7] = (math.cos(yaw / 2), 0, 0, math.sin(yaw / 2))
    u.data.qvel[:] = 0
    u.data.qvel[0:2] = vel
    mujoco.mj_forward(u.model, u.data)
    u._prev_xy = q[0:2].copy()
    u._progress = u.progress_tracker.project(q[0:2])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_check_env(env_id):
    env = gym.make(env_id, depth=(40, 30))
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_check_env(env_id):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make(env_id, depth=(40, 30))
    sb3_checker.check_env(env.unwrapped, warn=False)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_spaces(env_id):
    env = gym.make(env_id, depth=(80, 60))
    obs, info = env.reset(seed=1)
    n_act = env.action_space.shape[0]
    assert n_act == (3 if env_id.endswith("Parkour-v0") else 8)
    assert obs["proprio"].shape == (STATE_DIM + n_act,)
    assert obs["depth"].shape == (60, 80) and obs["depth"].dtype == np.float32
    assert obs["pose"] == pytest.approx([-0.02, -0.72, NOMINAL_HEIGHT, math.pi / 2], abs=1e-5)
    for key in ("lap_time", "finished", "cones_hit", "fallen", "progress", "distance_to_finish"):
        assert key in info
    assert 18.5 < info["distance_to_finish"] < 21.0
    assert "depth" not in _make(env_id).reset(seed=0)[0]


@pytest.mark.parametrize("bad", [[np.nan, 0, 1], [0, np.inf, 1], [0, 0]])
def test_bad_actions_raise_value_error(bad):
    env = _make("AwesomeDog/Parkour-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite|shape"):
        env.step(np.array(bad, dtype=float))


def test_out_of_box_actions_are_clipped():
    env = _make()
    env.reset(seed=0)
    obs, *_ = env.step(np.full(8, 5.0))
    assert np.all(obs["proprio"][STATE_DIM:] == 1.0)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"start_jitter": (float("nan"), 0.0)}, r"start_jitter\[0\] must be a finite number"),
        ({"start_jitter": (0.1, -0.2)}, r"start_jitter\[1\] must be >= 0"),
        ({"start_jitter": 0.1}, "start_jitter must be a pair of numbers"),
        ({"odometry_noise": -1.0}, "odometry_noise must be >= 0"),
        ({"odometry_noise": float("nan")}, "odometry_noise must be a finite number"),
        ({"odometry_yaw_noise": float("inf")}, "odometry_yaw_noise must be a finite number"),
        ({"odometry_z_noise": -0.01}, "odometry_z_noise must be >= 0"),
        ({"reset_noise_scale": -0.1}, "reset_noise_scale must be >= 0"),
        ({"frame_skip": 0}, "frame_skip must be >= 1"),
        ({"depth_every": 1.5}, "depth_every must be a whole number"),
        ({"depth": (0, 40)}, r"depth\[0\] must be >= 1"),
        ({"fall_height": "low"}, "fall_height must be a number"),
        ({"cone_hit_weight": float("nan")}, "cone_hit_weight must be a finite number"),
        ({"timestep": float("nan")}, "timestep must be within"),
        ({"width": 0}, "width must be >= 1"),
        ({"height": 5000}, "height must be <= 1080"),
        ({"camera_name": "nope"}, "camera_name 'nope' is not a camera of the model"),
        ({"render_mode": "rgb"}, "render_mode must be one of"),
    ],
)
def test_meaningless_keywords_are_refused_by_name(kwargs, match):
    """One ValueError naming the keyword (not numpy's OverflowError from a NaN jitter at reset, nor a later crash)."""
    with pytest.raises(ValueError, match=match):
        _make("AwesomeDog/Parkour-v0", **kwargs)


@pytest.mark.parametrize(
    "scale, match", [(0.0, "action_scale must be > 0"), (float("nan"), "action_scale must be a finite number")]
)
def test_action_scale_of_the_joint_env_is_checked(scale, match):
    with pytest.raises(ValueError, match=match):
        _make("AwesomeDog/ParkourJoint-v0", action_scale=scale)


def test_unknown_track_lists_the_known_ones():
    with pytest.raises(TrackError, match="course"):
        _make(track="moon")


def test_seeding_gives_bit_identical_observations():
    def rollout(seed):
        env = _make(depth=(40, 30), odometry_noise=0.03, start_jitter=(0.1, math.radians(10)), reset_noise_scale=0.05)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        rng = np.random.default_rng(7)
        for _ in range(30):
            obs, *_ = env.step(rng.uniform(-0.3, 0.3, 8))
            out.append(obs)
        return out

    a, b, c = rollout(3), rollout(3), rollout(4)
    for oa, ob in zip(a, b):
        for key in oa:
            assert np.array_equal(oa[key], ob[key])
    assert not np.array_equal(a[0]["pose"], c[0]["pose"])


def test_odometry_noise_drifts_with_distance():
    env = _make(odometry_noise=0.03)
    env.reset(seed=0)
    _teleport(env, 5.5, 0.8, math.pi / 2, vel=(0.0, 1.0))
    for _ in range(60):
        obs, _, terminated, _, info = env.step(np.zeros(8))
    err = np.linalg.norm(obs["pose"][:2] - info["true_pose"][:2])
    assert 0.0 < err < 0.05


def test_odometry_z_noise_drifts_the_height_with_distance_and_is_off_by_default():
    """With ``odometry_z_noise`` the pose's z drifts, by at most that many metres per metre; without
    it z is the true one, also under x-y drift."""
    env = _make(odometry_noise=0.03, odometry_z_noise=0.03)
    env.reset(seed=0)
    _teleport(env, 5.5, 0.8, math.pi / 2, vel=(0.0, 1.0))
    previous, travelled = env.unwrapped.physics.trunk_xy().copy(), 0.0
    for _ in range(60):
        obs, _, terminated, _, info = env.step(np.zeros(8))
        travelled += float(np.linalg.norm(info["true_pose"][:2] - previous))  # the path, as the drift counts it
        previous = info["true_pose"][:2]
    err = abs(float(obs["pose"][2]) - info["true_pose"][2])
    assert 0.0 < err <= 0.03 * travelled + 1e-6
    flat = _make(odometry_noise=0.03)
    flat.reset(seed=0)
    _teleport(flat, 5.5, 0.8, math.pi / 2, vel=(0.0, 1.0))
    for _ in range(60):
        obs, _, terminated, _, info = flat.step(np.zeros(8))
    assert float(obs["pose"][2]) == np.float32(info["true_pose"][2])


def test_physics_error_ends_the_episode_and_reset_recovers():
    env = _make()
    env.reset(seed=0)
    env.step(np.zeros(8))
    env.unwrapped.data.qvel[:] = 1e12
    obs, reward, terminated, truncated, info = env.step(np.zeros(8))
    assert info["physics_error"] and terminated
    assert all(np.all(np.isfinite(v)) for v in obs.values())
    obs, info = env.reset(seed=0)
    obs, _, terminated, _, info = env.step(np.zeros(8))
    assert not info["physics_error"] and not terminated


def _touches_cone(env, index):
    """Whether a robot geom touches cone ``index`` now, read from MuJoCo's contact list (not the env's bookkeeping)."""
    u = env.unwrapped
    cone, robot = u.ids.cone_geoms[index], set(u.ids.robot_geoms.tolist())
    return any((a == cone and b in robot) or (b == cone and a in robot) for a, b in u.data.contact.geom[: u.data.ncon])


def test_sliding_into_a_cone_counts_it_once():
    """A cone touched over many steps is one hit and one penalty (``cone_hit_weight``), not one per contact step."""
    env = _make(cone_hit_weight=2.5)
    env.reset(seed=0)
    cone = env.unwrapped.track.cones[0]  # (-0.75, -0.26), start corridor, west edge
    # Facing -x, the right legs swing in the plane 0.165 m north of the trunk: put the cone in it.
    _teleport(env, cone[0] + 0.30, cone[1] - 0.165, math.pi, vel=(-2.0, 0.0))
    assert env.step(np.zeros(8))[4]["cones_hit"] == 0  # not touching yet
    hits, penalties, touching = [], [], []
    for _ in range(40):
        _, reward, terminated, _, info = env.step(np.zeros(8))
        hits.append(info["cones_hit"])
        penalties.append(info["reward_cones"])
        touching.append(_touches_cone(env, 0))
    assert sum(touching) >= 10  # in contact for many steps...
    assert hits[-1] == 1 and max(hits) == 1
    assert sum(penalties) == pytest.approx(-2.5)  # ...penalised once
    assert penalties[touching.index(True)] == pytest.approx(-2.5)  # on the step of the first touch
    assert env.unwrapped.cones_hit_mask[0]


def test_a_touch_by_a_rear_leg_counts_on_its_first_contact():
    """Walking backwards into a cone behind the left rear leg: the shank touches it with the trunk centre about
    0.33 m from the cone's axis (beyond the trunk's own reach), and that step counts the hit."""
    env = _make()
    env.reset(seed=0)
    cone = env.unwrapped.track.cones[0]
    _teleport(env, cone[0] + 0.38, cone[1] - 0.165, 0.0, vel=(-1.5, 0.0))  # facing +x: the left legs 0.165 m north
    for _ in range(25):
        _, _, _, _, info = env.step(np.zeros(8))
        if _touches_cone(env, 0):
            break
    else:
        pytest.fail("the rear leg never touched the cone")
    assert math.dist(info["true_pose"][:2], cone[:2]) > 0.31
    assert info["cones_hit"] == 1 and info["reward_cones"] == -1.0


def test_episode_result_names_the_cones_hit():
    """The lap's result lists where the hit cones stand (world x, y, m); a clean lap lists none."""
    from awesomedog_gym.metrics import run_episode

    class Still:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.zeros(8), None

    env = _make(max_episode_steps=40)
    cone = env.unwrapped.track.cones[0]
    assert "cones_hit_xy" not in run_episode(env, Still(), seed=0).extra

    def slide_into_cone(obs, action, info):
        if info["sim_time"] < 0.03:  # after the first step: as in the test above
            _teleport(env, cone[0] + 0.30, cone[1] - 0.165, math.pi, vel=(-2.0, 0.0))

    result = run_episode(env, Still(), seed=0, on_step=slide_into_cone)
    assert result.cones_hit == 1
    assert result.extra["cones_hit_xy"] == [[pytest.approx(cone[0], abs=1e-3), pytest.approx(cone[1], abs=1e-3)]]


def test_crossing_the_finish_line_finishes_and_stops_the_clock():
    env = _make()
    env.reset(seed=0)
    _teleport(env, 2.47, 9.4, math.pi / 2, vel=(0.0, 2.5))
    for _ in range(50):
        _, reward, terminated, _, info = env.step(np.zeros(8))
        if terminated:
            break
    assert info["finished"] and terminated and not info["fallen"]
    assert 0 < info["lap_time"] <= info["sim_time"]
    assert info["distance_to_finish"] == pytest.approx(0.0, abs=0.15)


def test_crossing_the_finish_line_off_the_course_does_not_finish():
    """A dog that reaches the finish line without having walked the course (its progress along the
    centre line still at the start, as after a way round the outside of the cones) has not finished."""
    env = _make()
    env.reset(seed=0)
    _teleport(env, 2.47, 9.4, math.pi / 2, vel=(0.0, 2.5))  # the finishing test's run-in ...
    u = env.unwrapped
    u._progress = u.progress_tracker.project(np.array([-0.02, -0.72]))  # ... but with the spawn's progress
    crossed = False
    for _ in range(8):  # it crosses y = 9.5 within 3 steps (before the flung dog falls, about step 12)
        prev = u.true_pose()[:2]
        _, _, terminated, _, info = env.step(np.zeros(8))
        crossed = crossed or u.track.finish.crossed(prev, info["true_pose"][:2])
        assert not terminated and not info["finished"]
    assert crossed
    assert info["distance_to_finish"] > 10.0


def test_fall_is_measured_against_the_local_ground():
    env = _make()
    env.reset(seed=0)
    _teleport(env, 5.5, 6.2, math.pi / 2)  # standing on the stair's upper tier (0.094 m)
    for _ in range(10):
        _, _, terminated, _, info = env.step(np.zeros(8))
    assert not info["fallen"] and not terminated
    # Legs folded, trunk 0.184 m above z = 0: fine over the floor, collapsed on the upper tier.
    folded = np.tile([1.2, -2.6], 4)
    for (x, y), should_fall in (((5.5, 1.0), False), ((5.5, 6.2), True)):
        env.reset(seed=0)
        _teleport(env, x, y, math.pi / 2, z=0.184)
        env.unwrapped.data.qpos[7:15] = folded
        _, reward, terminated, _, info = env.step(joint_action_from_targets(folded))
        assert info["fallen"] == should_fall and terminated == should_fall
        assert (info["reward_fall"] < 0) == should_fall


def test_progress_reward_follows_the_centre_line():
    env = _make("AwesomeDog/Parkour-v0")
    env.reset(seed=0)
    total = 0.0
    for _ in range(100):  # 2 s walking north up the start corridor (it turns east at y = 1.77)
        _, reward, _, _, info = env.step(np.array([1.0, 0.0, 1.0]))
        total += info["reward_progress"]
    walked = info["true_pose"][1] - (-0.72)
    assert walked > 0.5
    assert total == pytest.approx(walked, abs=0.1) and info["progress"] == pytest.approx(total, abs=1e-9)
    assert info["reward_cones"] == 0 and info["reward_fall"] == 0


def test_depth_every_repeats_the_image_in_between():
    env = _make(depth=(40, 30), depth_every=5)
    env.reset(seed=0)
    _teleport(env, 5.5, 0.8, math.pi / 2, vel=(0.0, 1.0))
    frames = [env.step(np.zeros(8))[0]["depth"] for _ in range(10)]
    assert np.array_equal(frames[0], frames[3])
    assert not np.array_equal(frames[3], frames[4])  # a new cast at step 5


def test_render_rgb_and_depth_and_pickle_before_render():
    env = _make(render_mode="rgb_array", width=160, height=120)
    env.reset(seed=0)
    clone = pickle.loads(pickle.dumps(env.unwrapped))
    assert clone.reset(seed=0)[0]["pose"] == pytest.approx(env.reset(seed=0)[0]["pose"])
    img = env.render()
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8 and img.std() > 5
    denv = _make(render_mode="depth_array", width=160, height=120)
    denv.reset(seed=0)
    d = denv.render()
    assert d.shape == (120, 160) and np.all(np.isfinite(d))


def test_registered_lap_limit():
    env = gym.make("AwesomeDog/Parkour-v0", depth=False)
    assert env.spec.max_episode_steps * env.unwrapped.dt == pytest.approx(180.0)


def test_command_slew_limits_how_fast_speed_and_turn_change_and_proprio_reads_what_the_gait_got():
    import gymnasium as gym

    from awesomedog_gym.control import CONTROL_DT

    env = gym.make("AwesomeDog/Parkour-v0", depth=False, command_slew=(2.0, 15.0))
    obs, _ = env.reset(seed=0)
    sent = []
    for action in ([1.0, 6.0, 1.4], [1.0, 6.0, 1.4], [1.0, -6.0, 1.0]):
        obs, *_ = env.step(np.array(action, dtype=np.float32))
        sent.append(obs["proprio"][-3:].astype(float))
    dv, dturn = 2.0 * CONTROL_DT, 15.0 * CONTROL_DT
    np.testing.assert_allclose(sent, [[dv, dturn, 1.4], [2 * dv, 2 * dturn, 1.4], [3 * dv, dturn, 1.0]], atol=1e-6)
    env.close()
    free = gym.make("AwesomeDog/Parkour-v0", depth=False)
    free.reset(seed=0)
    obs, *_ = free.step(np.array([1.0, 6.0, 1.4], dtype=np.float32))
    np.testing.assert_allclose(obs["proprio"][-3:], [1.0, 6.0, 1.4])  # off by default: the action as sent
    free.close()


@pytest.mark.parametrize("bad", [(0.0, 15.0), (2.0,), "fast"])
def test_a_meaningless_command_slew_is_named(bad):
    import gymnasium as gym

    from awesomedog_gym.errors import UsageError

    with pytest.raises(UsageError, match="command_slew"):
        gym.make("AwesomeDog/Parkour-v0", depth=False, command_slew=bad)
