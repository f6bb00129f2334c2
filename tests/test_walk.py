"""AwesomeDog/Walk-v0: residual zero action == the scripted gait bit for bit, API checks in both
modes, observation layout, seeding across modes, terrain, domain randomisation, rewards, bad input."""

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from awesomedog_gym.envs.walk import WALK_ENV_ID, WalkEnv, build_observation, make_terrain, observation_dim
from awesomedog_gym.gait import ScriptedGait
from awesomedog_gym.robot import DEFAULT_POSE


def test_residual_zero_action_is_the_scripted_gait_bit_for_bit():
    env = WalkEnv(terrain="steps", residual=True, command_interval=0.5, n_terrains=2)
    obs, info = env.reset(seed=3)
    model, v = env.model, env._v
    # An identical sim driven by a fresh ScriptedGait directly, from the same initial state.
    data = mujoco.MjData(model)
    data.qpos[:] = env.data.qpos
    data.qvel[:] = env.data.qvel
    data.ctrl[:] = env.data.ctrl
    mujoco.mj_forward(model, data)
    gait = ScriptedGait()
    commands = [info["command"]]
    qpos_env = []
    for _ in range(150):
        obs, _, terminated, truncated, info = env.step(np.zeros(8, dtype=np.float32))
        qpos_env.append(env.data.qpos.copy())
        commands.append(info["next_command"])
        assert not terminated
    assert len({tuple(c) for c in commands}) > 3  # the command changed along the way
    for k in range(150):
        state = v.reader.read(data, v.ground(float(data.qpos[1])))
        data.ctrl[:] = gait.targets(commands[k], state)  # as Parkour-v0 does: MuJoCo clamps to ctrlrange
        mujoco.mj_step(model, data, nstep=env.frame_skip)
        np.testing.assert_array_equal(data.qpos, qpos_env[k], err_msg=f"diverged at step {k}")


@pytest.mark.parametrize(
    "residual, contacts, scan, yaw_cycle",
    [
        (False, False, False, False),
        (True, False, False, False),
        (True, True, False, False),
        (False, False, True, False),
        (True, True, True, True),
        (False, False, False, True),
    ],
)
def test_gymnasium_check_env(residual, contacts, scan, yaw_cycle):
    check_env(
        WalkEnv(
            terrain="mix",
            residual=residual,
            n_terrains=3,
            observe_foot_contact=contacts,
            observe_height_scan=scan,
            observe_yaw_rate_cycle=yaw_cycle,
        ),
        skip_render_check=True,
    )


@pytest.mark.parametrize("residual", [False, True])
def test_sb3_check_env(residual):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    sb3_checker.check_env(WalkEnv(terrain="steps", residual=residual, n_terrains=2), warn=False)


def test_registered_and_spaces():
    env = gym.make(WALK_ENV_ID)
    assert env.spec.max_episode_steps == 1000
    obs, info = env.reset(seed=0)
    assert obs.shape == (38,) == env.observation_space.shape and obs.dtype == np.float32
    assert env.action_space.shape == (8,)
    res = gym.make(WALK_ENV_ID, residual=True)
    assert res.reset(seed=0)[0].shape == (observation_dim(True),) == (46,)


def test_observation_is_build_observation_of_the_state():
    env = WalkEnv(terrain="flat")
    obs, info = env.reset(seed=1)
    for _ in range(5):
        obs, *_, info = env.step(np.full(8, 0.1, dtype=np.float32))
    expected = build_observation(env._state, env.command, env._phase(), np.full(8, 0.1, dtype=np.float32))
    np.testing.assert_array_equal(obs, expected)
    assert obs[0:8] == pytest.approx(env._state.joint_pos - DEFAULT_POSE, abs=1e-6)
    assert obs[28] ** 2 + obs[29] ** 2 == pytest.approx(1.0, abs=1e-6)  # phase clock on the unit circle


