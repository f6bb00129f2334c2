"""Train an agent on the parkour itself (``awesomedog train parkour --algo ppo|bc|dagger``), on generated courses.

- ``ppo``: SB3 PPO on Parkour-v0's command action, reading the keys of ``observation_keys`` (the
  packaged ``parkour_ppo.json``: ``proprio`` and the privileged ``scan``, ``observe_scan=True``,
  :mod:`awesomedog_gym.envs.parkour_scan`): the ``ppo-scan`` teacher.
- ``bc`` / ``dagger``: a student cloned from the expert (:class:`~awesomedog_gym.experts.expert_policy.ExpertPolicy`
  the demonstrator) by :mod:`awesomedog_gym.train.imitation`, seeing ``student.keys`` (``proprio``, ``pose``)
  and a ``student.depth_size`` depth image (:class:`~awesomedog_gym.train.student_view.StudentView`):
  ``bc-depth`` / ``dagger-depth``. The expert runs with its own camera and ``expert_config``.

The courses: the config's ``env`` (``track="generated"``, a ``difficulty``: a new training course at
every reset, never a test course, :mod:`awesomedog_gym.suites`); episodes cut at ``max_episode_steps``.

What a run writes to ``out`` (as the gait training, :mod:`awesomedog_gym.train.trainer`):
``config.json`` (the config with the CLI's values, ``meta.provenance``); ``tb/`` (TensorBoard: PPO's
``rollout/`` and ``train/`` plus ``parkour/finished`` and ``parkour/progress`` of the episodes that ended;
imitation's ``imitation/loss``, ``imitation/action_error``, ``imitation/beta``, ``imitation/dataset``,
``rollout/finished``, ``rollout/progress`` per round); ``checkpoints/parkour_<steps>_steps.zip``;
``model.zip``, whose metadata (:mod:`awesomedog_gym.train.metadata`) holds ``observation_kwargs`` (the
env keywords of its observation and command interface, ``command_slew``: ``awesomedog evaluate --policy`` and ``compare`` build its env with
them), ``observation_keys``, the training config, ``timesteps``, ``train_wall_s``, ``steps_per_s`` and
provenance; ``training.json`` (throughput and, for imitation, every round's statistics).
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from awesomedog_gym.json_object import parse_json_object

PARKOUR_ALGOS = ("ppo", "bc", "dagger")
#: Info keys the training envs keep (the rest is dropped before SB3 copies it each step: :mod:`.info_filter`).
PARKOUR_INFO_KEYS = ("finished", "fallen", "progress", "cones_hit")
DEFAULT_MAX_EPISODE_STEPS = (
    3000  # 60 s of sim time: over twice the expert's lap of a generated easy course (train-easy 0-3: 24.7 s)
)


def default_parkour_config_path(algo: str):
    return resources.files("awesomedog_gym.train") / "configs" / f"parkour_{algo}.json"


def load_parkour_config(algo: str, path: str | Path | None = None) -> dict[str, Any]:
    """The config of ``algo`` (the packaged ``parkour_<algo>.json`` unless ``path``), checked: env keywords
    Parkour-v0 takes, PPO hyperparameters, imitation settings; a ``ValueError`` names what is wrong."""
    from awesomedog_gym import PARKOUR_ENV_ID
    from awesomedog_gym.env_keywords import check_env_kwargs

    if algo not in PARKOUR_ALGOS:
        raise ValueError(f"the parkour trains with --algo {', '.join(PARKOUR_ALGOS)}, got {algo!r}")
    if path is None:
        source, text = f"packaged config parkour_{algo}.json", default_parkour_config_path(algo).read_text(encoding="utf-8")
    else:
        p = Path(path)
        if not p.is_file():
            raise ValueError(f"config file {p} does not exist")
        source, text = str(p), p.read_text(encoding="utf-8")
    cfg = parse_json_object(text, source)
    if cfg.get("task", "parkour") != "parkour" or cfg.get("algo", algo) != algo:
        raise ValueError(f"{source} is a {cfg.get('task')}/{cfg.get('algo')} config, not parkour/{algo}")
    for key in ("env", "hyperparams", "policy_kwargs", "eval", "imitation", "student", "expert_config"):
        if key in cfg and not isinstance(cfg[key], dict):
            raise ValueError(f"{source}: field {key!r} must be an object")
    cfg.setdefault("env", {"track": "generated", "difficulty": "easy"})
    cfg.setdefault("policy_kwargs", {})
    cfg.setdefault("max_episode_steps", DEFAULT_MAX_EPISODE_STEPS)
    cfg.setdefault("timesteps", 100_000)
    cfg.setdefault("checkpoint_freq", 50_000)
    from awesomedog_gym.train.trainer import check_whole_number

    for key in ("timesteps", "max_episode_steps", "checkpoint_freq"):
        check_whole_number(cfg[key], key, source)
    check_env_kwargs(PARKOUR_ENV_ID, cfg["env"], f"{source}: env")
    if algo == "ppo":
        import stable_baselines3 as sb3

        cfg.setdefault("hyperparams", {})
        cfg.setdefault("n_envs", 2)
        cfg.setdefault("vec", "dummy")
        cfg.setdefault("observation_keys", None)
        cfg.setdefault("eval", {"freq": 20_000, "episodes": 3, "env": {}})
        check_env_kwargs(PARKOUR_ENV_ID, cfg["eval"].get("env", {}), f"{source}: eval.env")
        from awesomedog_gym.train.trainer import check_hyperparams, check_vec

        check_hyperparams(sb3.PPO, cfg["hyperparams"], source)

        check_vec(cfg["vec"], f"{source}: ")
        cfg.setdefault("initial_action", None)
        if cfg["initial_action"] is not None:
            check_initial_action(cfg["initial_action"], source)
        cfg.setdefault("warm_start", None)
        if cfg["warm_start"] is not None:
            if cfg["initial_action"] is not None:
                raise ValueError(f"{source}: initial_action and warm_start both set the untrained policy; keep one")
            check_warm_start(cfg["warm_start"], source)
        cfg.setdefault("critic_warmup_steps", 0)
        check_whole_number(cfg["critic_warmup_steps"], "critic_warmup_steps", source, minimum=0)
    else:
        from awesomedog_gym.train.imitation import ImitationConfig
        from awesomedog_gym.train.policies import expert_config

        cfg.setdefault("imitation", {})
        cfg.setdefault("student", {})
        cfg.setdefault("expert_config", {})
        ImitationConfig.from_dict(cfg["imitation"], f"{source}: imitation")
        expert_config(cfg["expert_config"])
        unknown = sorted(set(cfg["student"]) - {"keys", "depth_size"})
        if unknown:
            raise ValueError(f"{source}: student {', '.join(map(repr, unknown))} unknown (student takes keys, depth_size)")
    cfg["task"], cfg["algo"], cfg["source"] = "parkour", algo, source
    return cfg


def parkour_metadata(
    algo: str, cfg: dict[str, Any], observation_kwargs: dict[str, Any], keys: list[str] | None
) -> dict[str, Any]:
    """The metadata stored inside a parkour model (see the module docstring)."""
    from awesomedog_gym import PARKOUR_ENV_ID
    from awesomedog_gym.control import CONTROL_DT
    from awesomedog_gym.provenance import provenance

    return {
        "task": "parkour",
        "algo": "ppo",  # the SB3 class that loads it (a BC/DAgger student is a PPO model)
        "trained_by": algo,
        "env_id": PARKOUR_ENV_ID,
        "observation_kwargs": observation_kwargs,
        "observation_keys": keys,
        "env_kwargs": cfg["env"],
        "config": {k: v for k, v in cfg.items() if k != "source"},
        "dt": CONTROL_DT,
        "provenance": provenance(),
    }


def check_initial_action(initial: Any, source: str) -> None:
    """``initial_action`` = ``{"mean": [speed, turn, amplitude], "std": [..3 values > 0]}``, the command
    the untrained policy's Gaussian is centred on and its spread; a ``ValueError`` names what is wrong."""
    if not isinstance(initial, dict) or set(initial) != {"mean", "std"}:
        raise ValueError(f"{source}: initial_action must be an object with 'mean' and 'std', got {initial!r}")
    for key in ("mean", "std"):
        v = initial[key]
        if not (
            isinstance(v, list)
            and len(v) == 3
            and all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in v)
        ):
            raise ValueError(f"{source}: initial_action.{key} must be 3 finite numbers (speed, turn, amplitude), got {v!r}")
    if min(initial["std"]) <= 0:
        raise ValueError(f"{source}: initial_action.std must be > 0, got {initial['std']!r}")


