"""SB3's ``VecEnv`` over the native vector env (:class:`awesomedog_gym.envs.vector.DogVectorEnv`).

:class:`NativeVecEnv` lets Stable-Baselines3 train on N of the dog's envs stepped together (their
physics on threads) where it would take a ``DummyVecEnv`` of N ``gym.make`` envs, and behaves as
that ``DummyVecEnv`` does: env ``i`` reset with ``seed + i`` after ``seed(seed)``, an env that ends
reset at once with its last observation in ``info["terminal_observation"]`` and
``info["TimeLimit.truncated"]`` set when the time limit (not the task) ended it; the same
observations, rewards and dones (tests/test_vector_env.py). Wrap it in SB3's ``VecMonitor`` for
the episode statistics SB3 logs.

    venv = VecMonitor(NativeVecEnv.make("AwesomeDog/Parkour-v0", n_envs=8, depth=False))
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from awesomedog_gym.envs.vector import DogVectorEnv, _stack


class NativeVecEnv(VecEnv):
    """An SB3 ``VecEnv`` stepping a :class:`~awesomedog_gym.envs.vector.DogVectorEnv` (see the module docstring)."""

    def __init__(self, venv: DogVectorEnv) -> None:
        if not isinstance(venv, DogVectorEnv):
            raise TypeError(f"NativeVecEnv needs a DogVectorEnv (gym.make_vec of an AwesomeDog id), got {type(venv).__name__}")
        self.venv = venv
        self._actions: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    @classmethod
    def make(cls, env_id: str, n_envs: int, num_threads: int | None = None, **env_kwargs: Any) -> NativeVecEnv:
        """``gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", ...)`` for SB3."""
        venv = gym.make_vec(
            env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", num_threads=num_threads, **env_kwargs
        )
        return cls(venv.unwrapped)  # type: ignore[arg-type]

    def _obs(self) -> VecEnvObs:
        return _stack(self.venv.single_observation_space, self.venv._obs)

    def reset(self) -> VecEnvObs:
        self.reset_infos = [self.venv._reset_env(i, self._seeds[i], self._options[i] or None) for i in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return self._obs()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        rewards, terminations, truncations, infos = self.venv.step_envs(self._actions)
        dones = terminations | truncations
        for i in np.flatnonzero(dones).tolist():
            infos[i]["TimeLimit.truncated"] = bool(truncations[i] and not terminations[i])
            infos[i]["terminal_observation"] = self.venv._obs[i]
            self.reset_infos[i] = self.venv._reset_env(i)
        return self._obs(), rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def _envs(self, indices: VecEnvIndices) -> list[Any]:
        return [self.venv.envs[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(env, attr_name) for env in self._envs(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for env in self._envs(indices):
            setattr(env, attr_name, value)

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any) -> list[Any]:
        return [getattr(env, method_name)(*method_args, **method_kwargs) for env in self._envs(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> Sequence[bool]:
        return [False for _ in self._envs(indices)]  # the native envs carry no Gymnasium wrappers
