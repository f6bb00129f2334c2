"""ExpertConfig: the composition of the stages' configs, its JSON/YAML form, unknown keys refused
naming their stage, and the flat form of before still loading (warned) to the same config."""

import json
import math
import warnings
from pathlib import Path

import pytest
from conftest import flat_track

from awesomedog_gym.experts.control_stage import SpeedLimitConfig
from awesomedog_gym.experts.controller import Controller, ControllerConfig
from awesomedog_gym.experts.detection import ObstacleKind
from awesomedog_gym.experts.expert_config import FLAT_FIELDS, FLAT_GROUPS, ExpertConfig, staged_overrides
from awesomedog_gym.experts.expert_policy import ExpertPolicy
from awesomedog_gym.experts.state_machine import Mode, StateMachine, StateMachineConfig
from awesomedog_gym.sensors import CameraIntrinsics

ROOT = Path(__file__).resolve().parents[1]

#: A config far from the defaults in every kind of value: numbers, None, tuples, enums, commands.
CHANGED = {
    "perception": {"depth_size": [80, 60], "map_every": 5, "backend": "octomap", "map1_min_z": 0.12},
    "planning": {
        "route": {"lookahead": 3.0},
        "costmap": {"relaxed_inscribed_radius": None},
        "planner": {"plan_margin": None, "allow_unknown": False},
    },
    "behaviour": {
        "detector": {"region": [0.0, 5.0, -1.0, 9.0]},
        "climb_exit": {"clear_ahead": None},
        "state_machine": {"detection": "original", "original_sequence": ["SLOPE", "STEP"], "climb_backwards": True},
    },
    "control": {
        "controller": {"law": "original", "hard_turn": None, "fixed_commands": {"SLOPE": [0.5, 0.0, 1.3]}},
        "speed_limits": {"corner_speed": None, "narrow_speed": [0.3, 0.4]},
        "slew": {"rates": None},
    },
}


