"""The envs in the Gymnasium / SB3 ecosystem: gym.register_envs and the ``module:id`` form,
gymnasium's RecordVideo headless (the video extra), rl-baselines3-zoo with hyperparams/ppo.yml."""

import ctypes.util
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import awesomedog_gym

ROOT = Path(__file__).resolve().parents[1]
ZOO_HYPERPARAMS = ROOT / "hyperparams" / "ppo.yml"
WALK = "AwesomeDog/Walk-v0"


def test_register_envs_names_the_package_and_registers_every_env():
    gym.register_envs(awesomedog_gym)
    for env_id in ("AwesomeDog/Parkour-v0", "AwesomeDog/ParkourJoint-v0", WALK):
        assert env_id in gym.registry


def test_module_prefixed_id_imports_the_package_in_a_fresh_interpreter():
    """``gym.make("awesomedog_gym:AwesomeDog/Parkour-v0")`` where nothing imported the package."""
    code = (
        "import gymnasium as gym\n"
        "assert 'AwesomeDog/Parkour-v0' not in gym.registry\n"
        "env = gym.make('awesomedog_gym:AwesomeDog/Parkour-v0', depth=False)\n"
        "print(type(env.unwrapped).__name__, env.spec.id, env.spec.max_episode_steps)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["ParkourEnv", "AwesomeDog/Parkour-v0", str(awesomedog_gym.LAP_LIMIT_STEPS)]


@pytest.mark.skipif(
    os.environ.get("MUJOCO_GL") == "egl" and ctypes.util.find_library("EGL") is None, reason="headless rendering needs libEGL"
)
def test_record_video_writes_an_mp4_headless(tmp_path):
    import imageio
    from gymnasium.wrappers import RecordVideo

    frames = 10
    env = gym.make("AwesomeDog/Parkour-v0", render_mode="rgb_array", width=160, height=120, depth=False)
    env = RecordVideo(
        env, str(tmp_path / "videos"), episode_trigger=lambda episode: True, video_length=frames, disable_logger=True
    )
    env.reset(seed=0)
    for _ in range(frames + 2):
        env.step(env.action_space.sample())
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert [v.name for v in videos] == ["rl-video-episode-0.mp4"]
    reader = imageio.get_reader(videos[0], "ffmpeg")
    read = np.stack([frame for frame in reader])  # list(reader) asks its length: inf for ffmpeg
    assert read.shape == (frames, 120, 160, 3)
    assert reader.get_meta_data()["fps"] == env.metadata["render_fps"] == 50
    assert read.std() > 10  # a picture of the scene, not a blank frame


def zoo_entry() -> dict:
    yaml = pytest.importorskip("yaml")
    return yaml.safe_load(ZOO_HYPERPARAMS.read_text())[WALK]


def test_zoo_hyperparams_are_the_gait_ppo_config():
    """hyperparams/ppo.yml repeats train/configs/gait_ppo.json in the zoo's format: they must agree."""
    from awesomedog_gym.train.trainer import load_config

    cfg = load_config("gait", "ppo")
    entry = zoo_entry()
    zoo_only = {"n_envs", "n_timesteps", "policy", "policy_kwargs", "env_kwargs"}
    assert {k: v for k, v in entry.items() if k not in zoo_only} == cfg["hyperparams"]
    assert eval(entry["policy_kwargs"], {"__builtins__": {}, "dict": dict}) == cfg["policy_kwargs"]  # as the zoo reads it
    assert entry["env_kwargs"] == cfg["env"] == cfg["eval_env"]  # the zoo evaluates on its training kwargs
    assert (entry["n_envs"], entry["n_timesteps"], entry["policy"]) == (cfg["n_envs"], cfg["timesteps"], "MlpPolicy")


@pytest.mark.slow
def test_rl_zoo_trains_walk_from_the_hyperparams_file(tmp_path):
    pytest.importorskip("rl_zoo3")
    from stable_baselines3 import PPO

    entry = zoo_entry()
    cmd = [
        sys.executable,
        "-m",
        "rl_zoo3.train",
        "--algo",
        "ppo",
        "--env",
        WALK,
        "--gym-packages",
        "awesomedog_gym",
        "--conf-file",
        str(ZOO_HYPERPARAMS),
        "-n",
        "256",
        "--device",
        "cpu",
        "--seed",
        "0",
        "-f",
        str(tmp_path),
    ]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert out.returncode == 0, out.stderr[-2000:]
    model = PPO.load(tmp_path / "ppo" / "AwesomeDog-Walk-v0_1" / "AwesomeDog-Walk-v0.zip", device="cpu")
    # -n 256 is less than one rollout: the zoo collects one (n_envs x n_steps) and updates once
    assert model.num_timesteps == entry["n_envs"] * entry["n_steps"]
    assert (model.n_steps, model.batch_size, model.n_epochs, model.gamma) == (
        entry["n_steps"],
        entry["batch_size"],
        entry["n_epochs"],
        entry["gamma"],
    )
    walk = gym.make(WALK, **entry["env_kwargs"])
    assert model.observation_space.shape == walk.observation_space.shape
    assert model.action_space.shape == walk.action_space.shape
