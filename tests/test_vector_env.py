"""The native vector envs (gym.make_vec's vector_entry_point) step as a SyncVectorEnv of the same
envs does, bit for bit, and SB3 trains on them through NativeVecEnv as on a DummyVecEnv."""

import gymnasium as gym
import gymnasium.wrappers.common
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import awesomedog_gym  # noqa: F401
from awesomedog_gym.envs.vector import DogVectorEnv, batch_gait_default

# Short episodes (the time limit) and random actions, so that falls, truncations and resets happen.
CASES = {
    "AwesomeDog/Parkour-v0": dict(depth=False, start_jitter=(0.2, 0.3), odometry_noise=0.05),
    "AwesomeDog/ParkourJoint-v0": dict(depth=False, reset_noise_scale=0.1),
    "AwesomeDog/Walk-v0": dict(terrain="mix", n_terrains=3, residual=True),
}


@pytest.fixture(autouse=True)
def gymnasium_time_limit(monkeypatch):
    """gym.make with Gymnasium's own TimeLimit: importing RL Zoo (tests/test_ecosystem.py) swaps in its
    patched one, which adds info["TimeLimit.truncated"] and leaves truncated False at a terminal step."""
    original = gymnasium.wrappers.common.TimeLimit
    while original.__module__ != "gymnasium.wrappers.common":
        original = original.__bases__[0]
    monkeypatch.setattr(gymnasium.wrappers, "TimeLimit", original)  # what gym.make wraps with


def _assert_same(a, b, where: str) -> None:
    """Equal values, dtypes and keys, recursively (dicts of arrays, object arrays of dicts)."""
    if isinstance(a, (tuple, list)):
        assert type(a) is type(b) and len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, dict):
        assert isinstance(b, dict) and list(a) == list(b), f"{where}: keys {list(a)} != {list(b)}"
        for k in a:
            _assert_same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert b.dtype == object and a.shape == b.shape, where
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_same(x, y, f"{where}[{i}]")
    elif isinstance(a, np.ndarray):
        assert a.dtype == b.dtype, f"{where}: dtype {a.dtype} != {b.dtype}"
        np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert a == b and type(a) is type(b), f"{where}: {a!r} != {b!r}"


def _pair(env_id: str, n: int, autoreset_mode=AutoresetMode.NEXT_STEP, limit: int = 20):
    kw = CASES[env_id]
    native = gym.make_vec(env_id, num_envs=n, max_episode_steps=limit, num_threads=2, autoreset_mode=autoreset_mode, **kw)
    sync = gym.make_vec(
        env_id,
        num_envs=n,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": autoreset_mode},
        max_episode_steps=limit,
        **kw,
    )
    return native, sync


@pytest.mark.parametrize("env_id", sorted(CASES))
def test_native_vector_env_steps_as_sync_vector_env(env_id):
    native, sync = _pair(env_id, n=3)
    try:
        assert isinstance(native, DogVectorEnv)
        assert native.observation_space == sync.observation_space and native.action_space == sync.action_space
        _assert_same(native.reset(seed=5), sync.reset(seed=5), "reset")
        rng = np.random.default_rng(1)
        ended = 0
        for k in range(50):
            actions = rng.uniform(native.action_space.low, native.action_space.high).astype(np.float32)
            a, b = native.step(actions), sync.step(actions)
            _assert_same(a, b, f"step {k}")
            ended += int(a[2].sum() + a[3].sum())
        assert ended >= 3  # resets were exercised
    finally:
        native.close()
        sync.close()


