"""Training smoke tests (PPO on Walk-v0: train, save, load, same actions), the drop-in gaits
driving Parkour-v0, the observation the gaits rebuild, loading errors, compare and configs."""

import argparse
import json
import re
import zipfile

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import awesomedog_gym  # noqa: E402,F401
from awesomedog_gym.envs.walk import WALK_ENV_ID, WalkEnv  # noqa: E402
from awesomedog_gym.train.gaits import LearnedGait, ResidualGait, load_gait  # noqa: E402
from awesomedog_gym.train.loading import load_sb3_policy  # noqa: E402
from awesomedog_gym.train.metadata import META_MEMBER, ModelFileError, load_sb3_model, read_metadata  # noqa: E402
from awesomedog_gym.train.trainer import learning_rate_schedule, load_config, train  # noqa: E402

TINY = {
    "hyperparams": {"n_steps": 256, "batch_size": 64, "n_epochs": 2, "learning_rate": 3e-4},
    "eval": {"freq": 512, "episodes": 1, "max_steps": 100},
    "checkpoint_freq": 512,
    "vec": "dummy",
    "final_eval": {"terrains": ["flat"], "episodes": 1, "seed": 100, "max_steps": 60},
}


def _tiny_config(tmp_path, task):
    cfg = load_config(task, "ppo")
    cfg.update(TINY)
    cfg["eval_env"] = {**cfg["eval_env"], "command_interval": 1.0}
    path = tmp_path / f"{task}_tiny.json"
    path.write_text(json.dumps({k: v for k, v in cfg.items() if k != "source"}))
    return path


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A residual and a gait model, a few hundred PPO steps each (kept tiny for the test budget)."""
    root = tmp_path_factory.mktemp("train")
    out = {}
    for task, steps in (("residual", 1024), ("gait", 512)):
        res = train(
            task,
            "ppo",
            timesteps=steps,
            seed=0,
            n_envs=1,
            out=root / task,
            config=_tiny_config(root, task),
            progress_bar=False,
            final_eval=task == "residual",
        )
        out[task] = res
    return out


def test_training_writes_the_run_and_the_loaded_model_acts_the_same(trained):
    res = trained["residual"]
    run = res["model_path"].rsplit("/", 1)[0]
    from pathlib import Path

    run = Path(run)
    for rel in ("model.zip", "config.json", "evaluation.json", "eval/evaluations.npz", "best/best_model.zip"):
        assert (run / rel).is_file(), rel
    assert list((run / "checkpoints").glob("residual_*_steps.zip"))
    events = list((run / "tb").rglob("events.out.tfevents.*"))
    assert events
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tags = EventAccumulator(str(events[0].parent)).Reload().Tags()["scalars"]
    assert {"walk/speed_error", "walk/yaw_rate_error"} <= set(tags)  # the tracking errors survive the trimmed infos
    assert list((run / "monitor").glob("*.monitor.csv"))
    evaluation = json.loads((run / "evaluation.json").read_text())
    assert evaluation["overall"]["scripted"]["speed_error"] > 0 and evaluation["overall"]["speed_error_ratio"] > 0
    import mujoco

    config = json.loads((run / "config.json").read_text())
    assert config["cli"]["timesteps"] == 1024
    for written in (
        config["meta"]["provenance"],
        evaluation["meta"]["provenance"],
        read_metadata(run / "model.zip")["provenance"],
    ):
        assert written["versions"]["mujoco"] == mujoco.__version__ and written["versions"]["stable-baselines3"]
        assert written["command"] and written["date"]

    loaded, meta, _ = load_sb3_model(run / "model.zip")
    assert (
        meta["task"] == "residual"
        and meta["obs_dim"] == 46
        and meta["residual_scale"] == load_config("residual", "ppo")["env"]["residual_scale"]
    )
    env = WalkEnv(terrain="steps", residual=True, n_terrains=2)
    obs, _ = env.reset(seed=1)
    batch = []
    for _ in range(20):
        obs, *_ = env.step(env.action_space.sample())
        batch.append(obs)
    batch = np.array(batch)
    a_saved, _ = res["model"].predict(batch, deterministic=True)
    a_loaded, _ = loaded.predict(batch, deterministic=True)
    np.testing.assert_array_equal(a_saved, a_loaded)
    assert not np.allclose(a_loaded, a_loaded[0])  # the policy reacts to its input


def test_checkpoints_and_best_model_load_as_gaits(trained):
    """Every checkpoint and the best model carry the run's metadata with their own step count,
    so each drops into the expert like the final model."""
    import re
    from pathlib import Path

    run = Path(trained["residual"]["model_path"]).parent
    final = read_metadata(run / "model.zip")
    checkpoints = sorted((run / "checkpoints").glob("residual_*_steps.zip"))
    assert len(checkpoints) >= 2  # 1,024 steps, a checkpoint every 512
    for path in [*checkpoints, run / "best" / "best_model.zip"]:
        meta = read_metadata(path)
        assert meta is not None, path
        assert {k: v for k, v in meta.items() if k not in ("timesteps", "train_wall_s")} == {
            k: v for k, v in final.items() if k not in ("timesteps", "train_wall_s")
        }
        steps = re.search(r"_(\d+)_steps", path.name)
        if steps:
            assert meta["timesteps"] == int(steps.group(1))
        assert 0 < meta["timesteps"] <= final["timesteps"]
        gait = ResidualGait.load(path)
        assert gait.meta["timesteps"] == meta["timesteps"]


def test_same_seed_same_model(tmp_path, trained):
    """PPO on CPU with a fixed seed and step count is reproducible: the README's
    ``--timesteps N`` commands rebuild the reported models exactly."""
    import torch

    again = train(
        "residual",
        "ppo",
        timesteps=1024,
        seed=0,
        n_envs=1,
        out=tmp_path / "again",
        config=_tiny_config(tmp_path, "residual"),
        progress_bar=False,
        final_eval=False,
    )
    a = trained["residual"]["model"].policy.state_dict()
    b = again["model"].policy.state_dict()
    assert a.keys() == b.keys()
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_stop_at_steps_rebuilds_a_run_stopped_early(tmp_path):
    """A run stopped at 600 of 1,024 steps (in its third rollout of 256) holds the weights after two
    updates with the learning rate decaying over all 1,024: those of the full run's checkpoint at
    768 steps (saved before the third update), not of a run scheduled over 600."""
    import torch

    cfg = json.loads(_tiny_config(tmp_path, "residual").read_text())
    cfg.update(checkpoint_freq=256, hyperparams={**cfg["hyperparams"], "learning_rate": {"initial": 3e-3, "final": 1e-5}})
    path = tmp_path / "decaying.json"
    path.write_text(json.dumps(cfg))
    kwargs = dict(seed=0, n_envs=1, config=path, progress_bar=False, final_eval=False)
    full = train("residual", "ppo", timesteps=1024, out=tmp_path / "full", **kwargs)
    stopped = train("residual", "ppo", timesteps=1024, stop_at_steps=600, out=tmp_path / "stopped", **kwargs)
    short = train("residual", "ppo", timesteps=600, out=tmp_path / "short", **kwargs)
    assert stopped["timesteps"] == 600 and read_metadata(tmp_path / "stopped" / "model.zip")["timesteps"] == 600
    at_768, _, _ = load_sb3_model(tmp_path / "full" / "checkpoints" / "residual_768_steps.zip")
    a, b = stopped["model"].policy.state_dict(), at_768.policy.state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    c = short["model"].policy.state_dict()
    assert not all(torch.equal(a[k], c[k]) for k in a)  # the schedule over 600 steps decays faster
    assert not all(torch.equal(a[k], v) for k, v in full["model"].policy.state_dict().items())
    with pytest.raises(ValueError, match="stop_at_steps"):
        train("residual", "ppo", timesteps=1024, stop_at_steps=2048, out=tmp_path / "bad", **kwargs)


def test_same_seed_same_model_with_several_envs(tmp_path):
    """The same with several in-process envs (the packaged residual config trains 8), and the
    same model again when those envs step in worker processes (--vec chunked)."""
    import torch

    runs = [
        train(
            "residual",
            "ppo",
            timesteps=1024,
            seed=3,
            n_envs=4,
            out=tmp_path / f"run{i}",
            vec=vec,
            config=_tiny_config(tmp_path, "residual"),
            progress_bar=False,
            final_eval=False,
        )
        for i, vec in enumerate(("dummy", "dummy", "chunked"))
    ]
    a, b, c = (r["model"].policy.state_dict() for r in runs)
    assert runs[0]["model"].n_envs == runs[2]["model"].n_envs == 4 and runs[0]["timesteps"] == 1024
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert all(torch.equal(a[k], c[k]) for k in a)


def test_trimmed_infos_keep_what_training_reads_and_change_no_learning():
    """The training envs' KeepInfoKeys: only the tracking errors stay in ``info``, SB3 still adds
    what it needs (terminal observation, truncation), and PPO learns the same model bit for bit."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import DummyVecEnv

    from awesomedog_gym.train.info_filter import TRAINING_INFO_KEYS, KeepInfoKeys

    def make(trim):
        def _init():
            env = gym.make(WALK_ENV_ID, terrain="steps", n_terrains=2, residual=True, max_episode_steps=40)
            return KeepInfoKeys(env) if trim else env

        return _init

    env = make(True)()
    _, info = env.reset(seed=0)
    assert set(info) <= set(TRAINING_INFO_KEYS)
    _, _, _, _, info = env.step(np.zeros(8, dtype=np.float32))
    assert set(info) == set(TRAINING_INFO_KEYS) and info["speed_error"] >= 0

    venv = DummyVecEnv([make(True)])
    venv.reset()
    for _ in range(40):
        _, _, dones, infos = venv.step(np.zeros((1, 8), dtype=np.float32))
    assert dones[0] and infos[0]["TimeLimit.truncated"] and infos[0]["terminal_observation"].shape == (46,)

    states = []
    for trim in (False, True):
        model = PPO(
            "MlpPolicy", DummyVecEnv([make(trim), make(trim)]), n_steps=64, batch_size=64, n_epochs=2, seed=0, device="cpu"
        )
        model.learn(256)
        states.append(model.policy.state_dict())
    assert all(torch.equal(states[0][k], states[1][k]) for k in states[0])
    with pytest.raises(TypeError, match="keys must be strings"):
        KeepInfoKeys(make(False)(), keys=[1])