def check_warm_start(warm: Any, source: str) -> None:
    """``warm_start`` = ``{"timesteps": N, "imitation": {...}, "expert_config": {...}}`` (the last two
    optional): N expert-labelled steps of imitation (:class:`~awesomedog_gym.train.imitation.ImitationConfig`)
    into the PPO policy before PPO starts; a ``ValueError`` names what is wrong."""
    from awesomedog_gym.train.imitation import ImitationConfig
    from awesomedog_gym.train.policies import expert_config
    from awesomedog_gym.train.trainer import check_whole_number

    if not isinstance(warm, dict):
        raise ValueError(f"{source}: warm_start must be an object, got {warm!r}")
    unknown = sorted(set(warm) - {"timesteps", "imitation", "expert_config"})
    if unknown:
        raise ValueError(
            f"{source}: warm_start {', '.join(map(repr, unknown))} unknown (it takes timesteps, imitation, expert_config)"
        )
    check_whole_number(warm.get("timesteps"), "warm_start.timesteps", source)
    for key in ("imitation", "expert_config"):
        if not isinstance(warm.get(key, {}), dict):
            raise ValueError(f"{source}: warm_start.{key} must be an object")
    ImitationConfig.from_dict(warm.get("imitation", {}), f"{source}: warm_start.imitation")
    expert_config(warm.get("expert_config", {}))