def test_same_step_autoreset_and_reset_mask_as_sync_vector_env():
    native, sync = _pair("AwesomeDog/Parkour-v0", n=2, autoreset_mode=AutoresetMode.SAME_STEP, limit=7)
    try:
        _assert_same(native.reset(seed=0), sync.reset(seed=0), "reset")
        actions = np.array([[1.0, 0.0, 1.0], [0.5, 3.0, 1.2]], dtype=np.float32)
        finals = 0
        for k in range(16):
            a, b = native.step(actions), sync.step(actions)
            _assert_same(a, b, f"step {k}")
            finals += int("final_obs" in a[4])
        assert finals == 2  # the time limit ended both envs at steps 7 and 14
        mask = np.array([False, True])
        _assert_same(
            native.reset(seed=9, options={"reset_mask": mask}), sync.reset(seed=9, options={"reset_mask": mask}), "masked"
        )
        _assert_same(native.step(actions), sync.step(actions), "after the masked reset")
    finally:
        native.close()
        sync.close()


def test_threads_and_the_batched_gait_give_the_same_steps():
    """One thread or three, the gaits one by one or batched: the same steps (and a sync vector env's)."""
    kw = dict(depth=False, start_jitter=(0.2, 0.3))
    envs = [
        gym.make_vec("AwesomeDog/Parkour-v0", num_envs=5, num_threads=t, batch_gait=b, max_episode_steps=12, **kw)
        for t, b in ((1, False), (3, False), (1, True), (3, True))
    ]
    envs.append(gym.make_vec("AwesomeDog/Parkour-v0", num_envs=5, vectorization_mode="sync", max_episode_steps=12, **kw))
    assert [e._gait_batch is not None for e in envs[:4]] == [False, False, True, True]
    try:
        first = envs[0].reset(seed=2)
        for e in envs[1:]:
            _assert_same(first, e.reset(seed=2), "reset")
        rng = np.random.default_rng(0)
        for k in range(30):
            actions = rng.uniform(envs[0].action_space.low, envs[0].action_space.high).astype(np.float32)
            first = envs[0].step(actions)
            for e in envs[1:]:
                _assert_same(first, e.step(actions), f"step {k}")
    finally:
        for e in envs:
            e.close()


def test_the_gaits_batch_by_default_on_one_thread_from_8_envs_and_beyond_8_per_thread_on_more():
    assert [batch_gait_default(n, 1) for n in (7, 8, 16)] == [False, True, True]
    assert [batch_gait_default(n, 2) for n in (8, 16, 17, 32)] == [False, False, True, True]
    env = gym.make_vec("AwesomeDog/Parkour-v0", num_envs=8, num_threads=2, depth=False)
    try:
        assert env._gait_batch is None  # the scalar gaits run on the threads
    finally:
        env.close()


def test_info_merge_by_key_is_gymnasiums_merge_by_env():
    """The by-key merge gives what VectorEnv._add_info env by env gives, and falls back to it where
    the envs' infos differ in keys, types or dtypes."""
    env = gym.make_vec("AwesomeDog/ParkourJoint-v0", num_envs=3, num_threads=1, depth=False)
    try:
        same = [
            {
                "t": 0.5 * i,
                "ok": i > 0,
                "n": i,
                "v": np.arange(3.0) + i,
                "c": {"s": "x", "i": i},
                "o": None,
                "e": {},
                "t2": -1.5 * i,  # Python scalars of one type merge as one array: a second float, int, bool
                "n2": 7 - i,
                "ok2": i == 1,
                "f32": np.float32(i),
            }
            for i in range(3)
        ]
        cases = {
            "same keys and types": same,
            "a key missing": [same[0], {k: v for k, v in same[1].items() if k != "n"}, same[2]],
            "an int among floats": [same[0], {**same[1], "t": 1}, same[2]],
            "a float32 array among float64 ones": [same[0], {**same[1], "v": np.zeros(3, dtype=np.float32)}, same[2]],
            "one key": [{"t": float(i)} for i in range(3)],
            "no keys": [{} for _ in range(3)],
        }
        for name, infos in cases.items():
            _assert_same(env._merge_infos(infos), env._add_info_all(infos), name)
    finally:
        env.close()


