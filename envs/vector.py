"""Native vector envs: N of the dog's envs stepped together, their physics on threads.

``gym.make_vec("AwesomeDog/Parkour-v0", num_envs=N, vectorization_mode="vector_entry_point")``
(the default mode for the three ids, which register :func:`make_vector` as their
``vector_entry_point``) builds a :class:`DogVectorEnv`: N single envs of the id (the task
objects, without Gymnasium's wrappers) whose ``MjData`` are stepped together each step. What
it saves over a ``SyncVectorEnv`` of the same N:

- the physics: each env's step (control, ``mj_step``, the task's bookkeeping) runs on one of
  ``num_threads`` threads (default: the usable cores, at most N); MuJoCo's bindings release the
  GIL inside ``mj_step``, so one env's physics runs while another env's Python does;
- the gait: from :data:`BATCH_GAIT_MIN_ENVS` envs per thread on (:func:`batch_gait_default`),
  Parkour-v0's scripted gaits run as one
  :class:`~awesomedog_gym.gait_batch.ScriptedGaitBatch` over the N envs (before the threads start);
- the wrappers and the batching: no ``TimeLimit``/``OrderEnforcing``/``PassiveEnvChecker``
  layers per env, the observations stacked once per key, the infos merged by key.

It steps as a ``SyncVectorEnv`` of ``gym.make(id, **kwargs)`` envs does: env ``i`` is reset
with ``seed + i`` (or ``seed[i]``), the same autoreset (``NEXT_STEP`` by default: an env that
ended is reset by the next step, which returns its reset observation with reward 0; or
``SAME_STEP``: reset at once, the last observation and info in ``info["final_obs"]`` and
``info["final_info"]``), truncation at the registered ``max_episode_steps``; the same
observations, rewards, flags and infos bit for bit (tests/test_vector_env.py).
"""

from __future__ import annotations

import os
import threading
from collections.abc import Callable, Iterable, Sequence
from operator import itemgetter
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from awesomedog_gym.clipping import clip
from awesomedog_gym.envs.base import DogEnv

#: Envs per thread from which Parkour-v0's gaits run as one ScriptedGaitBatch by default. Its numpy
#: passes cost about 230 us whatever the count, N scalar gaits about 30 us each, so on one thread the
#: batch breaks even at 8 (measured 2026-12-16 on this 2-core VM: 31 vs 33 us per env at N=8, 17 vs
#: 32 at N=16). With several threads the batch runs alone before them, while scalar gaits run on the
#: threads beside the other envs' physics, so there it pays only beyond 8 envs per thread (measured
#: 2026-12-22, 2 threads, x a SyncVectorEnv: N=8 batch 1.46-1.57x, scalar 1.67-1.72x; N=16
#: 1.74-1.77x against 1.79-1.81x; N=32 2.00x against 1.82x).
BATCH_GAIT_MIN_ENVS = 8


def batch_gait_default(num_envs: int, num_threads: int) -> bool:
    """Whether ``num_envs`` envs on ``num_threads`` threads batch their scripted gaits by default
    (:data:`BATCH_GAIT_MIN_ENVS`: from 8 envs on one thread, beyond 8 per thread on several)."""
    if num_threads <= 1:
        return num_envs >= BATCH_GAIT_MIN_ENVS
    return num_envs > BATCH_GAIT_MIN_ENVS * num_threads