def test_foot_contact_observation_appends_the_touch_flags():
    plain = WalkEnv(terrain="steps", residual=True, n_terrains=2)
    feel = WalkEnv(terrain="steps", residual=True, n_terrains=2, observe_foot_contact=True)
    assert feel.observation_space.shape == (observation_dim(True, foot_contact=True),) == (50,)
    a, _ = plain.reset(seed=3)
    b, _ = feel.reset(seed=3)
    flags = []
    for _ in range(40):
        np.testing.assert_array_equal(b[:46], a)  # the same episode, four more numbers
        np.testing.assert_array_equal(b[46:], feel._state.foot_contact.astype(np.float32))
        flags.append(b[46:])
        action = np.full(8, 0.3, dtype=np.float32)
        a, *_ = plain.step(action)
        b, *_ = feel.step(action)
    flags = np.array(flags)
    assert flags.min() == 0.0 and flags.max() == 1.0 and (flags.std(axis=0) > 0).all()  # every foot lifts and lands


def test_period_mean_averages_the_last_n_values_and_all_of_them_before():
    from awesomedog_gym.envs.walk import PeriodMean

    mean = PeriodMean(3)
    assert [mean.push(v) for v in (3.0, 1.0, 2.0, 6.0, 10.0)] == pytest.approx([3.0, 2.0, 2.0, 3.0, 6.0])
    mean.reset()
    assert mean.push(-1.0) == -1.0  # nothing of before the reset is left
    with pytest.raises(ValueError, match="n >= 1"):
        PeriodMean(0)


def test_yaw_rate_cycle_observation_is_the_period_mean_of_the_yaw_rate_read():
    """The appended field is 0.25 x the mean body yaw rate the policy read over the last gait period,
    with domain randomisation's sensor noise (what the policy reads), the rest as without it."""
    kwargs = dict(terrain="flat", residual=True, p_zero_turn=0.0, command_interval=1.0, domain_randomization=True)
    plain, seeing = WalkEnv(**kwargs), WalkEnv(**kwargs, observe_yaw_rate_cycle=True)
    assert seeing.observation_space.shape == (observation_dim(True, yaw_rate_cycle=True),) == (47,)
    a, _ = plain.reset(seed=5)
    b, _ = seeing.reset(seed=5)
    read = []
    for k in range(80):
        read.append(float(seeing._state.ang_vel[2]))
        np.testing.assert_array_equal(b[:46], a)  # the same episode, one more number
        window = read[-seeing.cycle_steps :]
        assert b[46] == pytest.approx(0.25 * np.mean(window), abs=1e-6), f"step {k}"
        action = np.full(8, 0.2, dtype=np.float32)
        a, *_ = plain.step(action)
        b, *_ = seeing.step(action)
    assert len(read) > seeing.cycle_steps > 1
    assert abs(b[46]) > 0.0 and abs(b[46]) < 0.25 * np.abs(read).max()  # a mean: smoother than the readings


def _clearance_penalty(amplitude: float, weight: float = 1.0) -> float:
    env = WalkEnv(
        terrain="flat",
        residual=True,
        foot_clearance_weight=weight,
        speed_range=(0.5, 0.5),
        turn_range=(0.0, 0.0),
        p_zero_speed=0.0,
        amplitude_range=(amplitude, amplitude),
    )
    env.reset(seed=2)
    terms = [env.step(np.zeros(8, dtype=np.float32))[4]["reward_foot_clearance"] for _ in range(100)]
    return -float(np.mean(terms))


def test_foot_clearance_penalises_low_swinging_feet():
    low, high = _clearance_penalty(1.0), _clearance_penalty(1.3)  # the scripted swing apex grows with the amplitude
    assert 0.0 < high < 0.8 * low
    assert _clearance_penalty(1.0, weight=3.0) == pytest.approx(3.0 * low)
    assert _clearance_penalty(1.0, weight=0.0) == 0.0
    with pytest.raises(ValueError, match="foot_clearance_height must be a finite height >= 0"):
        WalkEnv(foot_clearance_height=-0.1)