def actor_parameters(policy: Any) -> list[Any]:
    """The parameters of an SB3 actor-critic policy that move its actions: the actor's layers, the
    action head, the log std, and the features extractor the actor reads (shared or its own)."""
    extractor = policy.features_extractor if policy.share_features_extractor else policy.pi_features_extractor
    return [
        *policy.mlp_extractor.policy_net.parameters(),
        *policy.action_net.parameters(),
        policy.log_std,
        *extractor.parameters(),
    ]


def _critic_warmup():
    from stable_baselines3.common.callbacks import BaseCallback

    class CriticWarmup(BaseCallback):
        """PPO's updates train the value function alone until ``steps`` env steps were collected: the
        actor (:func:`actor_parameters`) is frozen, so a policy warm-started by imitation is not moved
        by advantages from a critic that has not yet learned its returns. Unfrozen at the end of the
        first rollout past ``steps``, so the update after it is the first to move the actor."""

        def __init__(self, steps: int) -> None:
            super().__init__()
            self.steps = steps
            self.frozen = False

        def _freeze(self, frozen: bool) -> None:
            for p in actor_parameters(self.model.policy):
                p.requires_grad_(not frozen)
            self.frozen = frozen

        def _on_training_start(self) -> None:
            self._freeze(True)

        def _on_step(self) -> bool:
            return True

        def _on_rollout_end(self) -> None:
            if self.frozen and self.num_timesteps >= self.steps:
                self._freeze(False)

    return CriticWarmup