def usable_cores() -> int:
    """CPU cores this process may run on (its affinity mask, e.g. under ``taskset``)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class _ThreadPool:
    """Runs ``fn(i)`` for the indices of a step on threads: the calling thread and ``n_threads - 1``
    worker threads (started once, woken per step) each take the next index when free, so an env
    whose step costs more (contacts, a reset) does not hold the others back. ``fn`` must touch env
    ``i`` only (which thread runs it then does not change its result); MuJoCo releases the GIL in
    ``mj_step``, so one thread's physics runs while another runs Python."""

    def __init__(self, n_threads: int) -> None:
        self.n_threads = max(1, int(n_threads))
        self._go = [threading.Semaphore(0) for _ in range(self.n_threads - 1)]
        self._done = threading.Semaphore(0)
        self._jobs: list[tuple[Callable[[int], None], Iterable[int]]] = [(lambda i: None, ())] * (self.n_threads - 1)
        self._closed = False
        self._errors: list[BaseException] = []
        self._threads = [threading.Thread(target=self._serve, args=(k,), daemon=True) for k in range(self.n_threads - 1)]
        for t in self._threads:
            t.start()

    @staticmethod
    def _run(fn: Callable[[int], None], indices: Iterable[int]) -> None:
        for i in indices:
            fn(i)

    def _serve(self, k: int) -> None:
        while True:
            self._go[k].acquire()
            if self._closed:
                return
            try:
                self._run(*self._jobs[k])
            except BaseException as e:  # noqa: BLE001 - raised in the calling thread
                self._errors.append(e)
            self._done.release()

    def map(self, fn: Callable[[int], None], indices: Sequence[int]) -> None:
        """``fn(i)`` for every ``i`` of ``indices``, on the threads; the first error raised here."""
        shared = iter(indices)  # each thread takes the next index when it is free (next() holds the GIL)
        busy = list(range(1, min(self.n_threads, len(indices))))
        for k in busy:
            self._jobs[k - 1] = (fn, shared)
            self._go[k - 1].release()
        try:
            self._run(fn, shared)
        finally:
            for _ in busy:
                self._done.acquire()
        if self._errors:
            error, self._errors = self._errors[0], []
            raise error

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for go in self._go:
            go.release()
        for t in self._threads:
            t.join(timeout=5)


def _stack(space: gym.Space, items: list[Any]) -> Any:
    """The batch of ``items`` (one observation per env) in ``space``'s batched layout."""
    if isinstance(space, gym.spaces.Dict):
        return {key: np.stack([item[key] for item in items]) for key in space.spaces}
    return np.stack(items)


