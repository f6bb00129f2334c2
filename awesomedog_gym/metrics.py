"""Lap metrics: run a policy for episodes and summarise finished / lap time / cones / falls.

A policy is anything with stable-baselines3's ``predict(observation, state=None,
episode_start=None, deterministic=True) -> (action, state)``; an optional ``reset()``
is called at each episode start.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Protocol

import gymnasium as gym
import numpy as np


class Policy(Protocol):
    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]: ...


@dataclass
class EpisodeResult:
    """One lap. Times in seconds (sim time unless named wall), lengths in metres. ``extra``: the
    expert's last ``expert_state`` / ``no_path`` where the policy reports them, and on the parkour
    envs ``cones_hit_xy``, the world (x, y) of each cone hit (absent on a clean lap)."""

    seed: int
    finished: bool
    lap_time: float
    cones_hit: int
    fell: bool
    sim_time: float
    wall_time: float
    path_length: float
    progress: float
    steps: int
    physics_error: bool = False
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def real_time_factor(self) -> float:
        return self.sim_time / self.wall_time if self.wall_time > 0 else float("inf")

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        d["real_time_factor"] = self.real_time_factor
        return d


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval (lo, hi) for a success rate of ``successes`` in ``n`` trials.

    ``z``: the normal quantile, 1.96 for a 95% interval. Unlike the normal approximation it stays
    within [0, 1] and is not empty at 0 or n successes (5 of 10: about 0.237..0.763)."""
    if isinstance(n, bool) or isinstance(successes, bool) or n < 1 or not 0 <= successes <= n:
        raise ValueError(f"wilson_interval needs 0 <= successes <= n and n >= 1, got {successes} of {n}")
    if not z > 0:
        raise ValueError(f"wilson_interval needs z > 0, got {z}")
    p = successes / n
    z2 = z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * float(np.sqrt(p * (1 - p) / n + z2 / (4 * n * n))) / (1 + z2 / n)
    return max(0.0, centre - half), min(1.0, centre + half)


def mean_interval(values: list[float] | np.ndarray, z: float = 1.96) -> tuple[float, float] | None:
    """The normal-approximation interval (lo, hi) of the mean of ``values`` (``z`` 1.96: 95%), from
    their sample standard deviation; None for fewer than 2 values (no spread to measure). For lap
    times: dozens of laps make their mean near normal whatever a single lap's spread."""
    v = np.asarray(values, dtype=float)
    if v.size < 2:
        return None
    half = z * float(v.std(ddof=1)) / float(np.sqrt(v.size))
    mean = float(v.mean())
    return mean - half, mean + half


def summarise(results: list[EpisodeResult]) -> dict[str, Any]:
    """Success rate, mean lap time of finished laps, cones, falls, real-time factor."""
    if not results:
        return {"episodes": 0}
    finished = [r for r in results if r.finished]
    clean = [r for r in finished if r.cones_hit == 0]
    sim = sum(r.sim_time for r in results)
    wall = sum(r.wall_time for r in results)
    return {
        "episodes": len(results),
        "finished": len(finished),
        "finished_clean": len(clean),
        "success_rate": len(finished) / len(results),
        "clean_success_rate": len(clean) / len(results),
        "mean_lap_time": float(np.mean([r.lap_time for r in finished])) if finished else None,
        "best_lap_time": float(min(r.lap_time for r in finished)) if finished else None,
        "mean_cones_hit": float(np.mean([r.cones_hit for r in results])),
        "falls": sum(r.fell for r in results),
        "mean_path_length": float(np.mean([r.path_length for r in results])),
        "real_time_factor": sim / wall if wall > 0 else None,
    }


