"""BC and DAgger on SB3 policies (train/imitation.py): a student that must learn a known teacher."""

import gymnasium as gym
import numpy as np
import pytest

from awesomedog_gym.train.imitation import (
    TEACHER_OBSERVATION,
    Demonstrations,
    ImitationConfig,
    action_error,
    collect,
    make_student,
    run_imitation,
)


@pytest.fixture(autouse=True)
def one_torch_thread():
    """Small networks: one thread is fastest, and the tests share 2 cores."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


W = np.array([[0.8, -0.5, 0.3, 0.0], [0.0, 0.4, -0.6, 0.7]])


class LinearTeacher:
    """a = clip(W @ x): reads the teacher's observation (the full state)."""

    def reset(self):
        pass

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        x = observation["state"] if isinstance(observation, dict) else observation
        return np.clip(W @ x, -1.0, 1.0).astype(np.float32), state


class DriftEnv(gym.Env):
    """The state drifts with the action (so who drives changes the states visited); the student sees the
    state as ``state`` and a 2 x 2 "image" of noise, the teacher the state alone (info)."""

    def __init__(self, dict_obs: bool):
        self.dict_obs = dict_obs
        box = gym.spaces.Box(-np.inf, np.inf, (4,), np.float32)
        self.observation_space = (
            gym.spaces.Dict({"state": box, "image": gym.spaces.Box(0, 1, (2, 2), np.float32)}) if dict_obs else box
        )
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)

    def _obs(self):
        if not self.dict_obs:
            return self.x.astype(np.float32)
        return {"state": self.x.astype(np.float32), "image": self.np_random.random((2, 2)).astype(np.float32)}

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = self.np_random.normal(size=4)
        self.t = 0
        return self._obs(), {TEACHER_OBSERVATION: {"state": self.x.astype(np.float32)}}

    def step(self, action):
        self.t += 1
        self.x = 0.8 * self.x + 0.5 * self.np_random.normal(size=4)
        self.x[:2] += 0.3 * np.asarray(action)
        return self._obs(), 0.0, False, self.t >= 50, {TEACHER_OBSERVATION: {"state": self.x.astype(np.float32)}}


def _student_error(student, env, teacher, steps=300, seed=123):
    got = collect(env, student, teacher, steps, 0.0, np.random.default_rng(0), Demonstrations([], []), seed)
    return got["action_error"]


@pytest.mark.parametrize(
    "dict_obs, beta_decay", [(False, 1.0), (True, 1.0), (True, 0.5)], ids=["bc-box", "bc-dict", "dagger-dict"]
)
def test_the_student_learns_the_linear_teacher(dict_obs, beta_decay):
    """After 1500 labelled steps the student's actions are within a few % of the teacher's on states it
    reaches itself; an untrained student (and any policy ignoring the state) is far off."""
    env, teacher = DriftEnv(dict_obs), LinearTeacher()
    student = make_student(env.observation_space, env.action_space, seed=0, policy_kwargs={"net_arch": [64, 64]})
    before = _student_error(student, env, teacher)
    zero_policy = action_error(
        np.zeros((100, 2)),
        np.array([teacher.predict(np.random.default_rng(i).normal(size=4))[0] for i in range(100)]),
        env.action_space,
    )
    cfg = ImitationConfig(steps_per_round=500, beta_decay=beta_decay, epochs=15, batch_size=64, learning_rate=3e-3)
    history = run_imitation(student, env, teacher, cfg, total_steps=1500, seed=0)
    after = _student_error(student, env, teacher)
    assert [h.round for h in history] == [0, 1, 2]
    assert [h.dataset for h in history] == [500, 1000, 1500]
    assert history[-1].loss < history[0].loss
    assert before > 0.15 and zero_policy > 0.15
    assert after < 0.06, (before, after)
    if beta_decay < 1.0:
        assert [h.beta for h in history] == [1.0, 0.5, 0.25]


def test_the_student_saves_as_an_sb3_zip_that_ppo_loads(tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.evaluation import evaluate_policy

    env = DriftEnv(True)
    student = make_student(env.observation_space, env.action_space, seed=0)
    student.save(tmp_path / "student.zip")
    loaded = PPO.load(tmp_path / "student.zip", device="cpu")
    obs, _ = env.reset(seed=0)
    np.testing.assert_allclose(loaded.predict(obs, deterministic=True)[0], student.predict(obs, deterministic=True)[0])
    mean, _ = evaluate_policy(loaded, gym.wrappers.TimeLimit(DriftEnv(True), 10), n_eval_episodes=2)
    assert mean == 0.0


@pytest.mark.parametrize("field, value", [("steps_per_round", 0), ("beta", 1.5), ("learning_rate", 0.0), ("epochs", True)])
def test_bad_imitation_settings_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=field):
        ImitationConfig(**{field: value})
    with pytest.raises(ValueError, match="'nope'"):
        ImitationConfig.from_dict({"nope": 1})