def set_initial_action(model: Any, mean: list[float], std: list[float]) -> None:
    """Centre an SB3 Gaussian policy's untrained actions on ``mean`` with spread ``std`` (per action
    dimension): the action net's bias becomes ``mean`` (its weights, initialised with gain 0.01,
    stay), its log std ``log(std)``."""
    import torch

    with torch.no_grad():
        model.policy.action_net.bias.copy_(torch.as_tensor(mean, dtype=torch.float32))
        model.policy.log_std.copy_(torch.log(torch.as_tensor(std, dtype=torch.float32)))


def _env_fn(env_kwargs: dict[str, Any], keys: list[str] | None, max_steps: int, seed: int, rank: int, monitor_dir: Path | None):
    def _init():
        import gymnasium as gym

        from awesomedog_gym import PARKOUR_ENV_ID
        from awesomedog_gym.train.info_filter import KeepInfoKeys
        from awesomedog_gym.train.monitored import monitored

        env = gym.make(PARKOUR_ENV_ID, **env_kwargs, max_episode_steps=max_steps)
        if keys:
            env = gym.wrappers.FilterObservation(env, list(keys))
        env = KeepInfoKeys(env, PARKOUR_INFO_KEYS)
        return monitored(env, seed, rank, monitor_dir, info_keywords=("finished", "progress"))

    return _init


def _parkour_logger():
    from stable_baselines3.common.callbacks import BaseCallback

    class ParkourLogger(BaseCallback):
        """Logs ``parkour/finished`` and ``parkour/progress`` (m) over the episodes that ended in each rollout."""

        def _on_rollout_start(self) -> None:
            self._finished: list[float] = []
            self._progress: list[float] = []

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                ep = info.get("episode")
                if ep is not None:
                    self._finished.append(float(ep.get("finished", 0.0)))
                    self._progress.append(float(ep.get("progress", 0.0)))
            return True

        def _on_rollout_end(self) -> None:
            if self._finished:
                self.logger.record("parkour/finished", float(np.mean(self._finished)))
                self.logger.record("parkour/progress", float(np.mean(self._progress)))

    return ParkourLogger


def train_parkour(
    algo: str,
    timesteps: int | None = None,
    seed: int = 0,
    n_envs: int | None = None,
    out: str | Path = "runs/parkour",
    config: str | Path | None = None,
    vec: str | None = None,
    progress_bar: bool = True,
    max_minutes: float | None = None,
    torch_threads: int = 1,
    eval_freq: int | None = None,
) -> dict[str, Any]:
    """Train (see the module docstring); returns ``{"model_path", "timesteps", "wall_s", "steps_per_s", ...}``."""
    import torch

    from awesomedog_gym.provenance import write_result_json

    cfg = load_parkour_config(algo, config)
    if algo != "ppo" and (n_envs not in (None, 1) or vec not in (None, "dummy")):
        raise ValueError("--n-envs and --vec go with --algo ppo: the expert labels one env")
    timesteps = int(timesteps if timesteps is not None else cfg["timesteps"])
    torch.set_num_threads(int(torch_threads))
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cli = {"timesteps": timesteps, "seed": seed, "n_envs": n_envs, "vec": vec, "max_minutes": max_minutes}
    write_result_json(out / "config.json", {**cfg, "cli": cli})
    if algo == "ppo":
        result = _train_ppo(cfg, timesteps, seed, n_envs, out, vec, progress_bar, max_minutes, eval_freq)
    else:
        result = _train_imitation(cfg, timesteps, seed, out, progress_bar, max_minutes)
    write_result_json(out / "training.json", {k: v for k, v in result.items() if k != "model"})
    print(
        f"trained parkour/{algo} for {result['timesteps']} steps in {result['wall_s'] / 60:.1f} min "
        f"({result['steps_per_s']:.0f} steps/s); saved {result['model_path']}"
    )
    return result


