"""The expert end to end: it finishes the course cleanly, reports when it has no path,
works in both envs and through SB3's evaluate_policy, and resets cleanly."""

import math

import gymnasium as gym
import numpy as np
import pytest

import awesomedog_gym  # noqa: F401
from awesomedog_gym.experts.expert_policy import ExpertConfig, ExpertPolicy
from awesomedog_gym.experts.state_machine import State
from awesomedog_gym.metrics import run_episode

from conftest import flat_track


@pytest.fixture(scope="module")
def course_lap():
    """One full expert lap of the course (shared by the assertions below)."""
    env = gym.make("AwesomeDog/Parkour-v0", **ExpertPolicy.env_kwargs())
    expert = ExpertPolicy.for_env(env)
    result = run_episode(env, expert, seed=0)
    return result, expert


def test_expert_finishes_the_course_with_no_cone_hit(course_lap):
    result, expert = course_lap
    assert result.finished and not result.fell
    assert result.cones_hit == 0
    assert result.lap_time < 60.0
    # It climbed: the state machine went through its climbing states on the way.
    visited = set(expert.telemetry.states)
    assert int(State.UPSTAIR) in visited


def test_seed_0_lap_is_the_stored_one_step_for_step(course_lap):
    """The original course's lap is unchanged: the same steps, lap time and path as the stored
    headline JSON (made on the pinned MuJoCo; tests/test_pins.py fails first if that differs)."""
    import json
    from pathlib import Path

    stored = json.loads((Path(__file__).resolve().parents[1] / "docs/experiments/expert-lap/expert_seed0.json").read_text())
    lap = stored["episodes"][0]
    result, _ = course_lap
    assert (result.steps, result.cones_hit, result.finished) == (lap["steps"], lap["cones_hit"], lap["finished"])
    assert result.lap_time == pytest.approx(lap["lap_time"], abs=1e-9)
    assert result.path_length == pytest.approx(lap["path_length"], rel=1e-9)
    assert result.progress == pytest.approx(lap["progress"], rel=1e-9)


def test_expert_maps_show_the_course(course_lap):
    _, expert = course_lap
    track = expert.track
    occupied = expert.map1.value_at(track.cones[:, 0], track.cones[:, 1]) == 100
    # Cones next to the driven route are in map 1 (within a cell: check the 3x3 neighbourhood).
    near = np.zeros(len(track.cones), dtype=bool)
    for dx in (-0.05, 0.0, 0.05):
        for dy in (-0.05, 0.0, 0.05):
            near |= expert.map1.value_at(track.cones[:, 0] + dx, track.cones[:, 1] + dy) == 100
    assert near.mean() > 0.9 and occupied.sum() > 0
    step = track.boxes[0]
    # The corridor part of the step (its box runs under the edge cones at x 4.66 and 6.42).
    xs, ys = np.meshgrid(np.linspace(4.9, 6.2, 10), np.linspace(step.y_min + 0.1, step.y_max - 0.1, 10))
    assert np.mean(expert.map2.value_at(xs.ravel(), ys.ravel()) == 100) > 0.5
    assert np.mean(expert.map1.value_at(xs.ravel(), ys.ravel()) == 100) < 0.05


def _ring_track():
    angles = np.linspace(0, 2 * math.pi, 60, endpoint=False)
    cones = np.column_stack([1.0 * np.cos(angles), 1.0 * np.sin(angles), np.zeros(60)])
    return flat_track(cones=cones)


def test_no_path_is_reported_and_the_dog_stops():
    """Inside a ring of cones, with unknown space not crossable, there is no way out."""
    config = ExpertConfig(allow_unknown=False)
    env = gym.make("AwesomeDog/Parkour-v0", track=_ring_track(), **ExpertPolicy.env_kwargs(config))
    expert = ExpertPolicy.for_env(env, config=config)
    obs, _ = env.reset(seed=0)
    commands = []
    for _ in range(100):
        action, _ = expert.predict(obs)
        obs, _, terminated, _, info = env.step(action)
        commands.append(action)
    assert expert.no_path and expert.info["no_path"]
    assert not expert.plan.found and expert.plan.reason
    assert np.all(np.asarray(commands[-20:])[:, 0] == 0.0)  # it does not drive blind
    # It walked the original's INITIAL stretch (0.3 m, with run-out) and then held still inside the ring.
    assert np.hypot(*(info["true_pose"][:2])) < 0.75 and info["cones_hit"] == 0


def test_expert_drives_parkour_joint_with_the_scripted_gait():
    env = gym.make("AwesomeDog/ParkourJoint-v0", **ExpertPolicy.env_kwargs())
    expert = ExpertPolicy.for_env(env)
    assert expert.gait is not None
    obs, _ = env.reset(seed=0)
    for _ in range(250):
        action, _ = expert.predict(obs)
        assert action.shape == (8,) and np.all(np.abs(action) <= 1.0)
        obs, _, terminated, _, info = env.step(action)
        if terminated:
            break
    assert not info["fallen"] and info["progress"] > 1.5


