"""Behaviour cloning and DAgger with a stable-baselines3 policy as the student (no ``imitation`` package).

The student is an SB3 model (:func:`make_student`: a PPO whose actor-critic policy is trained here
by a supervised loss, never by PPO's), so it saves as an SB3 ``.zip`` that ``PPO.load``,
``evaluate_policy``, ``awesomedog evaluate --policy PATH`` and ``awesomedog compare`` take.

The data: an env whose observation is the student's; the teacher (``predict(obs)`` as SB3's, and
``reset()``) reads ``info["teacher_observation"]`` where the env puts it (the student sees less than
the teacher, e.g. a small depth image: :class:`~awesomedog_gym.train.student_view.StudentView`),
else the student's observation. Every step is labelled with the teacher's action, whoever drives.

- Round ``r`` of :func:`run_imitation` collects ``steps_per_round`` steps, each driven by the teacher
  with probability ``beta_r = beta * beta_decay ** r`` and by the student (deterministic) otherwise,
  appends them to the data set, and fits the student on all of it for ``epochs`` passes.
- BC: ``beta = 1`` and ``beta_decay = 1`` (the teacher drives every step, Pomerleau's behavioural cloning);
- DAgger (Ross et al. 2011): ``beta = 1``, ``beta_decay < 1``: the student drives more and more and
  the teacher labels the states the student reaches.

The loss is the negative log-likelihood of the teacher's action under the student's Gaussian (SB3's
``evaluate_actions``), minus ``ent_weight`` times its entropy. ``action_error`` (the report): the mean
over steps and action dimensions of |student's deterministic action - teacher's| / the action box's
half width (0: the same action; 1: off by half the box).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

#: The ``info`` key an env puts the teacher's own observation under.
TEACHER_OBSERVATION = "teacher_observation"


@dataclass(frozen=True)
class ImitationConfig:
    """One imitation run (see the module docstring). Steps are env steps; rates per gradient step."""

    steps_per_round: int = 2000
    """Env steps collected per round (the data set grows by this much each round)."""
    beta: float = 1.0
    """Probability that the teacher drives a step of round 0."""
    beta_decay: float = 0.5
    """beta of round r is beta * beta_decay ** r (1: BC, the teacher always drives)."""
    epochs: int = 5
    """Passes over the whole data set after each round."""
    batch_size: int = 256
    learning_rate: float = 1e-3
    """Adam's step size for the student's parameters."""
    ent_weight: float = 1e-3
    """Weight of the entropy bonus in the loss (keeps the Gaussian's spread from collapsing early)."""
    max_episode_steps: int | None = None
    """Cut each collected episode after this many steps (None: the env's own limit)."""

    def __post_init__(self) -> None:
        for name in ("steps_per_round", "epochs", "batch_size"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"imitation {name} must be a whole number >= 1, got {v!r}")
        for name, lo, hi in (("beta", 0.0, 1.0), ("beta_decay", 0.0, 1.0)):
            v = getattr(self, name)
            if not isinstance(v, (int, float)) or isinstance(v, bool) or not lo <= v <= hi:
                raise ValueError(f"imitation {name} must be a number in [{lo}, {hi}], got {v!r}")
        if not isinstance(self.learning_rate, (int, float)) or not 0 < self.learning_rate < 1:
            raise ValueError(f"imitation learning_rate must be a number in (0, 1), got {self.learning_rate!r}")
        if not isinstance(self.ent_weight, (int, float)) or not self.ent_weight >= 0:
            raise ValueError(f"imitation ent_weight must be a number >= 0, got {self.ent_weight!r}")
        if self.max_episode_steps is not None and (not isinstance(self.max_episode_steps, int) or self.max_episode_steps < 1):
            raise ValueError(f"imitation max_episode_steps must be a whole number >= 1, got {self.max_episode_steps!r}")

    @classmethod
    def from_dict(cls, raw: dict[str, Any], source: str = "imitation config") -> "ImitationConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(raw) - known)
        if unknown:
            raise ValueError(f"{source}: {', '.join(map(repr, unknown))} not imitation settings ({', '.join(sorted(known))})")
        return cls(**raw)

    def beta_of(self, round_index: int) -> float:
        return float(self.beta * self.beta_decay**round_index)


class _SpacesOnly:
    """A gymnasium env that only carries spaces: what SB3 needs to build a student's policy (never stepped)."""

    metadata: dict[str, Any] = {}
    render_mode = None
    spec = None

    def __init__(self, observation_space: Any, action_space: Any) -> None:
        self.observation_space, self.action_space = observation_space, action_space

    def reset(self, *, seed: int | None = None, options: Any = None):
        raise RuntimeError("a student's spaces-only env is not stepped: imitation collects from the real env")

    def step(self, action: Any):
        raise RuntimeError("a student's spaces-only env is not stepped: imitation collects from the real env")

    def close(self) -> None:
        pass

    @property
    def unwrapped(self) -> "_SpacesOnly":
        return self


def make_student(observation_space: Any, action_space: Any, seed: int = 0, policy_kwargs: dict[str, Any] | None = None) -> Any:
    """A PPO model for these spaces (``MultiInputPolicy`` for a ``Dict`` observation, else ``MlpPolicy``) on the CPU."""
    import gymnasium as gym
    from stable_baselines3 import PPO

    class SpacesOnly(_SpacesOnly, gym.Env):
        pass

    policy = "MultiInputPolicy" if isinstance(observation_space, gym.spaces.Dict) else "MlpPolicy"
    return PPO(policy, SpacesOnly(observation_space, action_space), seed=seed, device="cpu", policy_kwargs=policy_kwargs or {})


@dataclass
class Demonstrations:
    """The data set: the student's observations (a dict of arrays, or one array) and the teacher's actions."""

    observations: list[Any]
    actions: list[np.ndarray]

    def __len__(self) -> int:
        return len(self.actions)

    def arrays(self) -> tuple[Any, np.ndarray]:
        acts = np.asarray(self.actions, dtype=np.float32)
        first = self.observations[0]
        if isinstance(first, dict):
            return {k: np.stack([o[k] for o in self.observations]).astype(np.float32) for k in first}, acts
        return np.stack(self.observations).astype(np.float32), acts


@dataclass
class RoundStats:
    """What one round collected and how the fit went (``action_error``: see the module docstring)."""

    round: int
    beta: float
    steps: int
    dataset: int
    episodes: int
    finished: int
    fell: int
    mean_progress: float | None
    action_error: float
    loss: float
    wall_s: float


def _half_width(action_space: Any) -> np.ndarray:
    low, high = np.asarray(action_space.low, float), np.asarray(action_space.high, float)
    return np.where(np.isfinite(high - low) & (high > low), (high - low) / 2, 1.0)


def action_error(student_actions: np.ndarray, teacher_actions: np.ndarray, action_space: Any) -> float:
    """Mean |student - teacher| / the box's half width over steps and dimensions (see the module docstring)."""
    s = np.clip(np.asarray(student_actions, float), action_space.low, action_space.high)
    t = np.clip(np.asarray(teacher_actions, float), action_space.low, action_space.high)
    return float(np.mean(np.abs(s - t) / _half_width(action_space)))


def collect(
    env: Any,
    student: Any,
    teacher: Any,
    steps: int,
    beta: float,
    rng: np.random.Generator,
    data: Demonstrations,
    seed: int,
    max_episode_steps: int | None = None,
    deadline: float | None = None,
    on_step: Callable[[], None] | None = None,
) -> dict[str, Any]:
    """Roll ``steps`` steps (fewer if ``deadline``, a ``time.monotonic()``, passes), each driven by the
    teacher with probability ``beta``, labelled by the teacher; appends to ``data``. Episode ``k``
    resets with seed ``seed + k``. Returns episode counts and the student's ``action_error`` on them."""
    episodes = finished = fell = 0
    progress: list[float] = []
    student_acts, teacher_acts = [], []
    obs, info = None, {}
    ep_steps = 0
    for _ in range(steps):
        if deadline is not None and time.monotonic() > deadline:
            break
        if obs is None:
            if hasattr(teacher, "reset"):
                teacher.reset()
            obs, info = env.reset(seed=seed + episodes)
            ep_steps = 0
        teacher_action, _ = teacher.predict(info.get(TEACHER_OBSERVATION, obs), deterministic=True)
        student_action, _ = student.predict(obs, deterministic=True)
        teacher_action = np.asarray(teacher_action, dtype=np.float32).reshape(env.action_space.shape)
        student_action = np.asarray(student_action, dtype=np.float32).reshape(env.action_space.shape)
        data.observations.append({k: np.array(v) for k, v in obs.items()} if isinstance(obs, dict) else np.array(obs))
        data.actions.append(teacher_action)
        student_acts.append(student_action)
        teacher_acts.append(teacher_action)
        action = teacher_action if rng.random() < beta else student_action
        obs, _, terminated, truncated, info = env.step(action)
        ep_steps += 1
        if on_step is not None:
            on_step()
        if max_episode_steps is not None and ep_steps >= max_episode_steps:
            truncated = True
        if terminated or truncated:
            episodes += 1
            finished += int(bool(info.get("finished", False)))
            fell += int(bool(info.get("fallen", False)))
            if "progress" in info:
                progress.append(float(info["progress"]))
            obs = None
    n = len(student_acts)
    return {
        "steps": n,
        "episodes": episodes,
        "finished": finished,
        "fell": fell,
        "mean_progress": float(np.mean(progress)) if progress else None,
        "action_error": action_error(np.array(student_acts), np.array(teacher_acts), env.action_space) if n else math.nan,
        "next_seed": seed + episodes + (1 if obs is not None else 0),
    }


def fit(student: Any, data: Demonstrations, cfg: ImitationConfig, optimizer: Any, rng: np.random.Generator) -> float:
    """``cfg.epochs`` passes of minibatch Adam on the NLL loss over all of ``data``; the last epoch's mean loss."""
    import torch

    policy = student.policy
    policy.set_training_mode(True)
    obs, acts = data.arrays()
    n = len(acts)
    losses: list[float] = []
    for _ in range(cfg.epochs):
        order = rng.permutation(n)
        losses = []
        for start in range(0, n, cfg.batch_size):
            idx = order[start : start + cfg.batch_size]
            batch_obs = (
                {k: torch.as_tensor(v[idx]) for k, v in obs.items()} if isinstance(obs, dict) else torch.as_tensor(obs[idx])
            )
            _, log_prob, entropy = policy.evaluate_actions(batch_obs, torch.as_tensor(acts[idx]))
            loss = -log_prob.mean() - cfg.ent_weight * (entropy.mean() if entropy is not None else 0.0)
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            losses.append(float(loss.detach()))
    policy.set_training_mode(False)
    return float(np.mean(losses)) if losses else math.nan


def run_imitation(
    student: Any,
    env: Any,
    teacher: Any,
    cfg: ImitationConfig,
    total_steps: int,
    seed: int = 0,
    max_minutes: float | None = None,
    on_round: Callable[[RoundStats], None] | None = None,
    on_step: Callable[[], None] | None = None,
) -> list[RoundStats]:
    """Rounds of :func:`collect` and :func:`fit` until ``total_steps`` env steps were collected (or
    ``max_minutes`` of wall time passed: the round in progress stops collecting and is fitted).
    ``on_round(stats)`` after each round (logging, checkpoints); ``on_step()`` after each env step."""
    import torch

    rng = np.random.default_rng(seed)
    optimizer = torch.optim.Adam(student.policy.parameters(), lr=cfg.learning_rate)
    deadline = time.monotonic() + 60.0 * max_minutes if max_minutes is not None else None
    data = Demonstrations([], [])
    history: list[RoundStats] = []
    collected, episode_seed, r = 0, seed, 0
    while collected < total_steps and (deadline is None or time.monotonic() < deadline):
        t0 = time.perf_counter()
        beta = cfg.beta_of(r)
        steps = min(cfg.steps_per_round, total_steps - collected)
        got = collect(env, student, teacher, steps, beta, rng, data, episode_seed, cfg.max_episode_steps, deadline, on_step)
        if got["steps"] == 0:
            break
        collected += got["steps"]
        episode_seed = got["next_seed"]
        loss = fit(student, data, cfg, optimizer, rng)
        stats = RoundStats(
            round=r,
            beta=beta,
            steps=got["steps"],
            dataset=len(data),
            episodes=got["episodes"],
            finished=got["finished"],
            fell=got["fell"],
            mean_progress=got["mean_progress"],
            action_error=got["action_error"],
            loss=loss,
            wall_s=time.perf_counter() - t0,
        )
        history.append(stats)
        if on_round is not None:
            on_round(stats)
        r += 1
    return history
