"""Train a learned gait (``task="gait"``) or a residual on the scripted gait (``task="residual"``) on Walk-v0.

What a run writes to ``out``:

- ``config.json``: the configuration used (the task's JSON config with the CLI overrides), with
  ``meta.provenance`` (versions, commit, command, date, machine: :mod:`awesomedog_gym.provenance`),
  as ``evaluation.json`` and the model's metadata (``provenance``) have;
- ``monitor/*.monitor.csv``: per-episode returns and lengths of the training envs (SB3 Monitor);
- ``tb/``: TensorBoard logs (SB3's ``rollout/``, ``train/``, ``eval/`` plus ``walk/speed_error``
  and ``walk/yaw_rate_error``, the mean tracking errors over each rollout);
- ``eval/evaluations.npz``: the periodic evaluations (EvalCallback), ``best/best_model.zip``;
- ``checkpoints/<task>_<steps>_steps.zip``;
- ``model.zip``: the final model, with the gait metadata inside (:mod:`.metadata`); the checkpoints
  and ``best/best_model.zip`` carry the same metadata (with their own ``timesteps``), so any of them
  loads as a gait (``ResidualGait.load``, ``awesomedog evaluate --gait``, ``awesomedog compare``);
- ``evaluation.json``: the final model against the scripted gait on the same seeds
  (:func:`awesomedog_gym.train.evaluate.compare_tracking`).

``"n_envs"``, ``"timesteps"`` and ``"vec"`` in a config are the defaults of the CLI's ``--n-envs``,
``--timesteps`` and ``--vec`` (2, 200000 and ``"dummy"`` when absent); a ``learning_rate`` of ``{"initial": a, "final": b}``
decays linearly over the run's timesteps (:func:`learning_rate_schedule`).

``"normalize_reward": true`` in a config scales the training rewards by the running spread of
the discounted return (SB3 ``VecNormalize``, observations untouched, so inference needs nothing
saved); the periodic evaluations and ``evaluation.json`` report raw rewards and errors.

``"terrain_seed_per_env": true`` gives every training env terrains of its own: env ``i``
builds its ``n_terrains`` variants from ``terrain_seed + TERRAIN_SEED_STRIDE * i`` (env 0 keeps
the config's seed; the stride keeps them clear of the evaluation envs' small seeds), so 32 envs
train on 32 times as many step and slope layouts at no extra cost per step. Off by default
(every env builds the same variants).

Threads: torch runs on one thread. The envs step in-process (``vec="dummy"``, DummyVecEnv:
the fastest with a core to itself, e.g. two runs side by side on 2 cores), in a process
each (``"subproc"``, SB3 SubprocVecEnv: slower on 2 cores, locomotion.md), or split over a
worker process per usable core (``"chunked"``,
:class:`~awesomedog_gym.train.vec_env.ChunkedSubprocVecEnv`: one run on the whole machine;
the same model as ``"dummy"`` bit for bit, tested; with many envs, e.g. 32 of 64 steps per
rollout, the policy's inference is batched and the workers' share of the time grows).
Each training env is wrapped in :class:`~awesomedog_gym.train.info_filter.KeepInfoKeys`,
which keeps only the ``info`` keys training reads (SB3 copies every info on every step);
the evaluation env keeps the full ``info``.
"""

from __future__ import annotations

import inspect
import os
import time
from dataclasses import asdict
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from awesomedog_gym.json_object import parse_json_object

TASKS = ("gait", "residual")
ALGOS = ("ppo", "sac")
DEFAULT_N_ENVS = 2  # training envs when neither the call nor the config names a number
DEFAULT_TIMESTEPS = 200_000  # env steps when neither the call nor the config names a number
TERRAIN_SEED_STRIDE = 1000  # terrain_seed step between training envs with "terrain_seed_per_env"


def default_config_path(task: str, algo: str):
    return resources.files("awesomedog_gym.train") / "configs" / f"{task}_{algo}.json"


