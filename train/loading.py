"""Load a saved stable-baselines3 agent to drive an env (``awesomedog evaluate --policy PATH``).

:func:`load_sb3_policy` loads the model on the CPU (algorithm from the file's metadata or
its policy class), checks that its observation and action spaces have the env's shapes,
and returns an :class:`SB3Policy` (``predict`` as SB3, plus ``reset``). Errors are
:class:`~awesomedog_gym.train.metadata.ModelFileError` (a ``ValueError``) naming the file
and the mismatch. Nothing is downloaded.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from awesomedog_gym.train.metadata import ModelFileError, describe_space, load_sb3_model, spaces_match


class SB3Policy:
    """A loaded SB3 model with the metrics' policy interface. ``keys``: the observation keys it reads
    (a model trained on some keys of a ``Dict`` observation, e.g. ``proprio`` and ``scan``, is given
    only those); None: the whole observation."""

    def __init__(self, model: Any, path: Path, meta: dict[str, Any] | None = None, keys: tuple[str, ...] | None = None) -> None:
        self.model = model
        self.path = path
        self.meta = meta
        self.keys = keys

    def reset(self) -> None:
        pass

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        if self.keys is not None:
            observation = {k: observation[k] for k in self.keys}
        return self.model.predict(observation, state=state, episode_start=episode_start, deterministic=deterministic)

    def __repr__(self) -> str:
        return f"SB3Policy({self.path})"


def load_sb3_policy(path: str | Path, env: Any, algo: str | None = None) -> SB3Policy:
    """The saved agent at ``path`` (``.zip`` optional), checked against ``env``'s spaces."""
    model, meta, p = load_sb3_model(path, algo)
    keys = _observed_keys(model.observation_space, env.observation_space)
    if keys is None and not spaces_match(model.observation_space, env.observation_space):
        hint = ""
        if meta and meta.get("task") in ("gait", "residual"):
            hint = (
                f"; it is a {meta['task']} gait for {meta.get('env_id', 'AwesomeDog/Walk-v0')}: drive the parkour with it "
                f"as a gait (--policy expert --gait {p}, or Parkour-v0's gait=)"
            )
        raise ModelFileError(
            f"model file {p} was trained for observations {describe_space(model.observation_space)}, "
            f"but this env gives {describe_space(env.observation_space)}{hint}"
        )
    if not spaces_match(model.action_space, env.action_space):
        raise ModelFileError(
            f"model file {p} outputs actions {describe_space(model.action_space)}, "
            f"but this env takes {describe_space(env.action_space)}"
        )
    return SB3Policy(model, p, meta, keys)


def _observed_keys(model_space: Any, env_space: Any) -> tuple[str, ...] | None:
    """The model's keys when it reads a strict subset of the env's ``Dict`` observation (each of the
    same shape), else None (the whole observation, or a mismatch)."""
    from gymnasium import spaces

    if not (isinstance(model_space, spaces.Dict) and isinstance(env_space, spaces.Dict)):
        return None
    keys = tuple(model_space.spaces)
    if set(keys) >= set(env_space.spaces) or not set(keys) <= set(env_space.spaces):
        return None
    if all(spaces_match(model_space.spaces[k], env_space.spaces[k]) for k in keys):
        return keys
    return None


def predict_batch(policy: SB3Policy, observations: np.ndarray) -> np.ndarray:
    """Deterministic actions for a batch of observations (for tests and tools)."""
    actions, _ = policy.model.predict(observations, deterministic=True)
    return actions