def test_normalize_reward_scales_rewards_only_and_saves_a_plain_gait(tmp_path):
    from stable_baselines3.common.vec_env import VecNormalize

    cfg = json.loads(_tiny_config(tmp_path, "residual").read_text())
    cfg["normalize_reward"] = True
    path = tmp_path / "norm.json"
    path.write_text(json.dumps(cfg))
    res = train(
        "residual",
        "ppo",
        timesteps=512,
        seed=0,
        n_envs=1,
        out=tmp_path / "norm",
        config=path,
        progress_bar=False,
        final_eval=False,
    )
    venv = res["model"].get_env()
    assert isinstance(venv, VecNormalize) and venv.norm_reward and not venv.norm_obs
    gait = load_gait(res["model_path"])  # no normalisation statistics needed to drive
    assert isinstance(gait, ResidualGait)


def test_load_gait_tells_the_kinds_apart(trained):
    assert isinstance(load_gait(trained["residual"]["model_path"]), ResidualGait)
    assert isinstance(load_gait(trained["gait"]["model_path"]), LearnedGait)
    with pytest.raises(ModelFileError, match="not a 'residual' gait"):
        ResidualGait.load(trained["gait"]["model_path"])


@pytest.mark.parametrize("task, seconds", [("residual", 3.0), ("gait", 1.5)])
def test_gaits_drive_parkour_without_falling(trained, task, seconds):
    gait = load_gait(trained[task]["model_path"])
    env = gym.make("AwesomeDog/Parkour-v0", gait=gait, depth=False)
    obs, info = env.reset(seed=0)
    for _ in range(int(seconds / env.unwrapped.dt)):
        obs, _, terminated, _, info = env.step(np.array([0.5, 0.0, 1.0], dtype=np.float32))
        assert not terminated
    assert not info["fallen"] and np.all(np.isfinite(obs["proprio"]))
    if task == "residual":
        assert info["progress"] > 0.5  # the scripted gait underneath walks


