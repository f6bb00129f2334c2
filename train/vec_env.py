"""A vector env that steps chunks of envs in a few worker processes (one per core).

SB3's ``SubprocVecEnv`` gives every env its own process and pipe: with 8 envs on a 2-core
machine the per-env messages and context switches cost more than the parallel stepping
gains (benchmarks/train_throughput.py measures it). :class:`ChunkedSubprocVecEnv` keeps the
envs in ``n_workers`` processes, each an in-process ``DummyVecEnv`` over its share, and
sends one message per worker per step, so the workers step on their own cores while the
main process runs the policy and the PPO update. It behaves as a ``DummyVecEnv`` over the
same env functions: the same observations, rewards, resets (``terminal_observation`` in
the info of a finished env) and seeds (env ``i`` is reset with ``seed + i``).
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper, VecEnvIndices, VecEnvObs, VecEnvStepReturn


def _worker(remote: Any, parent_remote: Any, fns: CloudpickleWrapper) -> None:
    """Serve one chunk: commands ``(name, data)`` in, results out, until ``close``. An error
    in an env (a bad action, a failed construction) is sent back to be raised in the main process."""
    parent_remote.close()
    try:
        venv = DummyVecEnv(fns.var)
    except Exception as e:  # noqa: BLE001 - reported to the parent, which raises it
        remote.send(e)
        remote.close()
        return
    while True:
        try:
            cmd, data = remote.recv()
        except (EOFError, KeyboardInterrupt):
            break
        if cmd == "close":
            venv.close()
            remote.close()
            break
        try:
            remote.send(_serve(venv, cmd, data))
        except Exception as e:  # noqa: BLE001
            remote.send(e)


def _serve(venv: DummyVecEnv, cmd: str, data: Any) -> Any:
    if cmd == "step":
        venv.step_async(data)
        obs, rews, dones, infos = venv.step_wait()
        return obs, rews, dones, infos, venv.reset_infos
    if cmd == "reset":
        venv._seeds, venv._options = data
        obs = venv.reset()
        return obs, venv.reset_infos
    if cmd == "get_spaces":
        return venv.observation_space, venv.action_space
    if cmd == "get_attr":
        return venv.get_attr(*data)
    if cmd == "set_attr":
        return venv.set_attr(*data)
    if cmd == "env_method":
        name, args, kwargs, indices = data
        return venv.env_method(name, *args, indices=indices, **kwargs)
    if cmd == "is_wrapped":
        return venv.env_is_wrapped(*data)
    raise NotImplementedError(f"unknown worker command {cmd!r}")


def _concat_obs(parts: Sequence[VecEnvObs], space: gym.Space) -> VecEnvObs:
    if isinstance(space, gym.spaces.Dict):
        return {k: np.concatenate([p[k] for p in parts]) for k in space.spaces}  # type: ignore[index]
    return np.concatenate(parts)  # type: ignore[arg-type]


class ChunkedSubprocVecEnv(VecEnv):
    """``len(env_fns)`` envs split into ``n_workers`` contiguous chunks, one worker process each.

    ``start_method``: multiprocessing start method (default ``forkserver`` where available,
    else ``spawn``, as SB3's ``SubprocVecEnv``); the env functions must be picklable by cloudpickle.
    """

    def __init__(self, env_fns: list[Callable[[], gym.Env]], n_workers: int = 2, start_method: str | None = None) -> None:
        n_envs = len(env_fns)
        if n_envs < 1:
            raise ValueError("ChunkedSubprocVecEnv needs at least one env function")
        if isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 1:
            raise ValueError(f"n_workers must be a whole number >= 1, got {n_workers!r}")
        n_workers = min(n_workers, n_envs)
        bounds = np.linspace(0, n_envs, n_workers + 1).round().astype(int)
        self.chunks = [range(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
        if start_method is None:
            start_method = "forkserver" if "forkserver" in mp.get_all_start_methods() else "spawn"
        ctx = mp.get_context(start_method)
        self.remotes, work_remotes = zip(*[ctx.Pipe() for _ in self.chunks])
        self.processes = []
        for work, remote, chunk in zip(work_remotes, self.remotes, self.chunks):
            p = ctx.Process(target=_worker, args=(work, remote, CloudpickleWrapper([env_fns[i] for i in chunk])), daemon=True)
            p.start()
            self.processes.append(p)
            work.close()
        self.waiting = False
        self.closed = False
        for remote in self.remotes:  # every worker answers, so a failed env construction is raised here
            remote.send(("get_spaces", None))
        try:
            observation_space, action_space = self._recv_all(self.remotes)[0]
        except Exception:
            self.close()  # the workers that did start are not left running
            raise
        super().__init__(n_envs, observation_space, action_space)

    # ------------------------------------------------------------------ plumbing
    def _recv_all(self, remotes: Sequence[Any]) -> list[Any]:
        """One answer from each remote (all read, so no answer is left in a pipe); the first error raised."""
        answers = []
        for remote in remotes:
            try:
                answers.append(remote.recv())
            except EOFError:
                answers.append(RuntimeError("a ChunkedSubprocVecEnv worker process died (its traceback is above)"))
        for a in answers:
            if isinstance(a, Exception):
                raise a
        return answers

    def _local(self, indices: VecEnvIndices) -> tuple[list[tuple[int, list[int]]], list[tuple[int, int]]]:
        """Global env indices -> the workers' shares ``[(worker, [local indices])]`` and, for each
        requested index in order, where its answer comes back ``(worker, position in that share)``."""
        shares: dict[int, list[int]] = {}
        where = []
        for i in self._get_indices(indices):
            w = next(w for w, chunk in enumerate(self.chunks) if i in chunk)
            share = shares.setdefault(w, [])
            where.append((w, len(share)))
            share.append(i - self.chunks[w].start)
        return sorted(shares.items()), where

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> VecEnvObs:
        for remote, chunk in zip(self.remotes, self.chunks):
            remote.send(("reset", ([self._seeds[i] for i in chunk], [self._options[i] for i in chunk])))
        results = self._recv_all(self.remotes)
        self.reset_infos = [info for _, infos in results for info in infos]
        self._reset_seeds()
        self._reset_options()
        return _concat_obs([obs for obs, _ in results], self.observation_space)

    def step_async(self, actions: np.ndarray) -> None:
        for remote, chunk in zip(self.remotes, self.chunks):
            remote.send(("step", actions[chunk.start : chunk.stop]))
        self.waiting = True

    def step_wait(self) -> VecEnvStepReturn:
        try:
            results = self._recv_all(self.remotes)
        finally:
            self.waiting = False  # every answer was read, an error or not
        obs, rews, dones, infos, reset_infos = zip(*results)
        self.reset_infos = [info for part in reset_infos for info in part]
        return (
            _concat_obs(obs, self.observation_space),
            np.concatenate(rews),
            np.concatenate(dones),
            [info for part in infos for info in part],
        )

    def close(self) -> None:
        if self.closed:
            return
        for remote, _process in zip(self.remotes, self.processes):
            try:
                if self.waiting:
                    remote.recv()
                remote.send(("close", None))
            except (BrokenPipeError, EOFError):  # the worker is gone already
                pass
        for process in self.processes:
            process.join(timeout=10)
            if process.is_alive():
                process.terminate()
        self.closed = True

    def _gather(self, cmd: str, indices: VecEnvIndices, make_data: Callable[[list[int]], Any]) -> list[Any]:
        """Send ``cmd`` to the workers holding ``indices``; the answers in the order of ``indices``."""
        shares, where = self._local(indices)
        for w, local in shares:
            self.remotes[w].send((cmd, make_data(local)))
        answers = dict(zip([w for w, _ in shares], self._recv_all([self.remotes[w] for w, _ in shares])))
        return [answers[w][k] for w, k in where]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self._gather("get_attr", indices, lambda local: (attr_name, local))

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        shares, _ = self._local(indices)
        for w, local in shares:
            self.remotes[w].send(("set_attr", (attr_name, value, local)))
        self._recv_all([self.remotes[w] for w, _ in shares])

    def env_method(self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any) -> list[Any]:
        return self._gather("env_method", indices, lambda local: (method_name, method_args, method_kwargs, local))

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return self._gather("is_wrapped", indices, lambda local: (wrapper_class, local))