def test_depth_images_on_threads_are_a_sync_vector_envs():
    """Each env casts its depth image on its thread (its own camera and model): the same images."""
    kw = dict(depth=(16, 12), depth_every=2, start_jitter=(0.2, 0.3))
    native = gym.make_vec("AwesomeDog/Parkour-v0", num_envs=3, num_threads=2, **kw)
    sync = gym.make_vec("AwesomeDog/Parkour-v0", num_envs=3, vectorization_mode="sync", **kw)
    try:
        _assert_same(native.reset(seed=1), sync.reset(seed=1), "reset")
        actions = np.array([[1.0, 0.0, 1.0], [0.5, -3.0, 1.2], [0.0, 6.0, 1.0]], dtype=np.float32)
        for k in range(6):
            a, b = native.step(actions), sync.step(actions)
            _assert_same(a, b, f"step {k}")
        assert (a[0]["depth"] > 0).any()  # the cones and the ground are seen
    finally:
        native.close()
        sync.close()


def test_bad_action_and_bad_sizes_are_refused():
    venv = gym.make_vec("AwesomeDog/Parkour-v0", num_envs=2, depth=False)
    try:
        venv.reset(seed=0)
        with pytest.raises(ValueError, match="finite"):
            venv.step(np.array([[1.0, 0.0, 1.0], [np.nan, 0.0, 1.0]]))
        with pytest.raises(ValueError, match="one row per env"):
            venv.step(np.zeros((3, 3)))
    finally:
        venv.close()
    with pytest.raises(ValueError, match="num_envs"):
        gym.make_vec("AwesomeDog/Parkour-v0", num_envs=0, vectorization_mode="vector_entry_point", depth=False)


# ---------------------------------------------------------------------------------------- SB3
sb3 = pytest.importorskip("stable_baselines3")


def test_sb3_adapter_steps_as_dummy_vec_env():
    from stable_baselines3.common.vec_env import DummyVecEnv

    from awesomedog_gym.train.native_vec import NativeVecEnv

    kw = dict(depth=False, start_jitter=(0.2, 0.3))
    native = NativeVecEnv.make("AwesomeDog/Parkour-v0", n_envs=3, max_episode_steps=9, **kw)
    dummy = DummyVecEnv([lambda: gym.make("AwesomeDog/Parkour-v0", max_episode_steps=9, **kw) for _ in range(3)])
    try:
        for v in (native, dummy):
            v.seed(4)
        _assert_same(native.reset(), dummy.reset(), "reset")
        rng = np.random.default_rng(3)
        n_done = 0
        for k in range(20):
            actions = rng.uniform(native.action_space.low, native.action_space.high, (3, 3)).astype(np.float32)
            a, b = native.step(actions), dummy.step(actions)
            for x, y, what in zip(a[:3], b[:3], ("obs", "rewards", "dones")):
                _assert_same(x, y, f"step {k} {what}")
            for ia, ib in zip(a[3], b[3]):
                assert ("terminal_observation" in ia) == ("terminal_observation" in ib)
                if "terminal_observation" in ia:
                    _assert_same(ia["terminal_observation"], ib["terminal_observation"], f"step {k} terminal")
                    assert ia["TimeLimit.truncated"] == ib["TimeLimit.truncated"]
            n_done += int(a[2].sum())
        assert n_done == 6  # every env ended twice by the time limit
    finally:
        native.close()
        dummy.close()


def test_ppo_trains_on_the_native_vector_env():
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecMonitor

    from awesomedog_gym.train.native_vec import NativeVecEnv

    venv = VecMonitor(NativeVecEnv.make("AwesomeDog/Parkour-v0", n_envs=2, max_episode_steps=20, depth=False))
    try:
        model = PPO("MultiInputPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, seed=0, device="cpu")
        before = [p.detach().clone() for p in model.policy.parameters()]
        model.learn(total_timesteps=64)
        assert model.num_timesteps == 64
        assert any(not np.array_equal(b.numpy(), p.detach().numpy()) for b, p in zip(before, model.policy.parameters()))
        assert [info["l"] for info in model.ep_info_buffer] == [20, 20]  # 32 steps per env: one 20-step episode each
    finally:
        venv.close()