class _Recorder:
    """Wraps an SB3 model and records the observations it is asked about."""

    def __init__(self, model):
        self.model, self.seen = model, []
        self.observation_space, self.action_space = model.observation_space, model.action_space

    def predict(self, obs, deterministic=True):
        self.seen.append(np.array(obs, copy=True))
        return self.model.predict(obs, deterministic=deterministic)


def test_residual_gait_rebuilds_the_walk_observation(trained):
    model, meta, path = load_sb3_model(trained["residual"]["model_path"])
    rec = _Recorder(model)
    gait = ResidualGait(rec, meta, path)
    scale = meta["residual_scale"]
    env = WalkEnv(terrain="flat", residual=True, command_interval=0.5, residual_scale=scale)
    obs, _ = env.reset(seed=4)
    gait.reset()
    for k in range(60):
        targets = gait.targets(env.command, env._state)
        np.testing.assert_allclose(rec.seen[-1], obs, atol=1e-6, err_msg=f"step {k}")
        expected = np.clip(env._gait_targets + scale * gait.last_action, env._v.ctrl_low, env._v.ctrl_high)
        np.testing.assert_allclose(targets, expected, atol=1e-9)
        obs, *_ = env.step(gait.last_action)


class _Ones:
    """A stand-in policy that always answers a full positive residual."""

    def __init__(self, model):
        self.observation_space, self.action_space = model.observation_space, model.action_space
        self.seen = []

    def predict(self, obs, deterministic=True):
        self.seen.append(np.array(obs, copy=True))
        return np.ones(8, dtype=np.float32), None


def test_residual_fallback_walks_the_scripted_gait_outside_the_training_amplitudes(trained):
    """With ``fallback=("amplitude",)`` the residual acts on amplitudes within training's 1.0-1.3
    and the scripted base walks alone, bit for bit, at the stair's 1.4 (and 1.5); back in range the
    policy sees a zero previous action, which is what was applied. Without fallback it acts everywhere."""
    from awesomedog_gym.train.gaits import base_gait_from_meta

    model, meta, path = load_sb3_model(trained["residual"]["model_path"])
    assert meta["command_ranges"] == {"speed": [-0.5, 1.0], "turn": [-4.0, 4.0], "amplitude": [1.0, 1.3]}
    policy = _Ones(model)
    gait = ResidualGait(policy, meta, path, fallback=("amplitude",))
    plain = ResidualGait(_Ones(model), meta, path)
    scripted = base_gait_from_meta(meta, path)
    env = WalkEnv(terrain="flat", residual=True)
    env.reset(seed=2)
    for g in (gait, plain, scripted):
        g.reset()
    amplitudes = [1.4] * 15 + [1.2] * 15 + [1.5] * 10 + [1.3] * 5
    for k, amp in enumerate(amplitudes):
        command = np.array([0.5, 1.0, amp])
        state = env._state
        base = np.clip(scripted.targets(command, state), gait.low, gait.high)
        out, acted = gait.targets(command, state), plain.targets(command, state)
        with_residual = np.clip(base + gait.residual_scale * np.ones(8, dtype=np.float32), gait.low, gait.high)
        np.testing.assert_array_equal(acted, with_residual, err_msg=f"step {k}")
        np.testing.assert_array_equal(out, base if amp > 1.3 else with_residual, err_msg=f"step {k}")
        assert gait.covers(command) == (amp <= 1.3)
        env.step(np.zeros(8, dtype=np.float32))
    assert gait.fallback_steps == 25 and len(policy.seen) == 20
    prev = slice(-16, -8)  # the previous action in the residual observation (before the base targets)
    assert not policy.seen[0][prev].any() and policy.seen[1][prev].all()  # first step back in range: zero
    gait.reset()
    assert gait.fallback_steps == 0