def test_same_seed_same_commands_and_terrain_in_both_modes():
    a = WalkEnv(terrain="mix", n_terrains=6)
    b = WalkEnv(terrain="mix", n_terrains=6, residual=True)
    for seed in (0, 5, 9):
        _, ia = a.reset(seed=seed)
        _, ib = b.reset(seed=seed)
        assert ia["terrain_index"] == ib["terrain_index"]
        np.testing.assert_array_equal(ia["command"], ib["command"])
        for _ in range(250):  # past the first command change (4 s = 200 steps)
            _, _, ta, _, ia = a.step(np.zeros(8))
            _, _, tb, _, ib = b.step(np.zeros(8))
            if ta or tb:
                break
            np.testing.assert_array_equal(ia["next_command"], ib["next_command"])


def test_terrain_profile_matches_track_heights():
    rng = np.random.default_rng(0)
    for kind in ("steps", "slopes"):
        track, ys, zs = make_terrain(kind, rng)
        assert track.boxes or track.ramps
        y = rng.uniform(-14, 26, 400)
        # away from the vertical faces of steps the profile and the track agree
        faces = np.array([b.y_min for b in track.boxes] + [b.y_max for b in track.boxes])
        keep = np.min(np.abs(y[:, None] - faces[None, :]), axis=1) > 0.01 if len(faces) else np.ones_like(y, bool)
        np.testing.assert_allclose(np.interp(y[keep], ys, zs), track.ground_height(0.0, y[keep]), atol=1e-9)
    steps, _, _ = make_terrain("steps", np.random.default_rng(1))
    heights = sorted({0.0, *[b.height for b in steps.boxes]})
    assert max(heights) <= 0.3 + 1e-9
    slopes, _, _ = make_terrain("slopes", np.random.default_rng(2))
    assert max(abs(math.degrees(r.angle)) for r in slopes.ramps) <= 10.0 + 1e-6


def test_rewards_info_and_tracking_errors():
    env = WalkEnv(terrain="flat", residual=True)
    env.reset(seed=2)
    _, reward, _, _, info = env.step(np.zeros(8))
    terms = [k for k in info if k.startswith("reward_")]
    assert set(terms) == {
        f"reward_{t}"
        for t in (
            "tracking_lin",
            "tracking_yaw",
            "orientation",
            "action_rate",
            "energy",
            "foot_slip",
            "fall",
            "speed_error",
            "yaw_rate_error",
            "yaw_rate_error_cycle",
            "yaw_rate_shortfall_cycle",
            "foot_clearance",
        )
    }
    assert reward == pytest.approx(sum(info[t] for t in terms))
    assert info["speed_error"] == pytest.approx(abs(info["v_x"] - info["command"][0]))
    assert info["yaw_rate_error"] >= 0 and 0 < info["reward_tracking_lin"] <= 1.0
    assert info["reward_speed_error"] == info["reward_foot_clearance"] == 0.0  # off by default


def test_linear_error_terms_equal_the_weighted_tracking_errors():
    env = WalkEnv(terrain="flat", residual=True, speed_error_weight=2.0, yaw_rate_error_weight=0.5)
    env.reset(seed=3)
    for _ in range(20):
        _, reward, _, _, info = env.step(np.zeros(8))
    assert info["speed_error"] > 0
    assert info["reward_speed_error"] == pytest.approx(-2.0 * info["speed_error"])
    assert info["reward_yaw_rate_error"] == pytest.approx(-0.5 * info["yaw_rate_error"])
    assert reward == pytest.approx(sum(v for k, v in info.items() if k.startswith("reward_")))


