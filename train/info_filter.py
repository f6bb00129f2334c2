"""A wrapper that trims each step's ``info`` to the keys training reads.

Walk-v0 fills ``info`` with some thirty entries (the reward terms, the pose, the command, ...)
for evaluation and debugging. SB3's ``DummyVecEnv`` deep-copies every env's ``info`` on every
step and ``SubprocVecEnv``/:class:`~awesomedog_gym.train.vec_env.ChunkedSubprocVecEnv`
pickle it through a pipe: on this 2-core machine that was about a tenth of a PPO step
(``benchmarks/train_throughput.py`` measures it). Training reads only the tracking errors
(the trainer's TensorBoard logger); SB3 adds ``terminal_observation``, ``TimeLimit.truncated``
and Monitor's ``episode`` outside this wrapper, so learning is unchanged bit for bit (tested).
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import gymnasium as gym

TRAINING_INFO_KEYS = ("speed_error", "yaw_rate_error")  # what the trainer's TrackingLogger logs (walk/<key>)


class KeepInfoKeys(gym.Wrapper):
    """Pass ``reset``/``step`` through, keeping only ``keys`` of their ``info`` (absent keys are skipped)."""

    def __init__(self, env: gym.Env, keys: Iterable[str] = TRAINING_INFO_KEYS) -> None:
        super().__init__(env)
        self.keys = tuple(keys)
        if not all(isinstance(k, str) for k in self.keys):
            raise TypeError(f"KeepInfoKeys: keys must be strings, got {self.keys!r}")

    def _trim(self, info: dict[str, Any]) -> dict[str, Any]:
        return {k: info[k] for k in self.keys if k in info}

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        return obs, self._trim(info)

    def step(self, action: Any):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated, truncated, self._trim(info)