def test_sb3_evaluate_policy_takes_the_expert():
    evaluation = pytest.importorskip("stable_baselines3.common.evaluation")
    env = gym.make("AwesomeDog/Parkour-v0", max_episode_steps=100, **ExpertPolicy.env_kwargs())
    expert = ExpertPolicy.for_env(env)
    mean_reward, _ = evaluation.evaluate_policy(expert, env, n_eval_episodes=1, warn=False)
    assert mean_reward > 0.5  # 2 s of progress up the start corridor


def test_reset_clears_maps_plan_and_state():
    env = gym.make("AwesomeDog/Parkour-v0", **ExpertPolicy.env_kwargs())
    expert = ExpertPolicy.for_env(env)
    obs, _ = env.reset(seed=0)
    for _ in range(30):
        obs, *_ = env.step(expert.predict(obs)[0])
    assert np.any(expert.map1.data != -1) and expert.plan is not None
    expert.reset()
    assert np.all(expert.map1.data == -1) and expert.plan is None and expert.step_count == 0
    assert not expert.telemetry.positions


def test_expert_needs_depth_and_rejects_gait_in_command_env():
    with pytest.raises(ValueError, match="depth"):
        ExpertPolicy.for_env(gym.make("AwesomeDog/Parkour-v0", depth=False))
    with pytest.raises(ValueError, match="gait"):
        ExpertPolicy.for_env(gym.make("AwesomeDog/Parkour-v0", depth=(40, 30)), gait=object())


def test_config_overrides_merge_controller_and_reject_unknown_fields():
    base = ExpertConfig()
    cfg = base.with_overrides({"corner_speed": [0.3, 1.0], "controller": {"max_speed": 1.0}})
    assert cfg.corner_speed == (0.3, 1.0)
    assert cfg.controller["max_speed"] == 1.0 and cfg.controller["turn_gain"] == base.controller["turn_gain"]
    assert base.controller["max_speed"] == 0.7  # the defaults are untouched
    with pytest.raises(ValueError, match="no_such_knob"):
        base.with_overrides({"no_such_knob": 1})
    with pytest.raises(ValueError, match="controller"):
        base.with_overrides({"controller": 3})


def test_config_overrides_replace_one_fixed_command_by_mode_name():
    from awesomedog_gym.experts.controller import Command
    from awesomedog_gym.experts.state_machine import Mode

    base = ExpertConfig()
    cfg = base.with_overrides({"controller": {"fixed_commands": {"UPSTAIR_FORWARD": [0.7, 0, 1.4]}}})
    fixed = cfg.controller["fixed_commands"]
    assert fixed[Mode.UPSTAIR_FORWARD] == Command(0.7, 0.0, 1.4)
    assert fixed[Mode.SLOPE] == base.controller["fixed_commands"][Mode.SLOPE]  # the others kept
    assert base.controller["fixed_commands"][Mode.UPSTAIR_FORWARD].speed == 1.0  # the defaults are untouched
    policy = ExpertPolicy.for_env(gym.make("AwesomeDog/Parkour-v0", **ExpertPolicy.env_kwargs(cfg)), config=cfg)
    assert policy.controller.command(Mode.UPSTAIR_FORWARD) == Command(0.7, 0.0, 1.4)
    with pytest.raises(ValueError, match="unknown mode 'UPSTAIRS'"):
        base.with_overrides({"controller": {"fixed_commands": {"UPSTAIRS": [0.7, 0, 1.4]}}})
    with pytest.raises(ValueError, match=r"fixed_commands\[SLOPE\] must be"):
        base.with_overrides({"controller": {"fixed_commands": {"SLOPE": [0.7, 0]}}})
    with pytest.raises(ValueError, match="DEFAULT"):
        base.with_overrides({"controller": {"fixed_commands": {"DEFAULT": [0.7, 0, 1]}}})


def test_climb_exit_brake_lifts_the_speed_slew_on_the_first_step_after_a_climb_only():
    from awesomedog_gym.experts.controller import Command
    from awesomedog_gym.experts.state_machine import Mode

    def slewed(config: ExpertConfig, last_mode: Mode) -> float:
        expert = ExpertPolicy.for_env(gym.make("AwesomeDog/Parkour-v0", **ExpertPolicy.env_kwargs(config)), config=config)
        expert._last_command = Command(1.0, 0.0, 1.4)
        return expert._slew(Command(0.35, 0.0, 1.0), last_mode).speed

    off, on = ExpertConfig(), ExpertConfig(climb_exit_brake=True)
    step = off.slew_rates[0] * 0.02  # the most the speed may fall in one 50 Hz control step
    assert slewed(off, Mode.UPSTAIR_FORWARD) == pytest.approx(1.0 - step)
    assert slewed(on, Mode.UPSTAIR_FORWARD) == pytest.approx(0.35)
    assert slewed(on, Mode.SLOPE) == pytest.approx(0.35)
    assert slewed(on, Mode.DEFAULT) == pytest.approx(1.0 - step)  # braking on the path stays slewed


