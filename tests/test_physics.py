"""The shared physics and env base: one spawn, one divergence rule, one fall rule, one control
period and command limits, for Parkour-v0, ParkourJoint-v0, Walk-v0 and the gait harness."""

import copy
import math
import pickle

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import awesomedog_gym
from awesomedog_gym import physics as physics_module
from awesomedog_gym.control import (
    AMPLITUDE_RANGE,
    COMMAND_HIGH,
    COMMAND_LOW,
    CONTROL_DT,
    FRAME_SKIP,
    PHYSICS_TIMESTEP,
    SPEED_RANGE,
    TURN_RANGE,
    clip_command,
)
from awesomedog_gym.gait import ScriptedGait
from awesomedog_gym.gait_sim import flat_track, simulate
from awesomedog_gym.physics import FALL_HEIGHT, MAX_TILT_DEG, DogPhysics, has_fallen, yaw_of
from awesomedog_gym.robot import DEFAULT_POSE, NOMINAL_HEIGHT
from awesomedog_gym.world import build_world, robot_spec

ENVS = {
    "AwesomeDog/Parkour-v0": ({"depth": False}, np.array([0.5, 0.0, 1.0], dtype=np.float32)),
    "AwesomeDog/ParkourJoint-v0": ({"depth": False}, np.zeros(8, dtype=np.float32)),
    "AwesomeDog/Walk-v0": ({}, np.zeros(8, dtype=np.float32)),
}


@pytest.fixture(scope="module")
def flat():
    model, _ = build_world(flat_track())
    return model


def _rotation(roll: float, pitch: float) -> np.ndarray:
    """Body -> world rotation of a trunk rolled about x, then pitched about y (rad)."""
    cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    return ry @ rx


# ----------------------------------------------------------------------------- spawn
def test_spawn_stands_the_dog_level_at_rest_at_the_pose(flat):
    p = DogPhysics(flat)
    p.data.qvel[:] = 3.0
    p.spawn(1.5, -2.0, 0.7, ground=0.1, joint_pos=DEFAULT_POSE + 0.05)
    np.testing.assert_allclose(p.true_pose(), [1.5, -2.0, 0.1 + NOMINAL_HEIGHT, 0.7], atol=1e-12)
    assert not p.data.qvel.any()
    np.testing.assert_array_equal(p.data.qpos[p.reader.qpos_adr], DEFAULT_POSE + 0.05)
    np.testing.assert_array_equal(p.data.ctrl, DEFAULT_POSE)
    np.testing.assert_allclose(p.trunk_rotation()[2], [0.0, 0.0, 1.0], atol=1e-12)  # level


@pytest.mark.parametrize("env_id", list(ENVS))
def test_every_env_spawns_through_the_shared_spawn(env_id, monkeypatch):
    calls = []
    original = DogPhysics.spawn

    def spy(self, *args, **kwargs):
        calls.append(args)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(DogPhysics, "spawn", spy)
    kw, _ = ENVS[env_id]
    env = gym.make(env_id, **kw)
    _, info = env.reset(seed=3)
    assert len(calls) == 1
    x, y, yaw, ground = calls[0][:4]
    np.testing.assert_allclose(info["true_pose"], [x, y, ground + NOMINAL_HEIGHT, yaw], atol=1e-12)


def test_gait_sim_spawns_through_the_shared_spawn(flat, monkeypatch):
    calls = []
    original = DogPhysics.spawn
    monkeypatch.setattr(DogPhysics, "spawn", lambda self, *a, **k: (calls.append(a), original(self, *a, **k))[1])
    r = simulate(flat, ScriptedGait(), (0.0, 0.0, 1.0), 0.2, start_pose=(0.5, 1.0, 0.3), settle=0.0)
    assert calls == [(0.5, 1.0, 0.3, 0.0)]
    np.testing.assert_allclose(r.xyz[0], [0.5, 1.0, NOMINAL_HEIGHT], atol=1e-12)


# ----------------------------------------------------------------------------- divergence
@pytest.mark.parametrize("steps_before", [0, 3])
def test_divergence_is_reported_the_state_reset_and_the_clock_kept(flat, steps_before):
    p = DogPhysics(flat)
    p.spawn(0.0, 0.0, 0.0, 0.0)
    for _ in range(steps_before):
        assert not p.step(FRAME_SKIP)
    t = p.data.time
    p.data.qvel[:] = 1e12
    assert p.step(FRAME_SKIP)
    assert p.data.time == pytest.approx(t + FRAME_SKIP * flat.opt.timestep, abs=1e-12)
    assert np.isfinite(p.data.qpos).all() and np.isfinite(p.data.qvel).all()
    assert not p.step(FRAME_SKIP)  # the reset state steps on


def test_a_divergence_after_an_unchecked_one_is_still_seen(flat):
    """MuJoCo counts each reset as 1 again; warnings left by an unchecked step do not hide the next."""
    p = DogPhysics(flat)
    p.spawn(0.0, 0.0, 0.0, 0.0)
    p.data.qvel[:] = 1e12
    mujoco.mj_step(flat, p.data, nstep=FRAME_SKIP)  # unchecked: leaves MuJoCo's warning count at 1
    assert not p.step(FRAME_SKIP)
    p.data.qvel[:] = 1e12
    assert p.step(FRAME_SKIP)


def test_a_copied_physics_sees_its_own_divergences(flat):
    p = DogPhysics(flat)
    p.spawn(0.0, 0.0, 0.0, 0.0)
    for q in (pickle.loads(pickle.dumps(p)), copy.deepcopy(p)):
        q.data.qvel[:] = 1e12
        assert q.step(FRAME_SKIP)
    assert not p.step(FRAME_SKIP)  # the original was not touched