def test_fallback_errors_and_ranges(trained):
    from awesomedog_gym.train.gaits import check_fallback, training_command_ranges
    from awesomedog_gym.train.trainer import walk_metadata

    assert check_fallback("amplitude, turn") == ("amplitude", "turn") and check_fallback(()) == ()
    with pytest.raises(ValueError, match="unknown fallback command field.*'amp'.*known: speed, turn, amplitude"):
        load_gait(trained["residual"]["model_path"], fallback="amp")
    with pytest.raises(ValueError, match="fallback amplitude needs a residual gait"):
        load_gait(trained["gait"]["model_path"], fallback="amplitude")
    meta = walk_metadata("residual", "ppo", {"amplitude_range": [1.0, 1.4]})
    assert meta["command_ranges"]["amplitude"] == [1.0, 1.4]
    old = {k: v for k, v in meta.items() if k != "command_ranges"}  # a model saved before the ranges were stored
    assert training_command_ranges(old)["amplitude"] == (1.0, 1.4) and training_command_ranges(old)["turn"] == (-4.0, 4.0)
    with pytest.raises(ModelFileError, match="m.zip: command_ranges"):
        training_command_ranges({**meta, "command_ranges": {"speed": [0, 1]}}, "m.zip")


def test_fallback_on_the_command_line(trained, run_cli):
    from awesomedog_gym.cli import build_parser, evaluation_meta
    from awesomedog_gym.train.compare import evaluate_parkour_specs

    path = trained["residual"]["model_path"]
    code, _, err = run_cli(["evaluate", "--gait", path, "--gait-fallback", "amp"])  # refused before any env is built
    assert code == 2 and re.search("unknown fallback command field.*'amp'", err)
    code, _, err = run_cli(["evaluate", "--gait-fallback", "amplitude"])
    assert code == 2 and "--gait-fallback goes with --gait" in err
    args = build_parser().parse_args(
        [
            "evaluate",
            "--gait",
            path,
            "--gait-fallback",
            "amplitude",
            "--seed",
            "100",
            "--expert-config",
            '{"narrow_speed": [0.3, 0.4]}',
            "--start-jitter",
            "0.1",
        ]
    )
    meta = evaluation_meta(args)  # what --json records: enough to rerun the command
    assert (meta["gait"], meta["gait_fallback"], meta["seed"]) == (path, "amplitude", 100)
    assert meta["expert_config"] == {"narrow_speed": [0.3, 0.4]} and meta["start_jitter"] == [0.1, 0.0]
    with pytest.raises(ValueError, match=r"expected expert:gait=PATH\[,fallback=FIELD"):
        evaluate_parkour_specs([f"expert:gait={path},fallbak=amplitude"], "AwesomeDog/Parkour-v0", "course", 1, 0)
    with pytest.raises(ValueError, match="unknown fallback command field.*'spin'"):
        evaluate_parkour_specs([f"expert:gait={path},fallback=amplitude+spin"], "AwesomeDog/Parkour-v0", "course", 1, 0)


def _tiny_residual_with(root, **env_kwargs):
    """A residual trained a few hundred steps with ``env_kwargs`` set in its train and eval envs."""
    cfg = json.loads(_tiny_config(root, "residual").read_text())
    for key in ("env", "eval_env"):
        cfg[key].update(env_kwargs)
    path = root / "extras.json"
    path.write_text(json.dumps(cfg))
    return train(
        "residual", "ppo", timesteps=512, seed=0, n_envs=1, out=root / "run", config=path, progress_bar=False, final_eval=False
    )["model_path"]


def _gait_sees_what_the_env_observes(model_path, **env_kwargs) -> np.ndarray:
    """Drive Walk-v0 steps with the gait of ``model_path`` for 60 steps, asserting that the gait builds the
    env's observation at each; returns the observations the policy saw."""
    model, meta, path = load_sb3_model(model_path)
    rec = _Recorder(model)
    gait = ResidualGait(rec, meta, path)
    env = WalkEnv(terrain="steps", residual=True, command_interval=0.5, residual_scale=meta["residual_scale"], **env_kwargs)
    obs, _ = env.reset(seed=4)
    gait.reset()
    for k in range(60):
        gait.targets(env.command, env._state)
        np.testing.assert_allclose(rec.seen[-1], obs, atol=1e-6, err_msg=f"step {k}")
        obs, *_ = env.step(gait.last_action)
    return np.array(rec.seen)