def test_narrow_passage_check_looks_along_the_path_ahead_only():
    """``narrow_speed``: the path's next ``corner_lookahead`` m, from its point nearest the dog,
    against the plan's costmap; an obstacle 0.3 m beside the path 2 m ahead is not yet narrow."""
    from awesomedog_gym.experts.costmap import build_costmap
    from awesomedog_gym.experts.occupancy_grid import OccupancyGrid

    config = ExpertConfig().with_overrides({"narrow_speed": [0.25, 0.4]})
    assert config.narrow_speed == (0.25, 0.4)
    with pytest.raises(ValueError, match="narrow_speed must be"):
        ExpertConfig().with_overrides({"narrow_speed": [0.25]})
    expert = ExpertPolicy.for_env(gym.make("AwesomeDog/Parkour-v0", **ExpertPolicy.env_kwargs(config)), config=config)
    grid = OccupancyGrid(0.05, 100, 40, (0.0, -1.0))
    grid.data[:] = 0
    col, row = grid.world_to_cell(3.0, 0.3)
    grid.grid[row, col] = 100
    path = np.column_stack([np.linspace(0.0, 4.5, 91), np.zeros(91)])
    assert not expert._narrow_ahead(path, 0.0, 0.0)  # no costmap yet
    expert.costmap = build_costmap(grid, inflation_radius=0.5, inscribed_radius=0.25)
    assert not expert._narrow_ahead(path, 0.0, 0.0)  # 3 m ahead: beyond the 1 m window
    assert expert._narrow_ahead(path, 2.5, 0.05)  # from x 2.5 the window reaches the obstacle
    assert not expert._narrow_ahead(path, 3.5, 0.0)  # passed: behind the dog


def test_narrow_passage_caps_the_speed_command(monkeypatch):
    """With every passage taken as narrow, the speed command up the start corridor stays at or
    under ``narrow_speed[0]``; without the cap the dog runs faster."""
    def speeds(narrow: bool) -> np.ndarray:
        config = ExpertConfig(narrow_speed=(0.15, 0.4))
        env = gym.make("AwesomeDog/Parkour-v0", **ExpertPolicy.env_kwargs(config))
        expert = ExpertPolicy.for_env(env, config=config)
        monkeypatch.setattr(expert, "_narrow_ahead", lambda path, x, y: narrow)
        obs, _ = env.reset(seed=0)
        out = []
        for _ in range(80):  # the start corridor: DEFAULT mode throughout
            action, _ = expert.predict(obs)
            obs, *_ = env.step(action)
            out.append(action[0])
        return np.asarray(out)

    capped, free = speeds(True), speeds(False)
    assert np.all(capped[20:] <= 0.15 + 1e-6) and capped[20:].max() > 0.1
    assert free[20:].max() > 0.3


def test_evaluate_cli_rejects_bad_expert_config_json():
    from awesomedog_gym.train.policies import expert_config  # what `awesomedog evaluate --expert-config` parses with

    with pytest.raises(ValueError, match="not valid JSON"):
        expert_config("{corner_speed: 1")
    with pytest.raises(ValueError, match="unknown ExpertConfig field"):
        expert_config('{"speed": 2}')
    with pytest.raises(ValueError, match="--expert-config: the top level must be an object"):
        expert_config("[0.3, 1.0]")
    assert expert_config('{"goal_offset": 0.5}').goal_offset == 0.5


def test_configs_with_the_old_names_of_the_original_rules_still_load_with_a_warning():
    """A JSON config written before "seed" was renamed "original" loads, warned, as the renamed one."""
    import json

    from awesomedog_gym.experts.detection import ObstacleKind

    old_json = json.dumps({"detection": "seed", "controller": {"law": "seed"}, "fsm": {"seed_sequence": ["STEP"]}})
    new_json = json.dumps({"detection": "original", "controller": {"law": "original"}, "fsm": {"original_sequence": ["STEP"]}})
    with pytest.warns(DeprecationWarning, match="detection='seed' is deprecated"):
        old = ExpertConfig().with_overrides(json.loads(old_json))
    new = ExpertConfig().with_overrides(json.loads(new_json))
    assert old.detection == new.detection == "original"
    env = gym.make("AwesomeDog/Parkour-v0", **ExpertPolicy.env_kwargs(new))
    with pytest.warns(DeprecationWarning) as warned:
        old_policy = ExpertPolicy.for_env(env, config=old)
    assert {"law='seed'", "seed_sequence"} <= {m for w in warned for m in ("law='seed'", "seed_sequence") if m in str(w.message)}
    new_policy = ExpertPolicy.for_env(env, config=new)
    for policy in (old_policy, new_policy):
        assert policy.controller.law == "original" and policy.fsm.detection == "original"
        assert policy.fsm.original_sequence == (ObstacleKind.STEP,)
    with pytest.warns(DeprecationWarning, match="ExpertConfig.detection='seed'"):
        assert ExpertConfig(detection="seed").detection == "original"