@pytest.mark.parametrize("env_id", list(ENVS))
def test_every_env_reports_a_divergence_in_the_first_step_and_later(env_id):
    kw, action = ENVS[env_id]
    env = gym.make(env_id, **kw)
    for before in (0, 3):
        env.reset(seed=0)
        for _ in range(before):
            env.step(action)
        t = env.unwrapped.data.time
        env.unwrapped.data.qvel[:] = 1e12
        obs, reward, terminated, _, info = env.step(action)
        assert info["physics_error"] and terminated
        assert info["sim_time"] == pytest.approx(t + env.unwrapped.dt, abs=1e-12)


# ----------------------------------------------------------------------------- fall rule
@pytest.mark.parametrize(
    "height, roll, pitch, fallen",
    [
        (FALL_HEIGHT + 0.001, 0.0, 0.0, False),
        (FALL_HEIGHT - 0.001, 0.0, 0.0, True),
        (NOMINAL_HEIGHT, math.radians(MAX_TILT_DEG - 1), 0.0, False),
        (NOMINAL_HEIGHT, math.radians(MAX_TILT_DEG + 1), 0.0, True),
        (NOMINAL_HEIGHT, 0.0, -math.radians(MAX_TILT_DEG + 1), True),
        (NOMINAL_HEIGHT, 0.9, 0.9, True),  # 67 degrees of tilt, under 1 rad about each axis
        (NOMINAL_HEIGHT, 0.6, 0.6, False),  # 48 degrees
    ],
)
def test_fall_rule(height, roll, pitch, fallen):
    assert has_fallen(height, _rotation(roll, pitch)) is fallen


@pytest.mark.parametrize("env_id", list(ENVS))
def test_every_env_ends_the_episode_by_the_shared_fall_rule(env_id, monkeypatch):
    kw, action = ENVS[env_id]
    env = gym.make(env_id, **kw)
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(action)
    assert not terminated and not info["fallen"]
    monkeypatch.setattr(physics_module, "has_fallen", lambda height, rotation, fall_height=FALL_HEIGHT: True)
    _, _, terminated, _, info = env.step(action)
    assert terminated and info["fallen"]


def test_gait_sim_uses_the_shared_fall_rule(flat, monkeypatch):
    assert not simulate(flat, ScriptedGait(), (0.3, 0.0, 1.0), 0.5).fell
    monkeypatch.setattr(physics_module, "has_fallen", lambda height, rotation, fall_height=FALL_HEIGHT: True)
    r = simulate(flat, ScriptedGait(), (0.3, 0.0, 1.0), 0.5)
    assert r.fell and r.fall_time == pytest.approx(CONTROL_DT) and len(r.time) == 2


# ----------------------------------------------------------------------------- pose, rate, commands
def test_true_pose_yaw_matches_the_quaternion():
    for yaw in (-3.0, -1.0, 0.0, 0.4, 2.9):
        assert yaw_of(np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])) == pytest.approx(yaw)


def test_one_control_period():
    assert FRAME_SKIP * PHYSICS_TIMESTEP == pytest.approx(CONTROL_DT)
    assert robot_spec().compile().opt.timestep == PHYSICS_TIMESTEP  # robot.xml's timestep
    for env_id, (kw, _) in ENVS.items():
        assert gym.make(env_id, **kw).unwrapped.dt == pytest.approx(CONTROL_DT), env_id


def test_parkour_action_box_is_what_the_gait_accepts():
    env = gym.make("AwesomeDog/Parkour-v0", depth=False)
    np.testing.assert_array_equal(env.action_space.low, COMMAND_LOW)
    np.testing.assert_array_equal(env.action_space.high, COMMAND_HIGH)
    np.testing.assert_array_equal(COMMAND_LOW, np.float32([SPEED_RANGE[0], TURN_RANGE[0], AMPLITUDE_RANGE[0]]))
    np.testing.assert_array_equal(COMMAND_HIGH, np.float32([SPEED_RANGE[1], TURN_RANGE[1], AMPLITUDE_RANGE[1]]))
    for corner in (COMMAND_LOW, COMMAND_HIGH):  # the gait leaves every command of the box as it is
        np.testing.assert_allclose(clip_command(corner), corner, rtol=1e-7)


def test_amplitude_beyond_the_box_walks_as_the_box_edge():
    """Amplitude 2.0 (once inside the box) and 1.6 (its edge now, the gait's limit) walk the same."""
    runs = []
    for amp in (AMPLITUDE_RANGE[1], 2.0):
        env = gym.make("AwesomeDog/Parkour-v0", depth=False)
        obs, _ = env.reset(seed=1)
        for _ in range(30):
            obs, *_ = env.step(np.array([0.6, 1.0, amp], dtype=np.float32))
        runs.append((env.unwrapped.data.qpos.copy(), obs["proprio"]))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])  # the previous action is read clipped, too


def test_walk_is_registered_once_in_the_package():
    spec = gym.spec(awesomedog_gym.WALK_ENV_ID)
    assert spec.entry_point == "awesomedog_gym.envs.walk:WalkEnv"
    assert spec.max_episode_steps == awesomedog_gym.WALK_LIMIT_STEPS
    from awesomedog_gym.envs.walk import register_walk

    with pytest.warns(DeprecationWarning, match="register_walk"):
        register_walk()
    assert gym.spec(awesomedog_gym.WALK_ENV_ID) is spec