@pytest.fixture(scope="module")
def contact_model(tmp_path_factory):
    """A residual trained with the foot contacts in its observation."""
    return _tiny_residual_with(tmp_path_factory.mktemp("contacts"), observe_foot_contact=True)


def test_a_contact_aware_residual_gait_feels_the_feet_it_was_trained_with(contact_model):
    from awesomedog_gym.train.compare import evaluate_walk_specs

    meta = read_metadata(contact_model)
    assert meta["obs_dim"] == 50 and meta["observation_layout"][-1] == ["foot_contact", 4, 1.0]
    seen = _gait_sees_what_the_env_observes(contact_model, observe_foot_contact=True)[:, -4:]
    assert set(np.unique(seen)) == {0.0, 1.0}  # feet touch down and lift off
    # compare builds the env the model feels, whatever --env-kwargs say
    row = evaluate_walk_specs(["scripted", str(contact_model)], "flat", 1, 5, env_kwargs={"command_interval": 1.0}, max_steps=30)
    assert [r["summary"]["episodes"] for r in row] == [1, 1]


@pytest.fixture(scope="module")
def scan_model(tmp_path_factory):
    """A residual trained with the height scan in its observation."""
    return _tiny_residual_with(tmp_path_factory.mktemp("scan"), observe_height_scan=True)


def test_a_residual_gait_that_observes_its_period_mean_yaw_rate_builds_it_as_walk_v0_does(tmp_path):
    model_path = _tiny_residual_with(tmp_path, observe_yaw_rate_cycle=True)
    meta = read_metadata(model_path)
    assert meta["obs_dim"] == 47 and meta["observation_layout"][-1] == ["yaw_rate_cycle", 1, 0.25]
    seen = _gait_sees_what_the_env_observes(model_path, observe_yaw_rate_cycle=True, domain_randomization=True)[:, -1]
    assert np.abs(seen).max() > 0.0
    # compare builds the env the model observes, whatever --env-kwargs say
    from awesomedog_gym.train.compare import model_walk_kwargs

    assert model_walk_kwargs(meta)["observe_yaw_rate_cycle"] is True


def test_a_scanning_residual_gait_sees_the_terrain_it_was_trained_with(scan_model):
    from awesomedog_gym.train.compare import evaluate_walk_specs

    meta = read_metadata(scan_model)
    assert meta["obs_dim"] == 64 and meta["observation_layout"][-1] == ["height_scan", 18, 5.0]
    assert load_gait(scan_model).height_scan_pattern is not None
    _gait_sees_what_the_env_observes(scan_model, observe_height_scan=True)
    # on the course the env reads the scan of the track for it
    from awesomedog_gym.height_scan import HeightScanner

    course = gym.make("AwesomeDog/Parkour-v0", depth=False, gait=load_gait(scan_model)).unwrapped
    course.reset(seed=0)
    for _ in range(10):
        course.step(np.array([0.5, 0.0, 1.0], dtype=np.float32))
    r = course.physics.root_qpos
    truth = HeightScanner(course.track.ground_height).scan(course.data.qpos[r : r + 3], course.physics.trunk_rotation())
    np.testing.assert_allclose(course._state.height_scan, truth)
    row = evaluate_walk_specs([str(scan_model)], "steps", 1, 5, env_kwargs={"command_interval": 1.0}, max_steps=30)
    assert row[0]["summary"]["episodes"] == 1


def test_a_scanning_gait_with_another_scan_pattern_is_refused(tmp_path, scan_model):
    from awesomedog_gym.train.metadata import write_metadata

    bad = tmp_path / "other_scan.zip"
    bad.write_bytes(open(scan_model, "rb").read())
    meta = read_metadata(bad)
    meta["height_scan_pattern"]["forward"][0] = -0.4
    meta.pop("format"), meta.pop("version")
    write_metadata(bad, meta)
    with pytest.raises(ModelFileError, match=r"other_scan.zip: height scan pattern .*-0.4.* differs"):
        load_gait(bad)
    meta.pop("height_scan_pattern")
    write_metadata(bad, meta)
    with pytest.raises(
        ModelFileError, match=r"other_scan.zip: the model reads a height scan but its stored pattern is unreadable"
    ):
        load_gait(bad)


# ----------------------------------------------------------------------------- bad input
def test_missing_file(tmp_path):
    missing = tmp_path / "nope.zip"
    for load in (load_gait, lambda p: load_sb3_policy(p, WalkEnv())):
        with pytest.raises(ModelFileError, match="nope.zip does not exist"):
            load(missing)


@pytest.mark.parametrize("content", [b"not a zip at all", b"PK\x03\x04garbage"])
def test_corrupt_file(tmp_path, content):
    bad = tmp_path / "corrupt.zip"
    bad.write_bytes(content)
    with pytest.raises(ModelFileError, match=r"corrupt.zip.*(not a stable-baselines3 model|corrupt)"):
        load_gait(bad)
    with pytest.raises(ModelFileError, match="corrupt.zip"):
        load_sb3_policy(bad, WalkEnv())