def _train_ppo(cfg, timesteps, seed, n_envs, out, vec, progress_bar, max_minutes, eval_freq) -> dict[str, Any]:
    import stable_baselines3 as sb3
    from stable_baselines3.common.callbacks import EvalCallback

    from awesomedog_gym.train.metadata import write_metadata
    from awesomedog_gym.train.trainer import _callbacks, learning_rate_schedule, make_vec_env

    _, WallClockLimit, _, TqdmProgress, GaitCheckpoint, BestModelMetadata = _callbacks()
    n_envs = int(n_envs or cfg["n_envs"])
    vec = vec or cfg["vec"]
    keys = cfg.get("observation_keys")
    env_kwargs = dict(cfg["env"])
    observation_kwargs = {k: env_kwargs[k] for k in ("depth", "depth_every", "observe_scan", "command_slew") if k in env_kwargs}
    meta = parkour_metadata("ppo", cfg, observation_kwargs, keys)
    (out / "monitor").mkdir(exist_ok=True)
    fns = [_env_fn(env_kwargs, keys, cfg["max_episode_steps"], seed, i, out / "monitor") for i in range(n_envs)]
    vec_env = make_vec_env(fns, vec)
    eval_env = _env_fn({**env_kwargs, **cfg["eval"].get("env", {})}, keys, cfg["max_episode_steps"], seed + 10_000, 0, None)()
    freq = int(eval_freq or cfg["eval"].get("freq", 20_000))
    callbacks = [
        _parkour_logger()(),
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
            meta,
            save_freq=max(1, int(cfg["checkpoint_freq"]) // n_envs),
            save_path=str(out / "checkpoints"),
            name_prefix="parkour",
        ),
    ]
    if progress_bar:
        callbacks.append(TqdmProgress(timesteps))
    hyperparams = dict(cfg["hyperparams"])
    if "learning_rate" in hyperparams:
        hyperparams["learning_rate"] = learning_rate_schedule(hyperparams["learning_rate"], cfg["source"])
    policy = "MultiInputPolicy"
    model = sb3.PPO(
        policy,
        vec_env,
        seed=seed,
        device="cpu",
        verbose=0,
        tensorboard_log=str(out / "tb"),
        policy_kwargs=dict(cfg["policy_kwargs"]),
        **hyperparams,
    )
    if cfg.get("initial_action") is not None:
        set_initial_action(model, cfg["initial_action"]["mean"], cfg["initial_action"]["std"])
    warm: dict[str, Any] | None = None
    if cfg.get("warm_start") is not None:
        warm = _warm_start(model, cfg, env_kwargs, meta, seed, out, progress_bar, max_minutes)
    t0 = time.perf_counter()
    if max_minutes is not None:  # the warm start's minutes count against the run's
        callbacks.append(WallClockLimit(max(max_minutes - (warm["wall_s"] if warm else 0.0) / 60.0, 1e-3)))
    if cfg["critic_warmup_steps"] > 0:
        callbacks.append(_critic_warmup()(cfg["critic_warmup_steps"]))
    model.learn(total_timesteps=timesteps, callback=callbacks, progress_bar=False, tb_log_name="parkour")
    ppo_wall = time.perf_counter() - t0
    wall = ppo_wall + (warm["wall_s"] if warm else 0.0)  # the run's budget: the warm start and PPO
    model_path = out / "model.zip"
    model.save(model_path)
    steps = int(model.num_timesteps)
    meta.update(timesteps=steps, train_wall_s=wall, steps_per_s=steps / ppo_wall if ppo_wall > 0 else None)
    if warm is not None:
        meta["warm_start"] = {k: warm[k] for k in ("timesteps", "wall_s", "model_path")}
    write_metadata(model_path, meta)
    vec_env.close()
    eval_env.close()
    result = {
        "model": model,
        "model_path": str(model_path),
        "timesteps": steps,
        "wall_s": wall,
        "steps_per_s": meta["steps_per_s"],
    }
    if warm is not None:
        result["warm_start"] = warm
    return result