class DogVectorEnv(VectorEnv):
    """``num_envs`` envs made by ``make_env()`` (unwrapped :class:`~awesomedog_gym.envs.base.DogEnv`
    tasks), stepped together (see the module docstring).

    ``max_episode_steps``: truncation as Gymnasium's ``TimeLimit`` (None: never);
    ``num_threads``: threads the envs step on (default the usable cores, capped at ``num_envs``);
    ``autoreset_mode``: ``AutoresetMode.NEXT_STEP`` (default) or ``SAME_STEP``; ``batch_gait``:
    Parkour-v0's gaits as one :class:`~awesomedog_gym.gait_batch.ScriptedGaitBatch` (default: from
    :func:`batch_gait_default`; the same targets either way).
    """

    def __init__(
        self,
        make_env: Callable[[], DogEnv],
        num_envs: int,
        max_episode_steps: int | None = None,
        num_threads: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        batch_gait: bool | None = None,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ValueError(f"num_envs must be a whole number >= 1, got {num_envs!r}")
        autoreset_mode = AutoresetMode(autoreset_mode)
        if autoreset_mode not in (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP):
            raise ValueError(f"autoreset_mode must be next-step or same-step, got {autoreset_mode.value!r}")
        self.envs: list[DogEnv] = [make_env() for _ in range(num_envs)]
        first = self.envs[0]
        self.num_envs = num_envs
        self.max_episode_steps = max_episode_steps
        self.autoreset_mode = autoreset_mode
        self.metadata = {**first.metadata, "autoreset_mode": autoreset_mode}
        self.render_mode = first.render_mode
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        n_threads = min(num_envs, usable_cores()) if num_threads is None else num_threads
        if isinstance(n_threads, bool) or not isinstance(n_threads, int) or n_threads < 1:
            raise ValueError(f"num_threads must be a whole number >= 1, got {num_threads!r}")
        self._pool = _ThreadPool(n_threads)
        self._controls = self._control_fn(batch_gait_default(num_envs, n_threads) if batch_gait is None else bool(batch_gait))
        self._elapsed = np.zeros(num_envs, dtype=np.int64)
        self._autoreset_envs = np.zeros(num_envs, dtype=bool)
        self._obs: list[Any] = [None] * num_envs
        self.closed = False

    def _control_fn(self, batch_gait: bool) -> Callable[[list[int], list[np.ndarray]], list[np.ndarray]]:
        """The per-step control law of the envs: one batched scripted gait where every env runs
        the default one (Parkour-v0), else each env's own ``_control``."""
        from awesomedog_gym.envs.parkour import ParkourEnv
        from awesomedog_gym.gait import ScriptedGait
        from awesomedog_gym.gait_batch import ScriptedGaitBatch

        gaits = [env.gait if isinstance(env, ParkourEnv) and env.action_kind == "command" else None for env in self.envs]
        if batch_gait and all(type(g) is ScriptedGait for g in gaits) and all(g.cfg == gaits[0].cfg for g in gaits):
            self._gait_batch = ScriptedGaitBatch(self.num_envs, gaits[0].cfg)

            def batched(indices: list[int], actions: list[np.ndarray]) -> list[np.ndarray]:
                states = [self.envs[i]._state for i in indices]
                return list(self._gait_batch.targets(indices, np.array(actions), states))

            return batched
        self._gait_batch = None
        return lambda indices, actions: [self.envs[i]._control(a) for i, a in zip(indices, actions)]

    # ------------------------------------------------------------------ resets
    def _reset_env(self, i: int, seed: int | None = None, options: dict[str, Any] | None = None) -> dict[str, Any]:
        env = self.envs[i]
        obs, info = env.reset(seed=seed, options=options)
        if self._gait_batch is not None:
            self._gait_batch.reset(i)
        self._elapsed[i] = 0
        self._obs[i] = obs
        return info

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None):
        """Reset every env (or those of ``options["reset_mask"]``): env ``i`` with ``seed + i`` or ``seed[i]``."""
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"seed must be an int or a list of {self.num_envs} seeds, got {len(seeds)}")
        options = dict(options) if options is not None else None
        mask = np.ones(self.num_envs, dtype=bool)
        if options is not None and "reset_mask" in options:
            mask = np.asarray(options.pop("reset_mask"))
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({self.num_envs},) with a True value")
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(mask).tolist():
            infos = self._add_info(infos, self._reset_env(i, seeds[i], options), i)
            self._autoreset_envs[i] = False
        return _stack(self.single_observation_space, self._obs), infos

    # ------------------------------------------------------------------- steps
    def step_envs(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        """Step every env that is not waiting for its autoreset (those are reset instead, reward 0):
        ``(rewards, terminations, truncations, infos)``, the observations in ``self._obs``, an info dict per env."""
        actions = np.asarray(actions)
        shape = (self.num_envs, *self.single_action_space.shape)
        if actions.shape != shape:
            raise ValueError(f"actions must have shape {shape} (one row per env), got {actions.shape}")
        rewards = np.zeros(self.num_envs)
        terminations = np.zeros(self.num_envs, dtype=bool)
        truncations = np.zeros(self.num_envs, dtype=bool)
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        stepping: list[int] = []
        for i in range(self.num_envs):
            if self._autoreset_envs[i]:
                infos[i] = self._reset_env(i)
            else:
                stepping.append(i)
        if stepping:
            validated = self._validate(actions, stepping)  # every action checked before any env steps
            results: list[Any] = [None] * self.num_envs
            if self._gait_batch is not None:  # the batched gait reads every state at once, before the threads start
                for i, ctrl in zip(stepping, self._controls(stepping, validated)):
                    self.envs[i].physics.data.ctrl[:] = ctrl
            action_of = dict(zip(stepping, validated))
            control = self._gait_batch is None

            def advance(i: int) -> None:
                """Env i's step after its action's check (each on its thread: one env's physics runs while another's Python does)."""
                env, a = self.envs[i], action_of[i]
                if control:
                    env.physics.data.ctrl[:] = env._control(a)
                error = env.physics.step(env.frame_skip)
                env._steps += 1
                results[i] = env._task_step(a, error)

            self._pool.map(advance, stepping)
            for i in stepping:
                self._obs[i], reward, terminated, infos[i] = results[i]
                rewards[i] = float(reward)
                terminations[i] = bool(terminated)
                self._elapsed[i] += 1
                truncations[i] = self.max_episode_steps is not None and self._elapsed[i] >= self.max_episode_steps
        return rewards, terminations, truncations, infos

    def _validate(self, actions: np.ndarray, stepping: list[int]) -> list[np.ndarray]:
        """The rows of ``actions`` for the envs ``stepping``, as float64 clipped to the action box: the
        values of each env's own check (``DogEnv._validate``), computed for all rows at once; a row
        with a NaN/inf gets that env's own error."""
        first = self.envs[0]
        a = actions[stepping].astype(np.float64)
        if not np.isfinite(a).all():
            for i in stepping:
                self.envs[i]._validate(actions[i])  # raises, naming the values
        return list(clip(a, first._act_low, first._act_high))

    def step(self, actions: Any):
        rewards, terminations, truncations, env_infos = self.step_envs(actions)
        done = terminations | truncations
        if self.autoreset_mode == AutoresetMode.SAME_STEP and done.any():
            infos: dict[str, Any] = {}
            for i in range(self.num_envs):
                if done[i]:
                    infos = self._add_info(infos, {"final_obs": self._obs[i], "final_info": env_infos[i]}, i)
                    env_infos[i] = self._reset_env(i)
                infos = self._add_info(infos, env_infos[i], i)
        else:
            infos = self._merge_infos(env_infos)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._autoreset_envs = done
        return _stack(self.single_observation_space, self._obs), rewards, terminations, truncations, infos

    def _merge_infos(self, env_infos: list[dict[str, Any]]) -> dict[str, Any]:
        """The vector info of one info dict per env, as ``VectorEnv._add_info`` over them in order builds
        it (a ``key`` array and its ``_key`` mask per key, nested dicts merged alike), by key rather than
        by env where every env has the same keys with values of one type and shape (the values read
        key by key through one ``itemgetter`` per env and transposed with ``zip``)."""
        keys = env_infos[0].keys()
        if "final_obs" in keys or any(info.keys() != keys for info in env_infos):
            return self._add_info_all(env_infos)
        names = tuple(keys)
        if not names:
            return {}
        getter = itemgetter(*names)
        rows = [getter(info) for info in env_infos] if len(names) > 1 else [(info[names[0]],) for info in env_infos]
        ones = np.ones(self.num_envs, dtype=bool)
        merged: dict[str, Any] = {}
        for key, values in zip(names, zip(*rows)):
            kind = type(values[0])
            for v in values:  # a loop: cheaper than any() over a generator for a few envs
                if type(v) is not kind:
                    return self._add_info_all(env_infos)
            if kind is dict:
                array = self._merge_infos(list(values))
            elif kind in (int, float, bool) or issubclass(kind, np.number):
                array = np.array(values, dtype=kind)
            elif kind is np.ndarray:
                shape, dtype = values[0].shape, values[0].dtype
                for v in values:
                    if v.shape != shape or v.dtype != dtype:
                        return self._add_info_all(env_infos)
                array = np.stack(values)
            else:
                array = np.empty(self.num_envs, dtype=object)
                for i, v in enumerate(values):
                    array[i] = v
            merged[key], merged[f"_{key}"] = array, ones.copy()
        return merged

    def _add_info_all(self, env_infos: list[dict[str, Any]]) -> dict[str, Any]:
        infos: dict[str, Any] = {}
        for i, info in enumerate(env_infos):
            infos = self._add_info(infos, info, i)
        return infos

    def render(self) -> tuple[Any, ...] | None:
        """Each env's frame (``render_mode`` ``rgb_array`` or ``depth_array``), as ``SyncVectorEnv.render``."""
        return tuple(env.render() for env in self.envs)

    def close_extras(self, **kwargs: Any) -> None:
        self._pool.close()
        for env in self.envs:
            env.close()


def make_vector(env_cls: type[DogEnv]) -> Callable[..., DogVectorEnv]:
    """The ``vector_entry_point`` of an env class: ``(num_envs, max_episode_steps=None, num_threads=None,
    autoreset_mode=NEXT_STEP, **env_kwargs) -> DogVectorEnv`` of ``env_cls(**env_kwargs)`` envs."""

    def make(
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        num_threads: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        batch_gait: bool | None = None,
        **env_kwargs: Any,
    ) -> DogVectorEnv:
        return DogVectorEnv(lambda: env_cls(**env_kwargs), num_envs, max_episode_steps, num_threads, autoreset_mode, batch_gait)

    make.__name__ = make.__qualname__ = f"make_{env_cls.__name__}_vector"
    return make


def parkour_vector(**kwargs: Any) -> DogVectorEnv:
    """The ``vector_entry_point`` of ``AwesomeDog/Parkour-v0``."""
    from awesomedog_gym.envs.parkour import ParkourEnv

    return make_vector(ParkourEnv)(**kwargs)


def parkour_joint_vector(**kwargs: Any) -> DogVectorEnv:
    """The ``vector_entry_point`` of ``AwesomeDog/ParkourJoint-v0``."""
    from awesomedog_gym.envs.parkour_joint import ParkourJointEnv

    return make_vector(ParkourJointEnv)(**kwargs)


def walk_vector(**kwargs: Any) -> DogVectorEnv:
    """The ``vector_entry_point`` of ``AwesomeDog/Walk-v0``."""
    from awesomedog_gym.envs.walk import WalkEnv

    return make_vector(WalkEnv)(**kwargs)