def quiet(fn, *args):
    """``fn(*args)`` with the flat form's DeprecationWarning silenced (the tests that check it say so)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        return fn(*args)


def test_defaults_and_a_changed_config_round_trip_through_json():
    for config in (ExpertConfig(), ExpertConfig.from_dict(CHANGED)):
        plain = config.to_dict()
        assert json.loads(json.dumps(plain)) == plain  # plain JSON values only
        assert ExpertConfig.from_json(config.to_json()) == config
        assert ExpertConfig.from_dict(plain) == config
    changed = ExpertConfig.from_dict(CHANGED)
    assert changed != ExpertConfig()
    assert changed.perception.depth_size == (80, 60) and changed.behaviour.detector.region == (0.0, 5.0, -1.0, 9.0)
    assert changed.behaviour.state_machine.original_sequence == (ObstacleKind.SLOPE, ObstacleKind.STEP)
    fixed = changed.control.controller.fixed_commands
    assert (
        fixed[Mode.SLOPE].amplitude == 1.3
        and fixed[Mode.UPSTAIR] == ExpertConfig().control.controller.fixed_commands[Mode.UPSTAIR]
    )
    assert changed.to_dict()["control"]["controller"]["fixed_commands"]["SLOPE"] == [0.5, 0.0, 1.3]


def test_yaml_round_trip_and_files(tmp_path):
    pytest.importorskip("yaml")  # PyYAML: no dependency of ours; the zoo, distributed and train extras bring it
    config = ExpertConfig.from_dict(CHANGED)
    assert ExpertConfig.from_yaml(config.to_yaml()) == config
    for name in ("expert.json", "expert.yaml"):
        path = config.save(tmp_path / "sub" / name)
        assert ExpertConfig.load(path) == config and not list(path.parent.glob("*.tmp"))
    (tmp_path / "partial.json").write_text('{"control": {"slew": {"climb_exit_brake": true}}}')
    partial = ExpertConfig.load(tmp_path / "partial.json")
    assert partial.control.slew.climb_exit_brake and partial.planning == ExpertConfig().planning
    with pytest.raises(ValueError, match="missing.json"):
        ExpertConfig.load(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{perception: 1")
    with pytest.raises(ValueError, match="bad.json: expert config: not valid JSON"):
        ExpertConfig.load(tmp_path / "bad.json")


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"speed": 2}, r"unknown ExpertConfig field\(s\) speed; known: the stages perception, planning, behaviour, control"),
        ({"perception": {"depth": [1, 2]}}, r"unknown ExpertConfig.perception field\(s\) depth; known: depth_size, map_every"),
        (
            {"planning": {"route": {"goal": 1}}},
            r"unknown ExpertConfig.planning.route field\(s\) goal; known: lookahead, goal_offset",
        ),
        ({"behaviour": {"state_machine": {"upstairs": 1}}}, r"unknown ExpertConfig.behaviour.state_machine field\(s\) upstairs"),
        (
            {"control": {"slew": {"rate": [1, 2]}}},
            r"unknown ExpertConfig.control.slew field\(s\) rate; known: rates, climb_exit_brake",
        ),
        # the flat form's dicts name the stage they belong to
        ({"controller": {"max_sped": 1.0}}, r"unknown ExpertConfig.control.controller field\(s\) max_sped"),
        ({"fsm": {"upstairs": 1}}, r"unknown ExpertConfig.behaviour.state_machine field\(s\) upstairs"),
    ],
)
def test_unknown_keys_are_refused_naming_the_stage(overrides, message):
    with pytest.raises(ValueError, match=message):
        quiet(ExpertConfig.from_dict, overrides)


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"control": 3}, "ExpertConfig.control must be an object of its fields"),
        ({"perception": {"map_every": 2.5}}, "ExpertConfig.perception.map_every must be an integer, got 2.5"),
        ({"perception": {"depth_size": [120]}}, "ExpertConfig.perception.depth_size must have 2 entries"),
        ({"perception": {"resolution": float("nan")}}, "ExpertConfig.perception.resolution must be a finite number"),
        ({"control": {"slew": {"climb_exit_brake": 1}}}, "climb_exit_brake must be true or false"),
        ({"planning": {"costmap": {"inflation_radius": None}}}, "inflation_radius must be a finite number, got None"),
        ({"behaviour": {"state_machine": {"detection": "ours"}}}, "detection must be one of 'original', 'classify', got 'ours'"),
        ({"behaviour": {"state_machine": {"original_sequence": ["STEPS"]}}}, r"original_sequence\[0\] must be one of NONE, STEP"),
        ({"control": {"speed_limits": {"narrow_speed": [0.3, -1]}}}, "ExpertConfig.control.speed_limits: narrow_speed must be"),
        ({"control": {"speed_limits": {"narrow_speed": [0.25]}}}, r"narrow_speed must be \(speed m/s, clearance m\), both > 0"),
        ({"control": {"speed_limits": {"narrow_speed": "slow"}}}, "narrow_speed must be"),
    ],
)
def test_bad_values_are_refused_naming_the_field(overrides, message):
    with pytest.raises(ValueError, match=message):
        ExpertConfig.from_dict(overrides)


#: Every field of the flat ExpertConfig of before, with a value such a config could hold.
OLD_FLAT = {
    "depth_size": [160, 120],
    "map_every": 5,
    "plan_every": 5,
    "map_resolution": 0.1,
    "map_max_range": 6.0,
    "map1_min_z": 0.12,
    "map2_min_z": 0.01,
    "max_z": 2.0,
    "backend": "octomap",
    "inflation_radius": 0.352,
    "cost_scaling_factor": 0.0,
    "inscribed_radius": None,
    "relaxed_inscribed_radius": None,
    "detection": "original",
    "climb_backwards": True,
    "heading_source": "velocity",
    "goal_offset": 0.5,
    "route_lookahead": 3.0,
    "allow_unknown": False,
    "plan_margin": None,
    "detection_offset": 0.0,
    "steer_climb": False,
    "waypoint_ahead": [0.4, 1.0],
    "corner_speed": None,
    "corner_lookahead": 1.5,
    "narrow_speed": [0.35, 0.4],
    "corner_full_bend": 1.5,
    "stuck_time": 0.0,
    "slew_rates": None,
    "clear_ahead": None,
    "min_climb": 0.5,
    "backup_time": 2.0,
    "climb_max_turn": 1.0,
    "climb_exit_brake": True,
    "detection_region": [3.0, 9.0, 0.0, 5.0],
    "controller": {"law": "original", "max_speed": 1.0, "fixed_commands": {"UPSTAIR_FORWARD": [0.5, 0, 1.4]}},
    "fsm": {"upstair_distance": 1.0, "slope_distance": 1.2, "detection_cooldown": 0.5},
}


def _nested(path, value):
    out = value
    for part in reversed(path):
        out = {part: out}
    return out


@pytest.mark.parametrize("key", sorted(OLD_FLAT))
def test_each_flat_field_of_before_loads_warned_where_the_stages_put_it(key):
    assert len(OLD_FLAT) == 37  # the flat ExpertConfig's 35 fields and its controller/fsm dicts
    path = FLAT_FIELDS.get(key) or FLAT_GROUPS[key]
    staged = ExpertConfig.from_dict(_nested(path, OLD_FLAT[key]))
    with pytest.warns(DeprecationWarning, match=f"flat fields are deprecated.*{key} -> {'.'.join(path)}"):
        flat = ExpertConfig.from_dict({key: OLD_FLAT[key]})
    assert flat == staged != ExpertConfig()


def test_the_old_flat_form_loads_to_the_same_config_as_the_stages_form():
    flat = {"corner_speed": [0.3, 1.0], "controller": {"max_speed": 1.0}, "narrow_speed": [0.35, 0.4], "climb_exit_brake": True}
    staged = {
        "control": {
            "speed_limits": {"corner_speed": [0.3, 1.0], "narrow_speed": [0.35, 0.4]},
            "controller": {"max_speed": 1.0},
            "slew": {"climb_exit_brake": True},
        }
    }
    assert staged_overrides(flat) == staged
    with pytest.warns(DeprecationWarning):
        old = ExpertConfig().with_overrides(flat)
    assert old == ExpertConfig.from_dict(staged)
    everything = quiet(ExpertConfig.from_dict, OLD_FLAT)
    assert everything == ExpertConfig.from_dict(staged_overrides(OLD_FLAT))
    assert everything.control.controller.law == "original" and everything.behaviour.state_machine.upstair_distance == 1.0
    with pytest.raises(ValueError, match="control.speed_limits.corner_speed given twice"):
        quiet(ExpertConfig.from_dict, {"corner_speed": None, "control": {"speed_limits": {"corner_speed": None}}})
    mixed = {"narrow_speed": [0.3, 0.4], "control": {"speed_limits": {"corner_speed": None}}}
    assert quiet(ExpertConfig.from_dict, mixed).control.speed_limits == SpeedLimitConfig(
        corner_speed=None, narrow_speed=(0.3, 0.4)
    )
    assert mixed["control"] == {"speed_limits": {"corner_speed": None}}  # the caller's overrides are left as they were


def test_every_expert_config_recorded_in_the_experiment_notes_loads():
    """The result JSONs under docs/experiments record the flat form: each still loads, and to the
    config its stages' form gives."""
    recorded = set()
    for path in sorted((ROOT / "docs/experiments").rglob("*.json")):
        stack = [json.loads(path.read_text())]
        while stack:
            node = stack.pop()
            if isinstance(node, dict):
                value = node.get("expert_config")
                if isinstance(value, str):
                    recorded.add(value)
                elif isinstance(value, dict):
                    recorded.add(json.dumps(value, sort_keys=True))
                stack.extend(v for k, v in node.items() if k != "expert_config")
            elif isinstance(node, list):
                stack.extend(node)
    assert len(recorded) > 10
    for text in recorded:
        overrides = json.loads(text)
        assert quiet(ExpertConfig.from_dict, overrides) == ExpertConfig.from_dict(staged_overrides(overrides))