def load_config(task: str, algo: str, path: str | Path | None = None) -> dict[str, Any]:
    """The JSON config for a task and algorithm (the packaged default unless ``path``)."""
    if task not in TASKS:
        raise ValueError(f"task must be one of {', '.join(TASKS)}, got {task!r}")
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {', '.join(ALGOS)}, got {algo!r}")
    if path is None:
        ref = default_config_path(task, algo)
        source, text = f"packaged config {task}_{algo}.json", ref.read_text(encoding="utf-8")
    else:
        p = Path(path)
        if not p.is_file():
            raise ValueError(f"config file {p} does not exist")
        source, text = str(p), p.read_text(encoding="utf-8")
    cfg = parse_json_object(text, source)
    for key in ("hyperparams", "policy_kwargs", "env", "eval_env", "eval", "final_eval"):
        if key in cfg and not isinstance(cfg[key], dict):
            raise ValueError(f"{source}: field {key!r} must be an object")
    if cfg.get("task", task) != task or cfg.get("algo", algo) != algo:
        raise ValueError(f"{source} is a {cfg.get('task')}/{cfg.get('algo')} config, not {task}/{algo}")
    cfg.setdefault("env", {})
    cfg.setdefault("eval_env", dict(cfg["env"]))
    cfg.setdefault("hyperparams", {})
    cfg.setdefault("policy_kwargs", {})
    cfg.setdefault("eval", {"freq": 20000, "episodes": 3})
    cfg.setdefault("checkpoint_freq", 100000)
    cfg.setdefault("final_eval", {"terrains": ["flat"], "episodes": 3, "seed": 10000})
    cfg.setdefault("n_envs", DEFAULT_N_ENVS)
    cfg.setdefault("timesteps", DEFAULT_TIMESTEPS)
    for key in ("n_envs", "timesteps"):
        check_whole_number(cfg[key], key, source)
    cfg.setdefault("vec", "dummy")
    check_vec(cfg["vec"], f"{source}: ")
    for key in ("normalize_reward", "terrain_seed_per_env"):
        if not isinstance(cfg.get(key, False), bool):
            raise ValueError(f"{source}: {key} must be true or false, got {cfg[key]!r}")
    check_config_keywords(cfg, algo, source)
    cfg["task"], cfg["algo"], cfg["source"] = task, algo, source
    return cfg


def check_config_keywords(cfg: dict[str, Any], algo: str, source: str) -> None:
    """Refuse, by name, an env keyword Walk-v0 does not take (``env``, ``eval_env``, ``final_eval.env``) or a
    hyperparameter the SB3 algorithm does not take, before any env is built."""

    from awesomedog_gym import WALK_ENV_ID  # importing the package registers the envs
    from awesomedog_gym.env_keywords import check_env_kwargs

    for where, kwargs in (
        ("env", cfg["env"]),
        ("eval_env", cfg["eval_env"]),
        ("final_eval.env", cfg["final_eval"].get("env", {})),
    ):
        check_env_kwargs(WALK_ENV_ID, kwargs, f"{source}: {where}")
    import stable_baselines3 as sb3

    check_hyperparams({"ppo": sb3.PPO, "sac": sb3.SAC}[algo], cfg["hyperparams"], source)


#: The constructor parameters of an SB3 algorithm that the trainer sets itself (not hyperparameters).
TRAINER_SET = frozenset({"policy", "env", "seed", "device", "verbose", "tensorboard_log", "policy_kwargs"})


def check_hyperparams(algorithm: type, hyperparams: dict[str, Any], source: str) -> None:
    """Refuse ``hyperparams`` keys that are not parameters of the SB3 ``algorithm`` class (or that the
    trainer sets itself), naming ``source`` (the config) and the keys."""
    taken = set(inspect.signature(algorithm).parameters) - TRAINER_SET
    unknown = sorted(set(hyperparams) - taken)
    if unknown:
        raise ValueError(f"{source}: hyperparams {', '.join(map(repr, unknown))} are not {algorithm.__name__} parameters")


