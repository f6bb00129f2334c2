"""The expert end to end: it finishes the course, reports when it has no path,
works in both envs and through SB3's evaluate_policy, and resets cleanly."""

import math

import gymnasium as gym
import numpy as np
import pytest
from conftest import flat_track

import awesomedog_gym  # noqa: F401
from awesomedog_gym.experts.controller import ControllerConfig
from awesomedog_gym.experts.expert_policy import ExpertConfig, ExpertPolicy
from awesomedog_gym.experts.state_machine import State
from awesomedog_gym.metrics import run_episode


@pytest.fixture(scope="module")
def course_lap():
    """One full expert lap of the course (shared by the assertions below)."""
    env = gym.make("AwesomeDog/Parkour-v0", **ExpertPolicy.env_kwargs())
    expert = ExpertPolicy.for_env(env)
    result = run_episode(env, expert, seed=0)
    return result, expert


def test_expert_finishes_the_course_touching_at_most_one_cone(course_lap):
    """The exact-start lap finishes; with map 1 by height over the local ground it brushes one cone
    of the narrow diagonal (the 20 jittered laps of docs/experiments/held-turn: 16 clean)."""
    result, expert = course_lap
    assert result.finished and not result.fell
    assert result.cones_hit <= 1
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


def _ring_track(radius: float = 1.2):
    """A ring of 60 cones around the spawn, ``radius`` m: wide enough that the INITIAL stretch (0.3 m)
    and its run-out (the slew from the top speed, then the trot's lag: about 0.4 m) leave the trunk's
    nose (0.3 m ahead of its centre) clear of the cones."""
    angles = np.linspace(0, 2 * math.pi, 60, endpoint=False)
    cones = np.column_stack([radius * np.cos(angles), radius * np.sin(angles), np.zeros(60)])
    return flat_track(cones=cones)


def test_no_path_is_reported_and_the_dog_stops():
    """Inside a ring of cones, with unknown space not crossable, there is no way out."""
    config = ExpertConfig.from_dict({"planning": {"planner": {"allow_unknown": False}}})
    env = gym.make("AwesomeDog/Parkour-v0", track=_ring_track(), **ExpertPolicy.env_kwargs(config))
    expert = ExpertPolicy.for_env(env, config=config)
    obs, _ = env.reset(seed=0)
    commands, positions = [], []
    for _ in range(100):
        action, _ = expert.predict(obs)
        obs, _, terminated, _, info = env.step(action)
        commands.append(action)
        positions.append(info["true_pose"][:2])
    assert expert.no_path and expert.info["no_path"]
    assert not expert.plan.found and expert.plan.reason
    assert np.all(np.asarray(commands[-20:])[:, 0] == 0.0)  # it does not drive blind
    # It walked the original's INITIAL stretch (0.3 m, with run-out) and then held still inside the ring:
    # its last 20 steps (0.4 s) within 3 cm (the trot's sway in place), its nose short of the cones.
    last = np.asarray(positions[-20:])
    assert np.ptp(last, axis=0).max() < 0.03
    assert np.hypot(*last[-1]) < 1.2 - 0.3 and info["cones_hit"] == 0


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
    with pytest.warns(DeprecationWarning, match="flat fields are deprecated"):
        cfg = base.with_overrides({"corner_speed": [0.3, 1.0], "controller": {"max_speed": 1.0}})
    assert cfg.control.speed_limits.corner_speed == (0.3, 1.0)
    law, base_law = cfg.control.controller, base.control.controller
    assert law.max_speed == 1.0 and law.turn_gain == base_law.turn_gain
    assert base_law == ControllerConfig()  # the defaults are untouched
    with pytest.raises(ValueError, match="no_such_knob"):
        base.with_overrides({"no_such_knob": 1})
    with pytest.raises(ValueError, match="controller"):
        base.with_overrides({"controller": 3})