def test_cycle_yaw_error_is_the_error_of_the_yaw_rate_averaged_over_the_last_gait_period():
    env = WalkEnv(terrain="flat", residual=True, yaw_rate_error_cycle_weight=0.7, p_zero_turn=0.0)
    env.reset(seed=4)
    period = env.cycle_steps
    assert period == round(env.phase_period / env.dt) == 20  # 0.4 s trot at 50 Hz
    rates, infos = [], []
    for _ in range(period + 15):  # well inside the first 4 s command
        _, reward, _, _, info = env.step(np.zeros(8))
        rates.append(info["yaw_rate"])
        infos.append(info)
    w_cmd = -infos[-1]["command"][1] * env.yaw_rate_per_turn
    assert w_cmd != 0.0
    for k in (3, period - 1, period + 14):  # before one period: the mean since reset
        window = rates[max(0, k + 1 - period) : k + 1]
        assert infos[k]["yaw_rate_error_cycle"] == pytest.approx(abs(np.mean(window) - w_cmd))
        assert infos[k]["reward_yaw_rate_error_cycle"] == pytest.approx(-0.7 * infos[k]["yaw_rate_error_cycle"])
    # the trot's yaw rate swings within the stride: the averaged error is the smaller one
    late = infos[period:]
    assert np.mean([i["yaw_rate_error_cycle"] for i in late]) < np.mean([i["yaw_rate_error"] for i in late])
    assert reward == pytest.approx(sum(v for k, v in infos[-1].items() if k.startswith("reward_")))


@pytest.mark.parametrize(
    "bad",
    [
        {"speed_error_weight": -1.0},
        {"fall_weight": float("nan")},
        {"tracking_lateral_factor": -0.5},
        {"tracking_lateral_factor": float("inf")},
    ],
)
def test_bad_reward_weights_are_rejected(bad):
    name = next(iter(bad))
    with pytest.raises(ValueError, match=name.removesuffix("_weight")):
        WalkEnv(terrain="flat", **bad)


def test_fall_terminates():
    env = WalkEnv(terrain="flat")
    env.reset(seed=0)
    q = env.data.qpos
    q[3:7] = (math.cos(math.pi / 4), math.sin(math.pi / 4), 0, 0)  # rolled 90 degrees
    mujoco.mj_forward(env.model, env.data)
    _, reward, terminated, _, info = env.step(np.zeros(8))
    assert terminated and info["fallen"] and info["reward_fall"] == -2.0


def test_domain_randomization_within_ranges():
    env = WalkEnv(terrain="flat", domain_randomization={"friction": (0.5, 0.6), "kp": (1.2, 1.3), "mass": (0.9, 0.95)})
    v = env._v
    kp0, m0 = v.nominal.kp.copy(), v.nominal.mass
    seen = []
    for s in range(4):
        env.reset(seed=s)
        kp = env.model.actuator_gainprm[0, 0] / kp0[0]
        assert 1.2 <= kp <= 1.3 and env.model.actuator_biasprm[0, 1] == pytest.approx(-env.model.actuator_gainprm[0, 0])
        assert 0.9 <= env.model.body_mass[v.ids.trunk_body] / m0 <= 0.95
        assert 0.5 <= env.model.geom_friction[v.nominal.terrain_geoms[0], 0] / v.nominal.friction[0] <= 0.6
        seen.append(kp)
    assert len(set(seen)) == 4
    # sensor noise: the same seed and action give a different observation than without noise
    clean = WalkEnv(terrain="flat")
    assert not np.allclose(env.reset(seed=0)[0][:8], clean.reset(seed=0)[0][:8])
    # off again: nominal values restored
    plain = WalkEnv(terrain="flat", domain_randomization=False)
    plain.reset(seed=0)
    assert plain.model.actuator_gainprm[0, 0] == pytest.approx(kp0[0])


def test_sensor_noise_reaches_the_observation_not_the_reward():
    """The reward reads the true state; only what the policy sees is noisy (the step shares one read of the state)."""
    ranges = {"friction": (0.8, 1.2), "mass": (0.9, 1.1), "kp": (0.9, 1.1)}
    noisy = WalkEnv(terrain="steps", domain_randomization={**ranges, "sensor_noise": 1.0})
    clean = WalkEnv(terrain="steps", domain_randomization={**ranges, "sensor_noise": 0.0})
    noisy.reset(seed=4)
    clean.reset(seed=4)
    actions = np.random.default_rng(0).uniform(-0.5, 0.5, (40, 8))
    for a in actions:  # joint targets: the same actions give the same physics with or without noise
        obs_n, rew_n, *_ = noisy.step(a)
        obs_c, rew_c, *_ = clean.step(a)
        assert rew_n == rew_c
    assert not np.allclose(obs_n[:25], obs_c[:25])  # joints, velocities and gravity are noisy
    assert np.array_equal(noisy.data.qpos, clean.data.qpos)


