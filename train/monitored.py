"""The tail every training env shares: SB3's Monitor (per-episode CSV) and seeding by rank."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym


def monitored(env: gym.Env, seed: int, rank: int, monitor_dir: Path | None, info_keywords: tuple[str, ...] = ()) -> gym.Env:
    """``env`` wrapped in SB3's ``Monitor`` (its CSV ``monitor_dir/<rank>.monitor.csv``; None: no file,
    ``info_keywords`` also logged), reset with seed ``seed + rank`` and its action space seeded the same."""
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(env, str(monitor_dir / f"{rank}") if monitor_dir is not None else None, info_keywords=info_keywords)
    env.reset(seed=seed + rank)
    env.action_space.seed(seed + rank)
    return env