def test_flat_keywords_and_reads_of_before_still_work_warned():
    with pytest.warns(DeprecationWarning, match="backend -> perception.backend"):
        config = ExpertConfig(backend="octomap", narrow_speed=(0.3, 0.4))
    assert config == ExpertConfig.from_dict(
        {"perception": {"backend": "octomap"}, "control": {"speed_limits": {"narrow_speed": [0.3, 0.4]}}}
    )
    with pytest.warns(DeprecationWarning, match=r"ExpertConfig.map1_min_z is deprecated.*perception.map1_min_z"):
        assert config.map1_min_z == config.perception.map1_min_z == 0.15
    with pytest.raises(AttributeError, match="no_such_knob"):
        _ = config.no_such_knob
    with pytest.raises(TypeError, match="unknown keyword"):
        ExpertConfig(no_such_knob=1)
    with pytest.raises(TypeError, match="ExpertConfig.control must be a ControlConfig"):
        ExpertConfig(control={"slew": {}})


def test_the_expert_uses_the_stages_one_default_of_each_value():
    """The expert's controller and state machine are ``Controller()`` and ``StateMachine()``: no second
    set of defaults between the config and the classes (before, the expert's dicts overrode theirs)."""
    track = flat_track()
    expert = ExpertPolicy(track, CameraIntrinsics.from_fovy(120, 90))
    assert vars(expert.controller) == vars(Controller())
    assert expert.controller.config == ControllerConfig()
    machine, default = vars(expert.fsm), vars(StateMachine(initial_yaw=track.spawn.yaw))
    assert {k: v for k, v in machine.items() if not k.startswith("_")} == {
        k: v for k, v in default.items() if not k.startswith("_")
    }
    assert expert.fsm.config == StateMachineConfig()
    assert (
        expert.controller.max_speed == ControllerConfig().max_speed and expert.fsm.upstair_distance == 2.0
    )  # the expert's values
    assert math.isclose(expert.config.control.speed_limits.corner_full_bend, math.pi / 3)