def _rounds_json(history: list[Any]) -> list[dict[str, Any]]:
    """Imitation rounds as JSON objects (a NaN, e.g. the action error of a round that drove no step, as null)."""
    return [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in asdict(h).items()} for h in history]


def _log_imitation_round(logger: Any, bar: Any, stats: Any, step: int) -> None:
    """One imitation round (:class:`~awesomedog_gym.train.imitation.RoundStats`) in TensorBoard at env
    step ``step`` (``imitation/loss``, ``action_error``, ``beta``, ``dataset``; ``rollout/finished``
    and ``rollout/progress`` of its episodes) and in the progress bar's postfix."""
    for key in ("loss", "action_error", "beta", "dataset"):
        logger.record(f"imitation/{key}", float(getattr(stats, key)))
    if stats.episodes:
        logger.record("rollout/finished", stats.finished / stats.episodes)
        if stats.mean_progress is not None:
            logger.record("rollout/progress", stats.mean_progress)
    logger.dump(step)
    bar.set_postfix(loss=f"{stats.loss:.3f}", err=f"{stats.action_error:.3f}", refresh=False)


def _warm_start(model, cfg, env_kwargs, meta, seed, out, progress_bar, max_minutes) -> dict[str, Any]:
    """Imitation of the expert into ``model``'s own policy before PPO (``cfg["warm_start"]``): the expert
    drives and labels a Parkour-v0 of the run's courses with its own camera, the policy reads the
    PPO observation (the same keys, :class:`~awesomedog_gym.train.student_view.StudentView` without a
    camera of its own). Writes ``warm_start.zip`` (the policy as PPO receives it, loadable and
    evaluable as any parkour model) and ``tb/warm_start/``; returns its statistics."""
    import sys

    import gymnasium as gym
    from stable_baselines3.common.logger import configure
    from tqdm import tqdm

    from awesomedog_gym import PARKOUR_ENV_ID
    from awesomedog_gym.experts.expert_policy import ExpertPolicy
    from awesomedog_gym.train.imitation import ImitationConfig, run_imitation
    from awesomedog_gym.train.metadata import write_metadata
    from awesomedog_gym.train.policies import expert_config
    from awesomedog_gym.train.student_view import StudentView

    warm = cfg["warm_start"]
    icfg = ImitationConfig.from_dict({"max_episode_steps": cfg["max_episode_steps"], **warm.get("imitation", {})})
    expert_cfg = expert_config(warm.get("expert_config", {}))
    env = gym.make(PARKOUR_ENV_ID, **{**env_kwargs, **ExpertPolicy.env_kwargs(expert_cfg)})
    view = StudentView(env, tuple(model.observation_space.spaces), depth_size=None)
    if view.observation_space != model.observation_space:
        env.close()
        raise ValueError(
            f"{cfg['source']}: warm_start needs a PPO observation the expert's env also gives without its camera "
            f"(keys {sorted(model.observation_space.spaces)}); drop 'depth' from observation_keys"
        )
    teacher = ExpertPolicy.for_env(env, config=expert_cfg)
    logger = configure(str(out / "tb" / "warm_start"), ["tensorboard"])
    bar = tqdm(
        total=warm["timesteps"],
        unit="step",
        desc="warm start (expert labels)",
        file=sys.stderr,
        dynamic_ncols=True,
        disable=not progress_bar,
    )
    collected = [0]

    def on_round(stats) -> None:
        collected[0] += stats.steps
        _log_imitation_round(logger, bar, stats, collected[0])

    t0 = time.perf_counter()
    try:
        history = run_imitation(
            model, view, teacher, icfg, warm["timesteps"], seed, max_minutes, on_round, on_step=lambda: bar.update(1)
        )
    finally:
        bar.close()
        env.close()
        logger.close()
    wall = time.perf_counter() - t0
    steps = sum(h.steps for h in history)
    path = out / "warm_start.zip"
    model.save(path)
    write_metadata(
        path, {**meta, "trained_by": "dagger" if icfg.beta_decay < 1 else "bc", "timesteps": steps, "train_wall_s": wall}
    )
    rounds = _rounds_json(history)
    return {"timesteps": steps, "wall_s": wall, "model_path": str(path), "rounds": rounds}