def test_mix_kinds_weight_the_terrain_variants():
    env = WalkEnv(terrain="mix", n_terrains=8, mix_kinds=["flat", "steps", "steps", "slopes"])
    assert [v.kind for v in env.variants] == ["flat", "steps", "steps", "slopes"] * 2
    assert [v.kind for v in WalkEnv(terrain="mix", n_terrains=3).variants] == ["flat", "steps", "slopes"]
    steps = [v for v in env.variants if v.kind == "steps"]
    assert all(len(v.track.boxes) > 0 for v in steps) and len({tuple(v.zs) for v in steps}) == len(
        steps
    )  # distinct step terrains


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"terrain": "lava"}, "terrain"),
        ({"residual_scale": 0.0}, "residual_scale"),
        ({"speed_range": (1.0, -1.0)}, "speed_range"),
        ({"domain_randomization": {"gravity": (0, 1)}}, "unknown domain_randomization"),
        ({"domain_randomization": {"kp": (-1, 1)}}, "kp"),
        ({"max_step_height": 0.5}, "max_step_height"),
        ({"terrain": "mix", "mix_kinds": ["flat", "stairs"]}, "mix_kinds must be a non-empty list of flat, steps, slopes"),
        ({"terrain": "mix", "mix_kinds": []}, "mix_kinds"),
        ({"reset_noise_scale": float("nan")}, "reset_noise_scale must be a finite number"),
        ({"start_yaw_jitter": -0.1}, "start_yaw_jitter must be >= 0"),
        ({"n_terrains": 2.5}, "n_terrains must be a whole number"),
        ({"terrain_seed": -1}, "terrain_seed must be >= 0"),
        ({"phase_period": float("nan")}, "phase_period must be a finite number"),
        ({"command_interval": 0.0}, "command_interval must be > 0"),
        ({"p_zero_turn": 1.5}, "p_zero_turn must be <= 1"),
        ({"turn_range": (0.0, float("inf"))}, r"turn_range\[1\] must be a finite number"),
        ({"amplitude_range": 1.0}, "amplitude_range must be a pair"),
        ({"tracking_sigma_lin": 0.0}, "tracking_sigma_lin must be > 0"),
        ({"fall_height": float("nan")}, "fall_height must be a finite number"),
        ({"width": 0}, "width must be >= 1"),
        ({"camera_name": "nope"}, "camera_name 'nope'"),
    ],
)
def test_bad_keywords_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        WalkEnv(**kwargs)


@pytest.mark.parametrize("bad", [[np.nan] * 8, [0.0] * 7, [[0.0] * 8]])
def test_bad_actions_raise(bad):
    env = WalkEnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="finite|shape"):
        env.step(np.array(bad, dtype=float))


def test_rgb_render_switches_models(offscreen_gl):
    """Each episode's terrain is drawn: the renderer follows the variant's model as reset swaps it, so an
    episode's picture does not depend on the episodes rendered before it."""

    def frame(env, seed):
        env.reset(seed=seed)
        return env.render().astype(int), env._v.kind

    def fresh_env():
        return WalkEnv(terrain="mix", n_terrains=3, render_mode="rgb_array", width=64, height=48)

    env = fresh_env()
    try:
        frames, kinds = zip(*(frame(env, s) for s in range(3)))
    finally:
        env.close()
    assert all(f.shape == (48, 64, 3) for f in frames)
    assert kinds == ("slopes", "steps", "slopes")  # the variants seeds 0-2 pick (a steps terrain between two slopes)
    assert np.abs(frames[0] - frames[1]).mean() > 5 * np.abs(frames[0] - frames[2]).mean()  # the terrain shows
    for seed in (1, 2):  # the same episode rendered by an env that drew nothing before
        alone = fresh_env()
        try:
            assert np.abs(frame(alone, seed)[0] - frames[seed]).mean() < 0.05
        finally:
            alone.close()