def walk_metadata(task: str, algo: str, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """The metadata stored inside a trained gait model (see :mod:`.metadata`)."""
    from awesomedog_gym import WALK_ENV_ID
    from awesomedog_gym.control import CONTROL_DT
    from awesomedog_gym.envs.walk import (
        DEFAULT_ACTION_SCALE,
        DEFAULT_RESIDUAL_SCALE,
        DEFAULT_YAW_RATE_PER_TURN,
        command_ranges,
        default_phase_period,
    )
    from awesomedog_gym.envs.walk_observation import OPTIONAL_FIELDS, observation_dim, observation_layout
    from awesomedog_gym.gait import ScriptedGait

    residual = task == "residual"
    options = {
        keyword: bool(env_kwargs.get(keyword, False)) for keyword in OPTIONAL_FIELDS
    }  # observation_layout's flags, in order
    env_kwargs = dict(env_kwargs)
    if env_kwargs.get("phase_period") is None:  # store the clock explicitly: the gait's default may change
        env_kwargs["phase_period"] = default_phase_period(ScriptedGait() if residual else None)
    meta: dict[str, Any] = {
        "task": task,
        "algo": algo,
        "env_id": WALK_ENV_ID,
        "env_kwargs": {**env_kwargs, "residual": residual},
        "observation_layout": [list(f) for f in observation_layout(residual, *options.values())],
        "obs_dim": observation_dim(residual, *options.values()),
        "action_dim": 8,
        "action_scale": float(env_kwargs.get("action_scale", DEFAULT_ACTION_SCALE)),
        "residual_scale": float(env_kwargs.get("residual_scale", DEFAULT_RESIDUAL_SCALE)),
        "phase_period": float(env_kwargs["phase_period"]),
        "yaw_rate_per_turn": float(env_kwargs.get("yaw_rate_per_turn", DEFAULT_YAW_RATE_PER_TURN)),
        "command_ranges": {k: list(v) for k, v in command_ranges(env_kwargs).items()},  # what training drew commands from
        "dt": CONTROL_DT,  # the control period the policy acted at, s
    }
    if options["observe_height_scan"]:
        from awesomedog_gym.height_scan import HeightScanPattern

        meta["height_scan_pattern"] = HeightScanPattern().to_dict()
    if residual:
        meta["base_gait"] = {"class": "ScriptedGait", "config": asdict(ScriptedGait().cfg)}
    return meta


def training_env_kwargs(env_kwargs: dict[str, Any], rank: int, terrain_seed_per_env: bool) -> dict[str, Any]:
    """The Walk-v0 keywords of training env ``rank``: ``env_kwargs``, with its own terrain seed
    (``terrain_seed + TERRAIN_SEED_STRIDE * rank``) when ``terrain_seed_per_env``."""
    if not terrain_seed_per_env:
        return env_kwargs
    return {**env_kwargs, "terrain_seed": int(env_kwargs.get("terrain_seed", 0)) + TERRAIN_SEED_STRIDE * rank}


def make_env_fn(env_kwargs: dict[str, Any], seed: int, rank: int, monitor_dir: Path | None):
    def _init():
        import gymnasium as gym

        from awesomedog_gym import WALK_ENV_ID  # importing the package registers the envs
        from awesomedog_gym.train.info_filter import KeepInfoKeys
        from awesomedog_gym.train.monitored import monitored

        env = KeepInfoKeys(gym.make(WALK_ENV_ID, **env_kwargs))  # SB3 copies every info each step: keep what training reads
        return monitored(env, seed, rank, monitor_dir)

    return _init


def _callbacks():
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

    from awesomedog_gym.train.info_filter import TRAINING_INFO_KEYS
    from awesomedog_gym.train.metadata import write_metadata

    class GaitCheckpoint(CheckpointCallback):
        """SB3's checkpoints, each with the run's gait metadata (and its own ``timesteps``) inside."""

        def __init__(self, meta: dict[str, Any], **kwargs: Any) -> None:
            super().__init__(**kwargs)
            self.meta = meta

        def _on_step(self) -> bool:
            keep_going = super()._on_step()
            if self.n_calls % self.save_freq == 0:
                write_metadata(self._checkpoint_path(extension="zip"), {**self.meta, "timesteps": int(self.num_timesteps)})
            return keep_going

    class BestModelMetadata(BaseCallback):
        """Run by EvalCallback after it saved a new best model: writes the gait metadata into it."""

        def __init__(self, path: Path, meta: dict[str, Any]) -> None:
            super().__init__()
            self.path, self.meta = path, meta

        def _on_step(self) -> bool:
            write_metadata(self.path, {**self.meta, "timesteps": int(self.num_timesteps)})
            return True

    class TrackingLogger(BaseCallback):
        """Logs the mean of each of :data:`~awesomedog_gym.train.info_filter.TRAINING_INFO_KEYS` (the
        tracking errors the training envs keep in ``info``) over each rollout to TensorBoard (``walk/<key>``)."""

        def _on_rollout_start(self) -> None:
            self._errors: dict[str, list[float]] = {k: [] for k in TRAINING_INFO_KEYS}

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                for key, values in self._errors.items():
                    if key in info:
                        values.append(info[key])
            return True

        def _on_rollout_end(self) -> None:
            for key, values in self._errors.items():
                if values:
                    self.logger.record(f"walk/{key}", float(np.mean(values)))

    class WallClockLimit(BaseCallback):
        """Stops training after ``minutes`` of wall time."""

        def __init__(self, minutes: float) -> None:
            super().__init__()
            self.limit = minutes * 60.0

        def _on_training_start(self) -> None:
            self.t0 = time.perf_counter()

        def _on_step(self) -> bool:
            if time.perf_counter() - self.t0 > self.limit:
                print(f"wall-clock limit of {self.limit / 60:.1f} min reached at {self.num_timesteps} steps; stopping")
                return False
            return True

    class StepLimit(BaseCallback):
        """Stops training once ``steps`` env steps were collected, as :class:`WallClockLimit` does at its
        time: in the middle of a rollout, which is dropped, so the model is the last complete update's."""

        def __init__(self, steps: int) -> None:
            super().__init__()
            self.steps = steps

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.steps:
                print(f"step limit of {self.steps} reached; stopping")
                return False
            return True

    class TqdmProgress(BaseCallback):
        """A tqdm progress bar over env steps (SB3's own bar needs ``rich``, which is not a dependency)."""

        def __init__(self, total: int) -> None:
            super().__init__()
            self.total = total

        def _on_training_start(self) -> None:
            import sys

            from tqdm import tqdm

            self.bar = tqdm(total=self.total, unit="step", desc="train", file=sys.stderr, dynamic_ncols=True)
            self._last = 0

        def _on_step(self) -> bool:
            n = self.num_timesteps
            self.bar.update(n - self._last)
            self._last = n
            return True

        def _on_training_end(self) -> None:
            self.bar.close()

    return TrackingLogger, WallClockLimit, StepLimit, TqdmProgress, GaitCheckpoint, BestModelMetadata


def build_model(algo: str, vec_env: Any, cfg: dict[str, Any], seed: int, tensorboard_log: str | None):
    import stable_baselines3 as sb3

    cls = {"ppo": sb3.PPO, "sac": sb3.SAC}[algo]
    hyperparams = dict(cfg["hyperparams"])
    if "learning_rate" in hyperparams:
        hyperparams["learning_rate"] = learning_rate_schedule(hyperparams["learning_rate"], cfg.get("source", "config"))
    return cls(
        "MlpPolicy",
        vec_env,
        seed=seed,
        device="cpu",
        verbose=0,
        tensorboard_log=tensorboard_log,
        policy_kwargs=dict(cfg["policy_kwargs"]),
        **hyperparams,
    )


def learning_rate_schedule(value: Any, source: str = "config"):
    """A config's ``learning_rate``: a number (constant) or ``{"initial": a, "final": b}``, a linear
    decay from a to b over the run's ``--timesteps`` (SB3 ``LinearSchedule``; a run stopped early by
    ``--max-minutes`` ends before reaching b, so set ``--timesteps`` to the steps the time allows)."""
    from stable_baselines3.common.utils import LinearSchedule

    def is_rate(r: Any) -> bool:
        return isinstance(r, (int, float)) and not isinstance(r, bool) and 0 < r < 1

    if isinstance(value, dict):
        if set(value) != {"initial", "final"}:
            raise ValueError(
                f"{source}: learning_rate as an object needs exactly the fields 'initial' and 'final', got {sorted(value)}"
            )
        rates = [value["initial"], value["final"]]
        if not all(is_rate(r) for r in rates):
            raise ValueError(f"{source}: learning_rate initial/final must be numbers in (0, 1), got {rates}")
        return LinearSchedule(float(rates[0]), float(rates[1]), end_fraction=1.0)
    if not is_rate(value):
        raise ValueError(f"{source}: learning_rate must be a number in (0, 1) or {{'initial': a, 'final': b}}, got {value!r}")
    return float(value)


VEC_KINDS = ("dummy", "subproc", "chunked")


def check_whole_number(value: Any, name: str, source: str, minimum: int = 1) -> None:
    """A config count: a whole number (not a bool) >= ``minimum``; a ``ValueError`` names ``source`` and ``name``."""
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{source}: {name} must be a whole number >= {minimum}, got {value!r}")


def check_vec(vec: Any, where: str = "") -> None:
    """Raise ``ValueError`` (prefixed by ``where``, e.g. the config file) unless ``vec`` is one of :data:`VEC_KINDS`."""
    if vec not in VEC_KINDS:
        raise ValueError(f"{where}vec must be one of {', '.join(VEC_KINDS)}, got {vec!r}")


def usable_cores() -> int:
    """CPU cores this process may run on (its affinity mask, e.g. under ``taskset``)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def make_vec_env(fns: list, vec: str) -> Any:
    """``dummy``: SB3 DummyVecEnv (in-process); ``subproc``: SB3 SubprocVecEnv (a process per env);
    ``chunked``: :class:`~awesomedog_gym.train.vec_env.ChunkedSubprocVecEnv` (a process per usable core)."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    check_vec(vec)
    if vec == "subproc":
        return SubprocVecEnv(fns)
    if vec == "chunked":
        from awesomedog_gym.train.vec_env import ChunkedSubprocVecEnv

        return ChunkedSubprocVecEnv(fns, n_workers=usable_cores())
    return DummyVecEnv(fns)


def train(
    task: str,
    algo: str = "ppo",
    timesteps: int | None = None,
    seed: int = 0,
    n_envs: int | None = None,
    out: str | Path = "runs/train",
    config: str | Path | None = None,
    vec: str | None = None,
    progress_bar: bool = True,
    max_minutes: float | None = None,
    final_eval: bool = True,
    eval_freq: int | None = None,
    torch_threads: int = 1,
    stop_at_steps: int | None = None,
) -> dict[str, Any]:
    """Train and return ``{"model", "model_path", "evaluation", "timesteps", "wall_s"}`` (see the module docstring).

    ``stop_at_steps`` ends training once that many env steps were collected while the
    learning-rate schedule still runs over ``timesteps``: it rebuilds, bit for bit, a run that
    ``max_minutes`` stopped early (pass the ``timesteps`` its model's metadata records)."""
    import torch
    from stable_baselines3.common.callbacks import EvalCallback
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from awesomedog_gym import WALK_ENV_ID  # importing the package registers the envs
    from awesomedog_gym.train.evaluate import compare_tracking, sb3_predictor
    from awesomedog_gym.train.metadata import write_metadata

    cfg = load_config(task, algo, config)
    if vec is None:
        vec = cfg["vec"]
    check_vec(vec)
    if n_envs is None:
        n_envs = cfg["n_envs"]
    if timesteps is None:
        timesteps = cfg["timesteps"]
    if timesteps < 1 or n_envs < 1:
        raise ValueError("timesteps and n_envs must be >= 1")
    if stop_at_steps is not None and not 1 <= stop_at_steps <= timesteps:
        raise ValueError(f"stop_at_steps must be within 1..timesteps ({timesteps}), got {stop_at_steps}")
    torch.set_num_threads(int(torch_threads))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    residual = task == "residual"
    env_kwargs = {**cfg["env"], "residual": residual}
    eval_kwargs = {**cfg["eval_env"], "residual": residual}
    run_cfg = {
        **cfg,
        "cli": {
            "timesteps": timesteps,
            "seed": seed,
            "n_envs": n_envs,
            "vec": vec,
            "max_minutes": max_minutes,
            "stop_at_steps": stop_at_steps,
        },
    }
    from awesomedog_gym.provenance import provenance, write_result_json

    write_result_json(out / "config.json", run_cfg)  # meta.provenance: versions, commit, command, date, machine

    (out / "monitor").mkdir(exist_ok=True)
    fns = [
        make_env_fn(training_env_kwargs(env_kwargs, i, cfg.get("terrain_seed_per_env", False)), seed, i, out / "monitor")
        for i in range(n_envs)
    ]
    vec_env = make_vec_env(fns, vec)
    import gymnasium as gym

    eval_steps = cfg["eval"].get("max_steps")
    eval_env = Monitor(gym.make(WALK_ENV_ID, **eval_kwargs, **({"max_episode_steps": int(eval_steps)} if eval_steps else {})))
    if cfg.get("normalize_reward", False):
        # Scale rewards by a running estimate of the return's spread (SB3 VecNormalize, rewards only):
        # it steadies the value targets and changes nothing at inference, so the saved model needs no statistics.
        from stable_baselines3.common.vec_env import VecNormalize

        gamma = float(cfg["hyperparams"].get("gamma", 0.99))
        vec_env = VecNormalize(vec_env, norm_obs=False, norm_reward=True, gamma=gamma)
        monitored = eval_env  # wrapped the same way, unscaled: EvalCallback wants matching env types
        eval_env = VecNormalize(DummyVecEnv([lambda: monitored]), training=False, norm_obs=False, norm_reward=False, gamma=gamma)
    TrackingLogger, WallClockLimit, StepLimit, TqdmProgress, GaitCheckpoint, BestModelMetadata = _callbacks()
    meta = walk_metadata(task, algo, cfg["env"])
    meta["seed"] = seed
    meta["provenance"] = provenance()  # what trained it: versions (MuJoCo's physics), commit, command, date, machine
    freq = int(eval_freq or cfg["eval"].get("freq", 20000))
    callbacks = [
        TrackingLogger(),
        EvalCallback(
            eval_env,
            n_eval_episodes=int(cfg["eval"].get("episodes", 3)),
            eval_freq=max(1, freq // n_envs),
            log_path=str(out / "eval"),
            best_model_save_path=str(out / "best"),
            deterministic=True,
            verbose=0,
            callback_on_new_best=BestModelMetadata(out / "best" / "best_model.zip", meta),
        ),
        GaitCheckpoint(
            meta, save_freq=max(1, int(cfg["checkpoint_freq"]) // n_envs), save_path=str(out / "checkpoints"), name_prefix=task
        ),
    ]
    if max_minutes is not None:
        callbacks.append(WallClockLimit(max_minutes))
    if stop_at_steps is not None:
        callbacks.append(StepLimit(int(stop_at_steps)))
    if progress_bar:
        callbacks.append(TqdmProgress(int(timesteps)))

    model = build_model(algo, vec_env, cfg, seed, str(out / "tb"))
    t0 = time.perf_counter()
    model.learn(total_timesteps=int(timesteps), callback=callbacks, progress_bar=False, tb_log_name=task)
    wall = time.perf_counter() - t0
    model_path = out / "model.zip"
    model.save(model_path)
    meta.update(timesteps=int(model.num_timesteps), train_wall_s=wall)
    write_metadata(model_path, meta)
    vec_env.close()
    eval_env.close()
    result: dict[str, Any] = {
        "model": model,
        "model_path": str(model_path),
        "timesteps": int(model.num_timesteps),
        "wall_s": wall,
        "steps_per_s": model.num_timesteps / wall if wall > 0 else None,
    }
    print(
        f"trained {task}/{algo} for {model.num_timesteps} steps in {wall / 60:.1f} min "
        f"({result['steps_per_s']:.0f} steps/s); saved {model_path}"
    )
    if final_eval:
        fe = cfg["final_eval"]
        trained_kwargs = {k: v for k, v in meta["env_kwargs"].items() if k != "residual"}
        evaluation = compare_tracking(
            sb3_predictor(model),
            {**trained_kwargs, **fe.get("env", {})},
            list(fe.get("terrains", ["flat"])),
            int(fe.get("episodes", 3)),
            int(fe.get("seed", 10000)),
            residual,
            include_scripted=True,
            include_random=task == "gait",
            progress=progress_bar,
            max_steps=fe.get("max_steps"),
        )
        evaluation.update(model=str(model_path), task=task, algo=algo, timesteps=int(model.num_timesteps), train_wall_s=wall)
        write_result_json(out / "evaluation.json", evaluation)
        ratio = evaluation["overall"]["speed_error_ratio"]
        print(f"speed-tracking error vs the scripted gait on the same seeds: x{ratio:.3f}; wrote {out / 'evaluation.json'}")
        result["evaluation"] = evaluation
    return result