def test_truncated_model_file(tmp_path, trained):
    data = open(trained["residual"]["model_path"], "rb").read()
    bad = tmp_path / "truncated.zip"
    bad.write_bytes(data[: len(data) // 2])
    with pytest.raises(ModelFileError, match="truncated.zip"):
        load_gait(bad)


@pytest.fixture(scope="module")
def pendulum_model(tmp_path_factory):
    from stable_baselines3 import PPO

    path = tmp_path_factory.mktemp("pend") / "pendulum_ppo.zip"
    PPO("MlpPolicy", gym.make("Pendulum-v1"), n_steps=64, batch_size=32, device="cpu").save(path)
    return path


def test_model_for_another_observation_space(pendulum_model, trained):
    env = gym.make("AwesomeDog/ParkourJoint-v0", depth=False)
    with pytest.raises(
        ModelFileError,
        match=r"pendulum_ppo.zip was trained for observations Box\(3,\), but this env gives Dict\(.*proprio: Box\(38,\)",
    ):
        load_sb3_policy(pendulum_model, env)
    with pytest.raises(ModelFileError, match="pendulum_ppo.zip has no awesomedog gait metadata"):
        load_gait(pendulum_model)
    # a Walk-v0 gait used as a parkour agent: named, with the hint to use it as a gait
    with pytest.raises(ModelFileError, match=r"Box\(46,\).*residual gait"):
        load_sb3_policy(trained["residual"]["model_path"], env)
    with pytest.raises(ModelFileError, match=r"Box\(38,\)"):
        load_sb3_policy(trained["gait"]["model_path"], WalkEnv(residual=True))


def test_gait_with_another_observation_layout(tmp_path, trained):
    from awesomedog_gym.train.metadata import write_metadata

    src = trained["residual"]["model_path"]
    bad = tmp_path / "old_layout.zip"
    bad.write_bytes(open(src, "rb").read())
    meta = read_metadata(bad)
    meta["observation_layout"] = meta["observation_layout"][:-1]
    meta.pop("format"), meta.pop("version")
    write_metadata(bad, meta)
    with zipfile.ZipFile(bad) as z:
        assert z.namelist().count(META_MEMBER) == 1
    with pytest.raises(ModelFileError, match=r"old_layout.zip: observation layout .* does not match .*gait_targets:8"):
        load_gait(bad)


@pytest.mark.parametrize("period", [None, 0.0, float("nan"), "0.4"])
def test_gait_without_a_valid_phase_period_names_the_file(tmp_path, trained, period):
    """The gait's clock cannot be guessed: a model whose metadata lacks it is refused, not run on a made-up period."""
    from awesomedog_gym.train.metadata import write_metadata

    bad = tmp_path / "no_clock.zip"
    bad.write_bytes(open(trained["residual"]["model_path"], "rb").read())
    meta = read_metadata(bad)
    if period is None:
        meta.pop("phase_period")
    else:
        meta["phase_period"] = period
    meta.pop("format"), meta.pop("version")
    write_metadata(bad, meta)
    with pytest.raises(ModelFileError, match=r"no_clock.zip: its metadata has no valid phase_period"):
        load_gait(bad)


def test_load_sb3_policy_for_a_parkour_agent(tmp_path):
    from stable_baselines3 import PPO

    env = gym.make("AwesomeDog/ParkourJoint-v0", depth=False)
    path = tmp_path / "joint_agent"
    PPO("MultiInputPolicy", env, n_steps=64, batch_size=32, device="cpu").save(path)
    policy = load_sb3_policy(path, env)  # ".zip" added as SB3 does
    obs, _ = env.reset(seed=0)
    action, _ = policy.predict(obs)
    assert action.shape == (8,)
    with pytest.raises(
        ModelFileError, match=r"joint_agent.zip was trained for observations .*proprio: Box\(38,\).*proprio: Box\(33,\)"
    ):
        load_sb3_policy(path, gym.make("AwesomeDog/Parkour-v0", depth=False))


# ----------------------------------------------------------------------------- compare, configs
def test_compare_walk_table_and_plots(trained, tmp_path, capsys):
    from awesomedog_gym.train.compare import compare_main, learning_curves

    run = trained["residual"]["model_path"].rsplit("/", 1)[0]
    args = argparse.Namespace(
        policies=["scripted", trained["residual"]["model_path"], trained["gait"]["model_path"]],
        env=WALK_ENV_ID,
        track="course",
        terrain="flat",
        episodes=2,
        seed=0,
        max_steps=40,
        plot=str(tmp_path / "cmp.png"),
        runs=[run],
        json=str(tmp_path / "cmp.json"),
        quiet=True,
        env_kwargs=None,
    )
    assert compare_main(args) == 0
    out = capsys.readouterr().out
    assert "speed err" in out and "scripted" in out and out.count("model.zip") == 2
    assert (tmp_path / "cmp.png").stat().st_size > 1000 and (tmp_path / "cmp_curves.png").stat().st_size > 1000
    rows = json.loads((tmp_path / "cmp.json").read_text())["rows"]
    # same seeds: the scripted gait and the (nearly zero) residual see the same commands
    assert [e["seed"] for e in rows[0]["episodes"]] == [e["seed"] for e in rows[1]["episodes"]] == [0, 1]
    assert [r["policy"] for r in rows] == args.policies
    curves = learning_curves(run)  # what cmp_curves.png draws: the run's evaluations and its training episodes
    steps, returns = curves["eval_return"]
    assert len(steps) == len(returns) >= 1 and steps[-1] <= trained["residual"]["timesteps"]
    assert len(curves["train_return"][0]) >= 1


def test_compare_runs_each_model_with_its_own_action_scale(trained):
    """--env-kwargs set the commands and terrain; a model's residual scale comes from its metadata."""
    from awesomedog_gym.envs.walk import DEFAULT_RESIDUAL_SCALE
    from awesomedog_gym.train.compare import evaluate_walk_specs
    from awesomedog_gym.train.evaluate import run_walk_episode, sb3_predictor

    path = trained["residual"]["model_path"]
    meta = read_metadata(path)
    assert meta["residual_scale"] != DEFAULT_RESIDUAL_SCALE  # the packaged config trains with its own scale
    row = evaluate_walk_specs([path], "flat", 1, 5, env_kwargs={"command_interval": 1.0}, max_steps=40)[0]
    predict = sb3_predictor(load_sb3_model(path)[0])

    def speed_error(scale):
        env = gym.make(
            WALK_ENV_ID,
            terrain="flat",
            residual=True,
            residual_scale=scale,
            phase_period=meta["phase_period"],
            command_interval=1.0,
            max_episode_steps=40,
        )
        return run_walk_episode(env, predict, 5)["speed_error"]

    assert row["episodes"][0]["speed_error"] == speed_error(meta["residual_scale"]) != speed_error(DEFAULT_RESIDUAL_SCALE)


def test_compare_reports_bad_policies(tmp_path, run_cli):
    code, out, err = run_cli(
        ["compare", "scripted", tmp_path / "missing.zip", "--env", WALK_ENV_ID, "--episodes", 1, "--max-steps", 5]
    )
    assert code == 2 and "missing.zip does not exist" in err
    assert out == ""  # refused before the first policy ran


@pytest.mark.parametrize("text, message", [("{terrain: 1", "not valid JSON"), ("[1, 2]", "the top level must be an object")])
def test_compare_rejects_bad_env_kwargs(run_cli, text, message):
    code, _, err = run_cli(["compare", "scripted", "--env", WALK_ENV_ID, "--episodes", 1, "--max-steps", 5, "--env-kwargs", text])
    assert code == 2 and f"--env-kwargs: {message}" in err


def test_compare_on_parkour_with_sb3_and_scripted(tmp_path, capsys):
    from stable_baselines3 import PPO

    from awesomedog_gym.train.compare import compare_main

    env = gym.make("AwesomeDog/Parkour-v0", depth=False)
    path = tmp_path / "cmd_agent.zip"
    PPO("MultiInputPolicy", env, n_steps=64, batch_size=32, device="cpu").save(path)
    args = argparse.Namespace(
        policies=["scripted", str(path)],
        env="AwesomeDog/Parkour-v0",
        track="course",
        terrain="flat",
        episodes=1,
        seed=0,
        max_steps=50,
        plot=None,
        runs=[],
        json=None,
        quiet=True,
        env_kwargs='{"depth": false}',
    )
    assert compare_main(args) == 0
    out = capsys.readouterr().out
    assert "finished" in out and "cmd_agent.zip" in out
    from awesomedog_gym.train.policies import build_policy  # what `awesomedog evaluate --policy PATH` drives with

    policy = build_policy(str(path), env)
    assert policy.predict(env.reset(seed=0)[0])[0].shape == (3,)


def test_config_errors(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(ValueError, match="bad.json: not valid JSON"):
        load_config("residual", "ppo", bad)
    with pytest.raises(ValueError, match="does not exist"):
        load_config("residual", "ppo", tmp_path / "none.json")
    with pytest.raises(ValueError, match="is a residual/ppo config, not gait/ppo"):
        load_config("gait", "ppo", _tiny_config(tmp_path, "residual"))
    for task in ("gait", "residual"):
        for algo in ("ppo", "sac"):
            assert load_config(task, algo)["hyperparams"]
    from awesomedog_gym.train.trainer import make_vec_env

    with pytest.raises(ValueError, match="vec must be one of dummy, subproc, chunked, got 'dumy'"):
        make_vec_env([], "dumy")  # not quietly in-process


def test_config_sets_envs_steps_and_a_decaying_learning_rate(tmp_path):
    """The config's n_envs, timesteps and vec are the defaults; an {"initial", "final"} learning rate
    decays linearly over the run and the optimiser uses it."""
    from awesomedog_gym.train.vec_env import ChunkedSubprocVecEnv

    cfg = json.loads(_tiny_config(tmp_path, "residual").read_text())
    cfg.update(n_envs=2, timesteps=1024, vec="chunked")
    cfg["hyperparams"]["learning_rate"] = {"initial": 1e-3, "final": 1e-4}
    path = tmp_path / "decay.json"
    path.write_text(json.dumps(cfg))
    res = train("residual", "ppo", seed=0, out=tmp_path / "run", config=path, progress_bar=False, final_eval=False)
    model = res["model"]
    assert model.n_envs == 2 and model.num_timesteps == 1024 and isinstance(model.get_env(), ChunkedSubprocVecEnv)
    assert model.lr_schedule(1.0) == pytest.approx(1e-3) and model.lr_schedule(0.0) == pytest.approx(1e-4)
    # two updates of 2 x 256 steps, each at the rate after its rollout: the last one at the final rate
    assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(1e-4)
    bad = tmp_path / "bad_envs.json"
    bad.write_text(json.dumps({**cfg, "n_envs": 0}))
    with pytest.raises(ValueError, match="bad_envs.json: n_envs must be a whole number >= 1, got 0"):
        load_config("residual", "ppo", bad)
    bad.write_text(json.dumps({**cfg, "vec": "threads"}))
    with pytest.raises(ValueError, match="bad_envs.json: vec must be one of dummy, subproc, chunked, got 'threads'"):
        load_config("residual", "ppo", bad)


@pytest.mark.parametrize(
    "value, message",
    [
        ({"initial": 1e-3}, "exactly the fields 'initial' and 'final'"),
        ({"initial": 1e-3, "final": -1}, "numbers in"),
        ("fast", "must be a number"),
        (0.0, "must be a number"),
    ],
)
def test_bad_learning_rate(value, message):
    with pytest.raises(ValueError, match=message):
        learning_rate_schedule(value, "my.json")


def test_cli_parsers():
    from awesomedog_gym.train.cli import add_compare_parser, add_train_parser

    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="verb")
    add_train_parser(sub)
    add_compare_parser(sub)
    a = p.parse_args(
        [
            "train",
            "residual",
            "--algo",
            "sac",
            "--timesteps",
            "10",
            "--seed",
            "3",
            "--n-envs",
            "2",
            "--out",
            "x",
            "--config",
            "c.json",
        ]
    )
    assert (a.task, a.algo, a.timesteps, a.seed, a.n_envs, a.out, a.config) == ("residual", "sac", 10, 3, 2, "x", "c.json")
    c = p.parse_args(["compare", "expert", "expert:gait=m.zip", "m2.zip", "--plot", "p.png"])
    assert c.policies == ["expert", "expert:gait=m.zip", "m2.zip"] and c.plot == "p.png"


def test_compare_expert_with_a_residual_gait(trained, run_cli, tmp_path):
    """`expert:gait=PATH` on Parkour-v0: the env walks with the residual gait, the expert commands it."""
    spec = f"expert:gait={trained['residual']['model_path']},fallback=amplitude"
    argv = ["compare", spec, "--episodes", 1, "--max-steps", 100, "--quiet", "--json", tmp_path / "cmp.json"]
    code, out, _ = run_cli([*argv, "--expert-config", '{"narrow_speed": [0.3, 0.4]}'])
    assert code == 0 and "expert:gait=" in out
    payload = json.loads((tmp_path / "cmp.json").read_text())
    assert payload["expert_config"] == {"narrow_speed": [0.3, 0.4]}
    (episode,) = payload["rows"][0]["episodes"]
    assert episode["progress"] > 0.5  # 2 s of the expert driving the residual gait: it walked up the start corridor
    code, _, err = run_cli([*argv, "--expert-config", '{"narrow_speed": [0.3]}'])
    assert code == 2 and "narrow_speed must be (speed m/s, clearance m)" in err


def test_cycle_error_averages_out_a_swing_within_the_period_but_not_a_bias():
    from awesomedog_gym.train.evaluate import cycle_error

    period = 20
    t = np.arange(200)
    swing = 0.3 + 0.5 * np.sin(2 * np.pi * t / period)  # mean 0.3, swinging +-0.5 within each period
    target = np.full(200, 0.3)
    assert np.mean(np.abs(swing - target)) > 0.3  # the instantaneous error sees the swing
    assert cycle_error(swing, target, period) < 1e-9
    assert cycle_error(swing - 0.2, target, period) == pytest.approx(0.2)  # a bias stays
    assert cycle_error(swing[:10], target[:10], period) == pytest.approx(np.mean(np.abs(swing[:10] - 0.3)))


def test_terrain_seed_per_env_gives_each_training_env_terrains_of_its_own(tmp_path):
    from awesomedog_gym.train.trainer import TERRAIN_SEED_STRIDE, load_config, training_env_kwargs

    base = {"terrain": "steps", "n_terrains": 2, "terrain_seed": 0}
    assert training_env_kwargs(base, 3, False) == base  # off: every env builds the same variants
    kwargs = [training_env_kwargs(base, i, True) for i in range(3)]
    assert [k["terrain_seed"] for k in kwargs] == [0, TERRAIN_SEED_STRIDE, 2 * TERRAIN_SEED_STRIDE]
    profiles = [tuple(np.round(v.zs, 6)) for k in kwargs for v in WalkEnv(**k).variants]
    assert len(set(profiles)) == 6  # 3 envs x 2 variants, all different
    assert all(k["terrain_seed"] not in (1, 2) for k in kwargs[1:])  # clear of the evaluation terrains
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"terrain_seed_per_env": "yes"}))
    with pytest.raises(ValueError, match="terrain_seed_per_env must be true or false, got 'yes'"):
        load_config("residual", "ppo", bad)
