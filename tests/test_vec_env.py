"""ChunkedSubprocVecEnv behaves as a DummyVecEnv over the same env functions."""

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.monitor import Monitor  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from awesomedog_gym.train.vec_env import ChunkedSubprocVecEnv  # noqa: E402


def _make(i: int):
    def init():
        from awesomedog_gym import WALK_ENV_ID  # importing the package registers the envs

        # short episodes and varied terrain so that resets and falls happen within the test
        return Monitor(
            gym.make(WALK_ENV_ID, terrain="mix", n_terrains=3, residual=True, terrain_seed=i, max_episode_steps=15 + 4 * i)
        )

    return init


def test_same_steps_resets_and_infos_as_dummy_vec_env():
    fns = [_make(i) for i in range(5)]
    dummy, chunked = DummyVecEnv(fns), ChunkedSubprocVecEnv(fns, n_workers=2)
    try:
        assert [len(c) for c in chunked.chunks] == [2, 3] or [len(c) for c in chunked.chunks] == [3, 2]
        for v in (dummy, chunked):
            v.seed(7)
        np.testing.assert_array_equal(dummy.reset(), chunked.reset())
        rng = np.random.default_rng(0)
        n_done = 0
        for k in range(40):
            actions = rng.uniform(-1, 1, (5, 8)).astype(np.float32)
            a, b = dummy.step(actions), chunked.step(actions)
            for x, y in zip(a[:3], b[:3]):  # observations, rewards, dones
                np.testing.assert_array_equal(x, y, err_msg=f"step {k}")
            for ia, ib in zip(a[3], b[3]):
                assert ia.keys() == ib.keys()
                if "terminal_observation" in ia:
                    np.testing.assert_array_equal(ia["terminal_observation"], ib["terminal_observation"])
                    assert (ia["episode"]["r"], ia["episode"]["l"]) == (
                        ib["episode"]["r"],
                        ib["episode"]["l"],
                    )  # "t" is wall time
            n_done += int(a[2].sum())
        assert n_done >= 5  # every env finished an episode at least once
    finally:
        dummy.close()
        chunked.close()


def test_attributes_and_methods_reach_the_right_env():
    chunked = ChunkedSubprocVecEnv([_make(i) for i in range(3)], n_workers=2)
    try:
        chunked.set_attr("marker", "x", indices=[2])
        chunked.set_attr("marker", "y", indices=[0, 1])
        assert chunked.get_attr("marker") == ["y", "y", "x"]
        assert chunked.get_attr("marker", indices=[2, 0]) == ["x", "y"]  # in env order, as SB3's vec envs
        heights = chunked.env_method("ground_height", 0.0)
        assert len(heights) == 3 and all(np.isfinite(heights))
        assert chunked.env_is_wrapped(Monitor) == [True, True, True]
    finally:
        chunked.close()


@pytest.mark.parametrize("n_workers", [0, 1.5, True])
def test_bad_worker_count(n_workers):
    with pytest.raises(ValueError, match="n_workers must be a whole number >= 1"):
        ChunkedSubprocVecEnv([_make(0)], n_workers=n_workers)


def test_an_env_error_in_a_worker_is_raised_here_and_the_env_goes_on():
    chunked = ChunkedSubprocVecEnv([_make(i) for i in range(3)], n_workers=2)
    try:
        chunked.seed(0)
        chunked.reset()
        bad = np.zeros((3, 8), dtype=np.float32)
        bad[2, 4] = np.nan
        with pytest.raises(ValueError, match="action must be finite"):
            chunked.step(bad)
        obs, *_ = chunked.step(np.zeros((3, 8), dtype=np.float32))  # no answer was left behind in a pipe
        assert obs.shape == (3, 46) and np.isfinite(obs).all()
    finally:
        chunked.close()


def _broken():
    raise FileNotFoundError("no such track: nowhere.json")


def test_an_env_that_cannot_be_built_is_named():
    import multiprocessing as mp

    with pytest.raises(FileNotFoundError, match="nowhere.json"):
        ChunkedSubprocVecEnv([_make(0), _broken], n_workers=2)
    assert not mp.active_children()  # the worker that did start was closed