def run_episode(
    env: gym.Env,
    policy: Policy,
    seed: int,
    deterministic: bool = True,
    on_step: Callable[[dict[str, Any], np.ndarray, dict[str, Any]], None] | None = None,
) -> EpisodeResult:
    """Roll one episode of ``env`` with ``policy``; ``on_step(obs, action, info)`` sees every step."""
    if hasattr(policy, "reset"):
        policy.reset()
    obs, info = env.reset(seed=seed)
    state = None
    episode_start = np.ones(1, dtype=bool)
    path_length = 0.0
    last_xy = np.asarray(info["true_pose"][:2], dtype=float)
    steps = 0
    t0 = time.perf_counter()
    while True:
        action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)
        episode_start = np.zeros(1, dtype=bool)
        obs, _, terminated, truncated, info = env.step(action)
        steps += 1
        xy = np.asarray(info["true_pose"][:2], dtype=float)
        path_length += float(np.linalg.norm(xy - last_xy))
        last_xy = xy
        if on_step is not None:
            on_step(obs, np.asarray(action), info)
        if terminated or truncated:
            break
    wall = time.perf_counter() - t0
    extra = {k: info[k] for k in ("expert_state", "no_path") if k in info}
    hit = getattr(env.unwrapped, "cones_hit_mask", None)  # parkour envs: which cones, to see where a lap goes wrong
    if hit is not None and hit.any():
        extra["cones_hit_xy"] = [
            [round(float(x), 3), round(float(y), 3)] for x, y, *_ in np.asarray(env.unwrapped.track.cones)[hit]
        ]
    return EpisodeResult(
        seed=seed,
        finished=bool(info["finished"]),
        lap_time=float(info["lap_time"]),
        cones_hit=int(info["cones_hit"]),
        fell=bool(info["fallen"]),
        sim_time=float(info["sim_time"]),
        wall_time=wall,
        path_length=path_length,
        progress=float(info["progress"]),
        steps=steps,
        physics_error=bool(info.get("physics_error", False)),
        extra=extra,
    )


def write_json(path: str | Path, results: list[EpisodeResult], meta: dict[str, Any] | None = None) -> Path:
    """Write ``{"episodes": [...], "summary": {...}, "meta": {...}}`` atomically; ``meta`` gains
    ``provenance`` (versions, commit, command, date, machine: :mod:`awesomedog_gym.provenance`)."""
    from awesomedog_gym.provenance import write_result_json

    return write_result_json(
        path, {"episodes": [r.to_dict() for r in results], "summary": summarise(results), "meta": dict(meta or {})}
    )


def read_json(path: str | Path) -> tuple[dict[str, Any], list[dict[str, Any]]] | None:
    """``(meta, episodes)`` of a lap JSON as :func:`write_json` writes it (episodes as plain dicts);
    None for a JSON that holds no laps (e.g. a training evaluation). Raises ``ValueError`` naming
    the file when it cannot be read or is not JSON."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"cannot read {path}: {exc}") from None
    episodes = data.get("episodes") if isinstance(data, dict) else None
    if not isinstance(episodes, list):
        return None
    meta = data.get("meta", {})
    return (meta if isinstance(meta, dict) else {}), episodes


def format_table(results: list[EpisodeResult]) -> str:
    """A plain-text table, one row per episode, then the summary."""
    header = f"{'seed':>5} {'finished':>8} {'lap[s]':>7} {'cones':>5} {'fell':>5} {'path[m]':>7} {'progress[m]':>11} {'RTF':>6}"
    rows = [header, "-" * len(header)]
    for r in results:
        rows.append(
            f"{r.seed:>5} {str(r.finished):>8} {r.lap_time:>7.2f} {r.cones_hit:>5} {str(r.fell):>5} "
            f"{r.path_length:>7.2f} {r.progress:>11.2f} {r.real_time_factor:>6.1f}"
        )
    s = summarise(results)
    rows.append("-" * len(header))
    lap = f"{s['mean_lap_time']:.2f} s" if s.get("mean_lap_time") is not None else "-"
    rows.append(
        f"finished {s['finished']}/{s['episodes']} (clean {s['finished_clean']}), mean lap {lap}, "
        f"mean cones hit {s['mean_cones_hit']:.2f}, falls {s['falls']}, real-time factor {s['real_time_factor']:.1f}x"
    )
    return "\n".join(rows)
