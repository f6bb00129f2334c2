"""Env throughput on one core: raw physics, our envs with and without depth, and Gymnasium's Ant-v5.

Prints a markdown table. "overhead" is env step time over the raw ``mj_step`` time of the
same sim time (the same controls replayed on the bare model), so 1.00x means free.

    python benchmarks/env_throughput.py [--steps 3000]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from datetime import date

import gymnasium as gym
import mujoco
import numpy as np

import awesomedog_gym  # noqa: F401


def _pin_one_core() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})


def time_env(env_id: str, steps: int, action_fn, **kwargs) -> tuple[float, float]:
    """(env steps/s, overhead vs raw physics) for ``steps`` steps from reset(seed=0)."""
    env = gym.make(env_id, **kwargs)
    u = env.unwrapped
    env.reset(seed=0)
    qpos0, qvel0 = u.data.qpos.copy(), u.data.qvel.copy()
    ctrls = np.empty((steps, u.model.nu))
    actions = [action_fn(i, env) for i in range(steps)]
    t0 = time.perf_counter()
    for i in range(steps):
        _, _, terminated, truncated, _ = env.step(actions[i])
        ctrls[i] = u.data.ctrl
        if terminated or truncated:
            env.reset(seed=0)
    env_time = time.perf_counter() - t0
    # Raw physics of the same controls from the same state.
    data = mujoco.MjData(u.model)
    data.qpos[:], data.qvel[:] = qpos0, qvel0
    mujoco.mj_forward(u.model, data)
    frame_skip = u.frame_skip
    t0 = time.perf_counter()
    for i in range(steps):
        data.ctrl[:] = ctrls[i]
        mujoco.mj_step(u.model, data, nstep=frame_skip)
    raw_time = time.perf_counter() - t0
    return steps / env_time, env_time / raw_time


def time_raw(steps: int) -> float:
    """Raw mj_step calls per second of our model (a standing dog on the course)."""
    env = gym.make("AwesomeDog/ParkourJoint-v0", depth=False)
    env.reset(seed=0)
    m, d = env.unwrapped.model, env.unwrapped.data
    t0 = time.perf_counter()
    mujoco.mj_step(m, d, nstep=steps * 10)
    return steps * 10 / (time.perf_counter() - t0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--steps", type=int, default=3000)
    args = p.parse_args()
    _pin_one_core()
    n = args.steps
    walk = lambda i, env: np.array([1.0, 0.0, 1.0], dtype=np.float32)  # noqa: E731
    still = lambda i, env: np.zeros(8, dtype=np.float32)  # noqa: E731
    rows = []
    raw = time_raw(n)
    rows.append(("raw mj_step (our model, 0.002 s)", raw, None, raw * 0.002))
    cases = [
        ("Parkour-v0, depth off", "AwesomeDog/Parkour-v0", walk, {"depth": False}),
        ("ParkourJoint-v0, depth off", "AwesomeDog/ParkourJoint-v0", still, {"depth": False}),
        ("Parkour-v0, depth 80x60 every step", "AwesomeDog/Parkour-v0", walk, {"depth": (80, 60)}),
        ("Parkour-v0, depth 320x240 every 5th step (10 Hz)", "AwesomeDog/Parkour-v0", walk, {"depth": True, "depth_every": 5}),
        ("Parkour-v0, depth 320x240 every step", "AwesomeDog/Parkour-v0", walk, {"depth": True}),
    ]
    for label, env_id, fn, kw in cases:
        steps = n if kw.get("depth") in (False, None) else max(200, n // 10)
        sps, overhead = time_env(env_id, steps, fn, **kw)
        rows.append((label, sps, overhead, sps * 0.02))
    rng = np.random.default_rng(0)
    ant_sps, ant_overhead = time_env("Ant-v5", n, lambda i, env: rng.uniform(-1, 1, 8))
    rows.append(("Gymnasium Ant-v5", ant_sps, ant_overhead, ant_sps * 0.05))

    ours = rows[1][1]
    print(
        f"Env throughput, one core, {date.today()}, {platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}, MuJoCo {mujoco.__version__}, {n} steps\n"
    )
    print("| what | steps/s | overhead vs raw physics | sim s per wall s |")
    print("|---|---:|---:|---:|")
    for label, sps, overhead, rtf in rows:
        o = "-" if overhead is None else f"{overhead:.2f}x"
        print(f"| {label} | {sps:,.0f} | {o} | {rtf:,.0f} |")
    print(
        f"\nParkour-v0 (depth off) / Ant-v5 steps/s: {ours / ant_sps:.2f}; overhead ours {rows[1][2]:.2f}x vs Ant-v5 {ant_overhead:.2f}x"
    )


if __name__ == "__main__":
    main()