def test_config_overrides_replace_one_fixed_command_by_mode_name():
    from awesomedog_gym.experts.controller import Command
    from awesomedog_gym.experts.state_machine import Mode

    base = ExpertConfig()
    cfg = base.with_overrides({"control": {"controller": {"fixed_commands": {"UPSTAIR_FORWARD": [0.7, 0, 1.4]}}}})
    fixed = cfg.control.controller.fixed_commands
    assert fixed[Mode.UPSTAIR_FORWARD] == Command(0.7, 0.0, 1.4)
    assert fixed[Mode.SLOPE] == base.control.controller.fixed_commands[Mode.SLOPE]  # the others kept
    assert base.control.controller.fixed_commands[Mode.UPSTAIR_FORWARD].speed == 1.0  # the defaults are untouched
    policy = ExpertPolicy.for_env(gym.make("AwesomeDog/Parkour-v0", **ExpertPolicy.env_kwargs(cfg)), config=cfg)
    assert policy.controller.command(Mode.UPSTAIR_FORWARD) == Command(0.7, 0.0, 1.4)
    law = {"control": {"controller": {"fixed_commands": None}}}
    for commands, message in (
        ({"UPSTAIRS": [0.7, 0, 1.4]}, "unknown mode 'UPSTAIRS'"),
        ({"SLOPE": [0.7, 0]}, r"fixed_commands\[SLOPE\] must be"),
        ({"DEFAULT": [0.7, 0, 1]}, "DEFAULT"),
    ):
        law["control"]["controller"]["fixed_commands"] = commands
        with pytest.raises(ValueError, match=message):
            base.with_overrides(law)


def test_narrow_passage_caps_the_speed_command(monkeypatch):
    """With every passage taken as narrow, the speed command up the start corridor stays at or
    under ``narrow_speed[0]``; without the cap the dog runs faster."""
    from awesomedog_gym.experts import control_stage

    def speeds(narrow: bool) -> np.ndarray:
        config = ExpertConfig.from_dict({"control": {"speed_limits": {"narrow_speed": [0.15, 0.4]}}})
        env = gym.make("AwesomeDog/Parkour-v0", **ExpertPolicy.env_kwargs(config))
        expert = ExpertPolicy.for_env(env, config=config)
        monkeypatch.setattr(control_stage, "narrow_ahead", lambda *args: narrow)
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
    assert expert_config('{"planning": {"route": {"goal_offset": 0.5}}}').planning.route.goal_offset == 0.5
    with pytest.warns(DeprecationWarning):
        assert expert_config('{"goal_offset": 0.5}').planning.route.goal_offset == 0.5


def test_configs_with_the_old_names_of_the_original_rules_still_load_with_a_warning():
    """A JSON config written before "seed" was renamed "original" loads, warned, as the renamed one."""
    import json

    from awesomedog_gym.experts.detection import ObstacleKind

    old_json = json.dumps({"detection": "seed", "controller": {"law": "seed"}, "fsm": {"seed_sequence": ["STEP"]}})
    new_json = json.dumps(
        {
            "behaviour": {"state_machine": {"detection": "original", "original_sequence": ["STEP"]}},
            "control": {"controller": {"law": "original"}},
        }
    )
    with pytest.warns(DeprecationWarning) as warned:
        old = ExpertConfig().with_overrides(json.loads(old_json))
    messages = " ".join(str(w.message) for w in warned)
    assert "detection='seed' is deprecated" in messages and "law='seed' is deprecated" in messages
    assert "fsm.seed_sequence is deprecated" in messages
    new = ExpertConfig().with_overrides(json.loads(new_json))
    assert old == new and new.behaviour.state_machine.detection == "original"
    policy = ExpertPolicy.for_env(gym.make("AwesomeDog/Parkour-v0", **ExpertPolicy.env_kwargs(new)), config=old)
    assert policy.controller.law == "original" and policy.fsm.detection == "original"
    assert policy.fsm.original_sequence == (ObstacleKind.STEP,)
    with pytest.warns(DeprecationWarning) as warned:  # the flat keyword and the old value: both warned
        assert ExpertConfig(detection="seed").behaviour.state_machine.detection == "original"
    messages = " ".join(str(w.message) for w in warned)
    assert "detection='seed' is deprecated" in messages and "flat fields are deprecated" in messages
