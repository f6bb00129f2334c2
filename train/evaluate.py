"""Command-tracking evaluation on Walk-v0: a learned/residual policy against the scripted gait, same seeds.

The scripted gait is measured on Walk-v0 in residual mode with a zero action, which
reproduces :class:`~awesomedog_gym.gait.ScriptedGait` bit for bit; the commands and
terrain of an episode depend on the reset seed only, so every policy sees the same ones.

Per episode: ``speed_error`` = mean over steps of ``|v_x - v_cmd|`` (instantaneous
body-frame forward velocity, m/s), ``speed_error_cycle`` = the same with ``v_x``
averaged over one gait period (the env's ``phase_period``, 0.4 s for the scripted trot; centred), ``yaw_rate_error`` = mean
``|ω_z - ω_cmd|`` (rad/s), ``yaw_rate_error_cycle`` = the same with ``ω_z`` averaged over
one gait period (the turning an expert steering by heading gets: the trot's yaw rate swings
within each stride), ``fell``, ``steps``, ``return``.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

Predict = Callable[[np.ndarray], np.ndarray]


def zero_policy(obs: np.ndarray) -> np.ndarray:
    return np.zeros(8, dtype=np.float32)


def sb3_predictor(model: Any) -> Predict:
    def predict(obs: np.ndarray) -> np.ndarray:
        action, _ = model.predict(obs, deterministic=True)
        return action

    return predict


def cycle_error(values: np.ndarray, targets: np.ndarray, period: int) -> float:
    """Mean ``|values - targets|`` with ``values`` averaged over ``period`` steps (centred window);
    the plain mean error when the episode is shorter than one period."""
    if len(values) <= period:
        return float(np.mean(np.abs(values - targets)))
    avg = np.convolve(values, np.ones(period) / period, mode="valid")
    start = period // 2
    return float(np.mean(np.abs(avg - targets[start : start + len(avg)])))


def run_walk_episode(env: Any, predict: Predict, seed: int, on_step: Callable | None = None) -> dict[str, Any]:
    """One Walk-v0 episode; returns the tracking metrics of the module docstring."""
    obs, info = env.reset(seed=seed)
    vx, vcmd, ew, yaw_rate, wcmd = [], [], [], [], []
    per_turn = env.unwrapped.yaw_rate_per_turn
    ret = 0.0
    fell = False
    while True:
        obs, r, terminated, truncated, info = env.step(predict(obs))
        ret += r
        vx.append(info["v_x"])
        vcmd.append(info["command"][0])
        ew.append(info["yaw_rate_error"])
        yaw_rate.append(info["yaw_rate"])
        wcmd.append(-info["command"][1] * per_turn)
        if on_step is not None:
            on_step(obs, info)
        if terminated or truncated:
            fell = bool(info["fallen"])
            break
    vx_a, vc_a = np.array(vx), np.array(vcmd)
    period = env.unwrapped.cycle_steps
    return {
        "seed": seed,
        "terrain": info["terrain"],
        "speed_error": float(np.mean(np.abs(vx_a - vc_a))),
        "speed_error_cycle": cycle_error(vx_a, vc_a, period),
        "yaw_rate_error": float(np.mean(ew)),
        "yaw_rate_error_cycle": cycle_error(np.array(yaw_rate), np.array(wcmd), period),
        "fell": fell,
        "steps": len(vx),
        "return": float(ret),
    }


def summarise_walk(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    if not episodes:
        return {"episodes": 0}
    return {
        "episodes": len(episodes),
        "speed_error": float(np.mean([e["speed_error"] for e in episodes])),
        "speed_error_cycle": float(np.mean([e["speed_error_cycle"] for e in episodes])),
        "yaw_rate_error": float(np.mean([e["yaw_rate_error"] for e in episodes])),
        "yaw_rate_error_cycle": float(np.mean([e["yaw_rate_error_cycle"] for e in episodes])),
        "falls": int(sum(e["fell"] for e in episodes)),
        "mean_steps": float(np.mean([e["steps"] for e in episodes])),
        "mean_return": float(np.mean([e["return"] for e in episodes])),
    }


def compare_tracking(
    predict: Predict,
    env_kwargs: dict[str, Any],
    terrains: list[str],
    episodes: int,
    seed: int,
    residual: bool,
    include_scripted: bool = True,
    include_random: bool = False,
    progress: bool = False,
    max_steps: int | None = None,
) -> dict[str, Any]:
    """Tracking metrics of ``predict`` (on Walk-v0 with ``env_kwargs``, ``residual`` mode) and of the
    scripted gait (and optionally a uniform random policy) on the same seeds, per terrain."""
    import gymnasium as gym

    from awesomedog_gym import WALK_ENV_ID  # importing the package registers the envs

    out: dict[str, Any] = {"seeds": list(range(seed, seed + episodes)), "terrains": {}}
    seeds = out["seeds"]
    for terrain in terrains:
        kw = {**env_kwargs, "terrain": terrain}
        entry: dict[str, Any] = {}
        runs = [("policy", residual, predict)]
        if include_scripted:
            runs.append(("scripted", True, zero_policy))
        if include_random:
            rng = np.random.default_rng(seed)
            runs.append(("random", residual, lambda obs: rng.uniform(-1, 1, 8).astype(np.float32)))  # noqa: B023 (called within this iteration)
        for name, mode, fn in runs:
            env = gym.make(
                WALK_ENV_ID, **{**kw, "residual": mode}, **({"max_episode_steps": int(max_steps)} if max_steps else {})
            )
            eps = [run_walk_episode(env, fn, s) for s in seeds]
            env.close()
            entry[name] = {"summary": summarise_walk(eps), "episodes": eps}
            if progress:
                s = entry[name]["summary"]
                print(
                    f"  {terrain:>6} {name:>8}: speed error {s['speed_error']:.4f} m/s (cycle-avg {s['speed_error_cycle']:.4f}), "
                    f"yaw-rate error {s['yaw_rate_error']:.4f} rad/s (cycle-avg {s['yaw_rate_error_cycle']:.4f}), falls {s['falls']}/{s['episodes']}, return {s['mean_return']:.1f}"
                )
        if include_scripted:
            p, b = entry["policy"]["summary"], entry["scripted"]["summary"]
            entry["speed_error_ratio"] = p["speed_error"] / b["speed_error"] if b["speed_error"] > 0 else None
        out["terrains"][terrain] = entry
    if include_scripted:
        pol = [e for t in out["terrains"].values() for e in t["policy"]["episodes"]]
        scr = [e for t in out["terrains"].values() for e in t["scripted"]["episodes"]]
        out["overall"] = {"policy": summarise_walk(pol), "scripted": summarise_walk(scr)}
        b = out["overall"]["scripted"]["speed_error"]
        out["overall"]["speed_error_ratio"] = out["overall"]["policy"]["speed_error"] / b if b > 0 else None
    return out