def _train_imitation(cfg, timesteps, seed, out, progress_bar, max_minutes) -> dict[str, Any]:
    import sys

    import gymnasium as gym
    from stable_baselines3.common.logger import configure
    from tqdm import tqdm

    from awesomedog_gym import PARKOUR_ENV_ID
    from awesomedog_gym.experts.expert_policy import ExpertPolicy
    from awesomedog_gym.train.imitation import ImitationConfig, make_student, run_imitation
    from awesomedog_gym.train.metadata import write_metadata
    from awesomedog_gym.train.policies import expert_config
    from awesomedog_gym.train.student_view import STUDENT_DEPTH_SIZE, STUDENT_KEYS, StudentView, student_env_kwargs

    icfg = ImitationConfig.from_dict({"max_episode_steps": cfg["max_episode_steps"], **cfg["imitation"]})
    expert_cfg = expert_config(cfg["expert_config"])
    keys = list(cfg["student"].get("keys", STUDENT_KEYS))
    depth_size = tuple(cfg["student"].get("depth_size", STUDENT_DEPTH_SIZE))
    observation_kwargs = {**student_env_kwargs(depth_size, tuple(keys)), "observe_scan": False}
    route = {k: observation_kwargs[k] for k in ("observe_route",) if k in observation_kwargs}  # the student's route ahead
    env = gym.make(PARKOUR_ENV_ID, **{**cfg["env"], **ExpertPolicy.env_kwargs(expert_cfg), **route})
    teacher = ExpertPolicy.for_env(env, config=expert_cfg)
    view = StudentView(env, tuple(keys), depth_size)
    student = make_student(view.observation_space, view.action_space, seed=seed, policy_kwargs=dict(cfg["policy_kwargs"]))
    logger = configure(str(out / "tb" / "parkour_1"), ["tensorboard"])
    student.set_logger(logger)
    meta = parkour_metadata(cfg["algo"], cfg, observation_kwargs, [*keys, "depth"])
    (out / "checkpoints").mkdir(exist_ok=True)
    bar = tqdm(
        total=timesteps, unit="step", desc=f"train {cfg['algo']}", file=sys.stderr, dynamic_ncols=True, disable=not progress_bar
    )
    collected = [0]
    last_checkpoint = [0]

    def on_round(stats) -> None:
        collected[0] += stats.steps
        _log_imitation_round(logger, bar, stats, collected[0])
        if collected[0] - last_checkpoint[0] >= cfg["checkpoint_freq"]:
            path = out / "checkpoints" / f"parkour_{collected[0]}_steps.zip"
            student.save(path)
            write_metadata(path, {**meta, "timesteps": collected[0]})
            last_checkpoint[0] = collected[0]

    t0 = time.perf_counter()
    try:
        history = run_imitation(
            student, view, teacher, icfg, timesteps, seed, max_minutes, on_round, on_step=lambda: bar.update(1)
        )
    finally:
        bar.close()
        env.close()
    wall = time.perf_counter() - t0
    steps = sum(h.steps for h in history)
    model_path = out / "model.zip"
    student.save(model_path)
    meta.update(timesteps=steps, train_wall_s=wall, steps_per_s=steps / wall if wall > 0 else None, rounds=len(history))
    write_metadata(model_path, meta)
    logger.close()
    rounds = _rounds_json(history)
    return {
        "model": student,
        "model_path": str(model_path),
        "timesteps": steps,
        "wall_s": wall,
        "steps_per_s": meta["steps_per_s"],
        "rounds": rounds,
    }
