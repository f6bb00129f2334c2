"""The one policy factory (awesomedog_gym.train.policies): specs, clear errors, the env each policy needs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import awesomedog_gym  # noqa: F401
from awesomedog_gym.train.policies import (
    SCRIPTED_COMMAND,
    ConstantCommand,
    PolicySpec,
    build_policy,
    expert_config,
    make_env_and_policy,
)


@pytest.fixture(scope="module")
def env():
    e = gym.make("AwesomeDog/Parkour-v0", depth=False)
    yield e
    e.close()


@pytest.fixture
def not_a_zip(tmp_path):
    p = tmp_path / "model.zip"
    p.write_text("not a zip")
    return p


def test_specs_parse_into_kind_path_and_fallback():
    assert PolicySpec.parse("expert") == PolicySpec("expert")
    assert PolicySpec.parse("scripted") == PolicySpec("scripted")
    assert PolicySpec.parse("expert:gait=g.zip,fallback=amplitude+turn") == PolicySpec("expert", "g.zip", "amplitude,turn")
    assert PolicySpec.parse("runs/a/model.zip") == PolicySpec("model", "runs/a/model.zip")


def test_bad_specs_are_one_value_error_naming_them(env, not_a_zip, tmp_path):
    with pytest.raises(ValueError, match="policy 'expret' is not 'expert'"):
        build_policy("expret", env)
    with pytest.raises(ValueError, match=f"model file {tmp_path / 'none.zip'} does not exist"):
        build_policy(str(tmp_path / "none.zip"), env)
    with pytest.raises(ValueError, match=f"model file {not_a_zip} is not a stable-baselines3 model"):
        build_policy(str(not_a_zip), env)
    with pytest.raises(ValueError, match=r"expected expert:gait=PATH\[,fallback"):
        build_policy("expert:gait=g.zip,fallbak=amplitude", env)
    with pytest.raises(ValueError, match="its gait walks inside the env"):
        build_policy("expert:gait=g.zip", env)
    with pytest.raises(ValueError, match="go with the expert"):
        build_policy("scripted", env, expert_config=expert_config())


def test_scripted_sends_its_command_and_needs_the_command_interface():
    env, policy = make_env_and_policy("scripted")
    assert isinstance(policy, ConstantCommand) and env.unwrapped.camera is None  # it reads no observation
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)
    assert np.array_equal(action, np.array(SCRIPTED_COMMAND, dtype=np.float32))
    env.close()
    with pytest.raises(ValueError, match="policy 'scripted' needs the command interface"):
        make_env_and_policy("scripted", "AwesomeDog/ParkourJoint-v0")


def test_the_expert_gets_its_camera_and_its_config():
    config = expert_config('{"planning": {"route": {"goal_offset": 0.5}}}')
    assert config == expert_config({"planning": {"route": {"goal_offset": 0.5}}}) and config.planning.route.goal_offset == 0.5
    with pytest.raises(ValueError, match="unknown ExpertConfig field"):
        expert_config({"speed": 2})
    env, policy = make_env_and_policy("expert", expert_config=config, max_steps=5)
    assert (env.unwrapped.camera.intrinsics.width, env.unwrapped.camera.intrinsics.height) == tuple(config.perception.depth_size)
    assert policy.config.planning.route.goal_offset == 0.5
    env.reset(seed=0)
    steps = 0
    while True:
        steps += 1
        if any(env.step(np.array(SCRIPTED_COMMAND, dtype=np.float32))[2:4]):
            break
    assert steps == 5  # max_steps caps the episode
    env.close()


def test_evaluate_cli_refuses_a_policy_file_that_is_not_a_model(not_a_zip, capsys):
    from awesomedog_gym.cli import main

    assert main(["evaluate", "--policy", str(not_a_zip), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"model file {not_a_zip} is not a stable-baselines3 model" in err[0]


def test_evaluate_without_a_suite_caps_each_lap_at_max_steps(run_cli, tmp_path):
    """``--max-steps`` is not only a suite option: a plain ``evaluate`` truncates each lap there too
    (before, it was accepted and ignored, and every lap ran to the finish or the 9,000-step limit)."""
    import json

    out = tmp_path / "laps.json"
    code, _, err = run_cli(["evaluate", "--policy", "scripted", "--episodes", "2", "--max-steps", "7", "--quiet", "--json", out])
    assert code == 0, err
    data = json.loads(out.read_text())
    assert [e["steps"] for e in data["episodes"]] == [7, 7] and not any(e["finished"] for e in data["episodes"])
    assert data["meta"]["max_steps"] == 7
