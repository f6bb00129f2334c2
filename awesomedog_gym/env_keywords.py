"""Which keywords ``gym.make(env_id, ...)`` takes, so that a misspelt one is refused by name before any env is built."""

from __future__ import annotations

import inspect
from typing import Any

from awesomedog_gym.errors import UsageError


def check_env_id(env_id: str, flag: str = "--env") -> None:
    """A :class:`~awesomedog_gym.errors.UsageError` unless ``env_id`` is a registered Gymnasium env."""
    import gymnasium as gym

    import awesomedog_gym  # noqa: F401  (registers the envs)

    if env_id not in gym.registry:
        ours = sorted(k for k in gym.registry if k.startswith("AwesomeDog/"))
        raise UsageError(f"{flag}: unknown env {env_id!r}; the AwesomeDog envs: {', '.join(ours)}")


def env_keywords(env_id: str) -> set[str]:
    """The keywords ``gym.make(env_id, ...)`` takes: the env class's (its bases' for ``**kwargs``) and gym.make's own."""
    import gymnasium as gym

    check_env_id(env_id)
    entry = gym.spec(env_id).entry_point
    creator = gym.envs.registration.load_env_creator(entry) if isinstance(entry, str) else entry
    inits = [c.__init__ for c in creator.__mro__ if "__init__" in vars(c)] if isinstance(creator, type) else [creator]
    known: set[str] = set()
    for init in inits:
        params = inspect.signature(init).parameters.values()
        known |= {p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
        if not any(p.kind is p.VAR_KEYWORD for p in params):
            break  # this __init__ passes nothing on to its bases
    known |= set(inspect.signature(gym.make).parameters) - {"id", "kwargs"}  # max_episode_steps, disable_env_checker, ...
    return known - {"self"}


def check_env_kwargs(env_id: str, kwargs: dict[str, Any], source: str = "--env-kwargs") -> None:
    """A :class:`~awesomedog_gym.errors.UsageError` naming the keywords of ``kwargs`` that ``gym.make(env_id)`` does not take."""
    unknown = sorted(set(kwargs) - env_keywords(env_id))
    if unknown:
        raise UsageError(f"{source}: {env_id} takes no keyword {', '.join(map(repr, unknown))}")