@pytest.mark.parametrize("residual", [False, True])
def test_diverged_physics_ends_the_episode_with_a_finite_observation(residual):
    """MuJoCo's bad-state warnings (read from its live counters) end the episode; reset recovers."""
    env = WalkEnv(terrain="flat", residual=residual)
    env.reset(seed=0)
    env.step(np.zeros(8))
    env.data.qvel[:] = 1e12
    obs, reward, terminated, _, info = env.step(np.zeros(8))
    assert info["physics_error"] and terminated and reward == 0.0
    assert np.all(np.isfinite(obs))
    env.reset(seed=0)
    _, _, terminated, _, info = env.step(np.zeros(8))
    assert not info["physics_error"] and not terminated


def test_yaw_rate_shortfall_counts_only_turning_less_than_asked():
    from awesomedog_gym.envs.walk import yaw_rate_shortfall

    assert yaw_rate_shortfall(0.3, 0.0) == 0.0  # nothing asked: heading drift is not this term's
    assert yaw_rate_shortfall(0.2, 0.6) == pytest.approx(0.4)  # left turn, a third of it
    assert yaw_rate_shortfall(-0.5, -0.8) == pytest.approx(0.3)  # right turn, short
    assert yaw_rate_shortfall(0.9, 0.6) == 0.0  # faster than asked
    assert yaw_rate_shortfall(-0.2, 0.6) == pytest.approx(0.8)  # the wrong way: all of it and more


def test_tracking_lateral_factor_weighs_the_sideways_sway_in_the_speed_kernel():
    """Factor 0: the kernel sees the forward speed error only; 1 (default): the sway costs like a
    speed error; 0.25 in between. The same turning trot drives all three (the reward does not act)."""
    kwargs = dict(terrain="flat", residual=True, turn_range=(3.0, 3.0), p_zero_turn=0.0, tracking_sigma_lin=0.1)
    envs = {f: WalkEnv(**kwargs, **({} if f == 1.0 else {"tracking_lateral_factor": f})) for f in (0.0, 0.25, 1.0)}
    for env in envs.values():
        env.reset(seed=2)
    gaps = []
    for _ in range(60):
        infos = {f: env.step(np.zeros(8))[4] for f, env in envs.items()}
        assert infos[0.0]["speed_error"] == infos[0.25]["speed_error"] == infos[1.0]["speed_error"]
        forward_only = math.exp(-(infos[0.0]["speed_error"] ** 2) / 0.1**2)
        assert infos[0.0]["reward_tracking_lin"] == pytest.approx(forward_only, rel=1e-12)
        assert infos[1.0]["reward_tracking_lin"] <= infos[0.25]["reward_tracking_lin"] <= forward_only
        gaps.append(forward_only - infos[1.0]["reward_tracking_lin"])
    assert max(gaps) > 0.05  # the turning trot sways: the default kernel charges for it


def test_yaw_rate_shortfall_term_is_weighted_into_the_reward():
    kwargs = dict(terrain="flat", residual=True, turn_range=(3.0, 3.0), p_zero_turn=0.0)
    plain, weighted = WalkEnv(**kwargs), WalkEnv(**kwargs, yaw_rate_shortfall_cycle_weight=2.0)
    plain.reset(seed=1)
    weighted.reset(seed=1)
    terms = []
    for _ in range(30):
        _, r0, _, _, i0 = plain.step(np.zeros(8))
        _, r1, _, _, i1 = weighted.step(np.zeros(8))
        assert i0["reward_yaw_rate_shortfall_cycle"] == 0.0
        assert r1 - r0 == pytest.approx(i1["reward_yaw_rate_shortfall_cycle"])
        terms.append(i1["reward_yaw_rate_shortfall_cycle"])
    assert min(terms) < 0.0  # starting from standing, the dog turns slower than asked at first
