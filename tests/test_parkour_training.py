"""``awesomedog train parkour`` (train/parkour_trainer.py): tiny budgets, outcomes checked (the real runs are 60 min)."""

import json
import zipfile

import gymnasium as gym
import numpy as np
import pytest

import awesomedog_gym  # noqa: F401  (registers the envs)
from awesomedog_gym.experts.expert_policy import ExpertPolicy
from awesomedog_gym.train.imitation import Demonstrations, ImitationConfig, collect, make_student, run_imitation
from awesomedog_gym.train.metadata import read_metadata
from awesomedog_gym.train.parkour_trainer import load_parkour_config, train_parkour
from awesomedog_gym.train.student_view import StudentView, student_env_kwargs


@pytest.fixture(autouse=True)
def one_torch_thread():
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _tiny_config(tmp_path, algo, **changes):
    cfg = {k: v for k, v in load_parkour_config(algo).items() if k not in ("source", "task", "algo")}
    for key, value in changes.items():
        if isinstance(value, dict):
            cfg[key] = {**(cfg.get(key) or {}), **value}
        else:
            cfg[key] = value
    path = tmp_path / f"{algo}.json"
    path.write_text(json.dumps(cfg))
    return path


@pytest.fixture(scope="module")
def tiny_student(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bc")
    config = _tiny_config(tmp, "bc", imitation={"steps_per_round": 100, "epochs": 1}, max_episode_steps=100, checkpoint_freq=100)
    result = train_parkour("bc", timesteps=200, out=tmp / "run", config=config, progress_bar=False)
    return tmp / "run", result


def test_a_bc_run_writes_a_model_checkpoints_and_tensorboard(tiny_student):
    run, result = tiny_student
    assert result["timesteps"] == 200 and len(result["rounds"]) == 2
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == ["parkour_100_steps.zip", "parkour_200_steps.zip"]
    assert list((run / "tb").glob("*/events.out.tfevents.*"))
    meta = read_metadata(run / "model.zip")
    assert meta["trained_by"] == "bc" and meta["timesteps"] == 200
    assert meta["observation_kwargs"] == {"depth": [32, 24], "depth_every": 1, "observe_scan": False, "observe_route": True}
    assert meta["observation_keys"] == ["proprio", "pose", "route", "depth"]
    assert meta["provenance"]["versions"]["stable-baselines3"]
    training = json.loads((run / "training.json").read_text())
    assert training["rounds"][1]["dataset"] == 200 and "provenance" in training["meta"]
    with zipfile.ZipFile(run / "model.zip") as z:
        assert {"data", "policy.pth"} <= set(z.namelist())


def test_the_student_runs_where_sb3_and_the_cli_take_a_policy(tiny_student, run_cli, tmp_path):
    """PPO.load + evaluate_policy on the plain env its metadata names; ``awesomedog evaluate --policy PATH``."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy
    from stable_baselines3.common.monitor import Monitor

    run, _ = tiny_student
    model = PPO.load(run / "model.zip", device="cpu")
    env = Monitor(gym.make("AwesomeDog/Parkour-v0", **student_env_kwargs(), max_episode_steps=10))
    _, lengths = evaluate_policy(model, env, n_eval_episodes=1, return_episode_rewards=True)
    assert lengths == [10]
    code, out, err = run_cli(
        ["evaluate", "--policy", run / "model.zip", "--max-steps", "15", "--quiet", "--json", tmp_path / "laps.json"]
    )
    assert code == 0, err
    assert json.loads((tmp_path / "laps.json").read_text())["episodes"][0]["steps"] == 15


def test_the_student_view_is_the_plain_envs_small_camera():
    """What the student learns from (a second camera beside the expert's) is what Parkour-v0 with
    ``depth=(32, 24), depth_every=1`` gives it at run time."""
    view = StudentView(gym.make("AwesomeDog/Parkour-v0", **ExpertPolicy.env_kwargs(), observe_route=True))
    plain = gym.make("AwesomeDog/Parkour-v0", **student_env_kwargs())
    assert view.observation_space == plain.observation_space
    (a, info), (b, _) = view.reset(seed=3), plain.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(6):
        action = rng.uniform(plain.action_space.low, plain.action_space.high).astype(np.float32)
        (a, _, _, _, info), (b, *_) = view.step(action), plain.step(action)
        for key in b:
            np.testing.assert_allclose(a[key], b[key], atol=1e-5, err_msg=key)
    assert info["teacher_observation"]["depth"].shape == (90, 120)
    assert 0 < np.count_nonzero(b["depth"]) < b["depth"].size


def test_dagger_on_short_parkour_episodes_learns_the_expert():
    """900 expert-labelled steps (DAgger, 3 rounds) on generated courses: on states the student reaches
    driving itself, its actions are well closer to the expert's than the untrained student's (0.49 -> 0.25
    with the default expert of 2026-12-16; the untrained student never gets below 0.3)."""
    env = gym.make("AwesomeDog/Parkour-v0", track="generated", difficulty="easy", **ExpertPolicy.env_kwargs(), observe_route=True)
    teacher, view = ExpertPolicy.for_env(env), StudentView(env)
    kwargs = {"net_arch": {"pi": [256, 256], "vf": [64]}, "log_std_init": -1.0}
    student = make_student(view.observation_space, view.action_space, seed=0, policy_kwargs=kwargs)

    def error():
        rng = np.random.default_rng(0)
        return collect(view, student, teacher, 300, 0.0, rng, Demonstrations([], []), 777, max_episode_steps=150)["action_error"]

    before = error()
    cfg = ImitationConfig(steps_per_round=300, beta_decay=0.5, epochs=20, batch_size=64, max_episode_steps=150)
    history = run_imitation(student, view, teacher, cfg, 900, seed=0)
    after = error()
    assert history[-1].loss < history[0].loss
    assert before > 0.3 and after < before / 1.6, (before, after)


def test_ppo_trains_with_the_scan_and_reads_only_its_keys(tmp_path):
    config = _tiny_config(
        tmp_path,
        "ppo",
        hyperparams={"n_steps": 32, "batch_size": 32, "n_epochs": 1},
        max_episode_steps=40,
        checkpoint_freq=32,
        eval={"freq": 10**6},
        warm_start=None,
        critic_warmup_steps=0,
    )
    result = train_parkour("ppo", timesteps=64, n_envs=1, out=tmp_path / "run", config=config, progress_bar=False)
    run = tmp_path / "run"
    assert result["timesteps"] == 64
    assert (run / "checkpoints" / "parkour_64_steps.zip").is_file()
    assert list((run / "tb").glob("*/events.out.tfevents.*")) and list((run / "monitor").glob("*.monitor.csv"))
    meta = read_metadata(run / "model.zip")
    assert meta["observation_keys"] == ["proprio", "scan"] and meta["observation_kwargs"]["observe_scan"] is True
    from awesomedog_gym.metrics import run_episode
    from awesomedog_gym.train.policies import make_env_and_policy

    env, policy = make_env_and_policy(str(run / "model.zip"), max_steps=12)
    assert set(env.observation_space.spaces) == {"proprio", "pose", "scan"}  # no camera: the model reads none
    assert policy.keys == ("proprio", "scan")
    assert run_episode(env, policy, seed=0).steps == 12


def test_max_minutes_stops_an_imitation_run_and_still_saves(tmp_path):
    config = _tiny_config(tmp_path, "dagger", imitation={"steps_per_round": 50, "epochs": 1}, max_episode_steps=100)
    result = train_parkour("dagger", timesteps=100_000, out=tmp_path / "run", config=config, progress_bar=False, max_minutes=0.05)
    assert 0 < result["timesteps"] < 100_000
    assert read_metadata(tmp_path / "run" / "model.zip")["timesteps"] == result["timesteps"]


def test_initial_action_centres_the_untrained_ppo_policy_on_the_configured_command():
    import stable_baselines3 as sb3

    from awesomedog_gym.train.parkour_trainer import check_initial_action, set_initial_action

    env = gym.make("AwesomeDog/Parkour-v0", depth=False, observe_scan=True)
    model = sb3.PPO("MultiInputPolicy", env, n_steps=32, batch_size=32, seed=0, device="cpu")
    obs, _ = env.reset(seed=0)
    before, _ = model.predict(obs, deterministic=True)
    set_initial_action(model, [0.5, 0.0, 1.0], [0.3, 1.5, 0.15])
    after, _ = model.predict(obs, deterministic=True)
    assert np.abs(before - [0.5, 0.0, 1.0]).max() > 0.3  # SB3's own start: about (0, 0, 0.5 clipped)
    assert np.abs(after - [0.5, 0.0, 1.0]).max() < 0.05
    assert np.allclose(model.policy.log_std.exp().detach().numpy(), [0.3, 1.5, 0.15], atol=1e-6)
    for bad in ({"mean": [0.5, 0.0]}, {"mean": [0.5, 0.0, 1.0], "std": [0.3, 0.0, 0.1]}, {"mean": [0, 0, "x"], "std": [1, 1, 1]}):
        with pytest.raises(ValueError, match="initial_action"):
            check_initial_action(bad, "cfg")


def test_the_critic_warmup_moves_only_the_value_function_until_its_steps():
    """PPO updates with the actor frozen change the value net and leave the actions (net, head, log std)
    bit for bit; once past ``critic_warmup_steps`` the next update moves the actor."""
    import stable_baselines3 as sb3
    import torch

    from awesomedog_gym.train.parkour_trainer import _critic_warmup, actor_parameters

    model = sb3.PPO("MlpPolicy", gym.make("Pendulum-v1"), n_steps=64, batch_size=32, n_epochs=2, seed=0, device="cpu")
    actor = [p.detach().clone() for p in actor_parameters(model.policy)]
    critic = [p.detach().clone() for p in model.policy.mlp_extractor.value_net.parameters()]
    model.learn(128, callback=_critic_warmup()(10**6))
    assert all(torch.equal(a, p) for a, p in zip(actor, actor_parameters(model.policy)))
    assert not all(torch.equal(c, p) for c, p in zip(critic, model.policy.mlp_extractor.value_net.parameters()))
    model.learn(128, callback=_critic_warmup()(64), reset_num_timesteps=True)
    assert not all(torch.equal(a, p) for a, p in zip(actor, actor_parameters(model.policy)))
    assert all(p.requires_grad for p in actor_parameters(model.policy))


def test_a_warm_start_clones_the_expert_into_the_ppo_policy_before_ppo(tmp_path):
    """``warm_start``: expert-labelled steps fitted into PPO's own policy (same observation keys), saved as
    ``warm_start.zip``; its actions are closer to the expert's than the untrained policy's."""
    config = _tiny_config(
        tmp_path,
        "ppo",
        hyperparams={"n_steps": 32, "batch_size": 32, "n_epochs": 1},
        max_episode_steps=150,
        eval={"freq": 10**6},
        initial_action=None,
        warm_start={"timesteps": 600, "imitation": {"steps_per_round": 300, "epochs": 20, "batch_size": 64}},
        critic_warmup_steps=32,
    )
    result = train_parkour("ppo", timesteps=32, n_envs=1, out=tmp_path / "run", config=config, progress_bar=False)
    warm = result["warm_start"]
    assert warm["timesteps"] == 600 and len(warm["rounds"]) == 2
    assert warm["rounds"][1]["action_error"] < warm["rounds"][0]["action_error"] / 1.5, warm["rounds"]
    meta = read_metadata(tmp_path / "run" / "warm_start.zip")
    assert meta["trained_by"] == "dagger" and meta["observation_keys"] == ["proprio", "scan"]
    meta = read_metadata(tmp_path / "run" / "model.zip")
    assert meta["warm_start"]["timesteps"] == 600 and meta["train_wall_s"] > warm["wall_s"]
    assert list((tmp_path / "run" / "tb" / "warm_start").glob("events.out.tfevents.*"))


@pytest.mark.parametrize(
    "changes, message",
    [
        ({"warm_start": {"timesteps": 0}}, "warm_start.timesteps"),
        ({"warm_start": {"timesteps": 10, "epochs": 3}}, "warm_start 'epochs' unknown"),
        ({"warm_start": {"timesteps": 10, "imitation": {"beta": 2}}}, "imitation beta"),
        ({"warm_start": {"timesteps": 10}, "initial_action": {"mean": [0.5, 0, 1], "std": [0.3, 1, 0.1]}}, "keep one"),
        ({"critic_warmup_steps": -1}, "critic_warmup_steps"),
    ],
)
def test_a_bad_warm_start_is_named(tmp_path, changes, message):
    changes = {"initial_action": None, **changes}
    with pytest.raises(ValueError, match=message):
        load_parkour_config("ppo", _tiny_config(tmp_path, "ppo", **changes))
