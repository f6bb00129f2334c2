"""Env throughput on one core: raw physics, our envs with and without depth, and Gymnasium's Ant-v5.

Prints a markdown table. "overhead" is env step time over the raw ``mj_step`` time of the
same sim time (the same controls replayed from the same state on a fresh ``MjData`` of the
same model), so 1.00x means free. The machine may be shared: times are the CPU time of the
(pinned) thread, not wall time, so time spent waiting for the core while another process runs
is not counted; every env is timed in short rounds that take turns (Parkour-v0, Ant-v5, ...),
each round followed by its raw replay, and the table gives medians over rounds; the ratios
(ours / Ant-v5, overhead) are medians of the per-round ratios, so a burst of load (which still
costs cache misses) hits both sides of a ratio alike.

    python benchmarks/env_throughput.py [--steps 300] [--rounds 9] [--depth]

:func:`measure` returns the rows of issue 24's item 2 for ``benchmarks/bench_table.py``.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import date
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

import awesomedog_gym  # noqa: F401

#: Issue 24, item 2: Parkour-v0 with depth off at least as fast as Ant-v5, at most 1.3x raw physics.
TARGET_VS_ANT = 1.0
TARGET_OVERHEAD = 1.3
#: The clock of every timing: this thread's CPU seconds (see the module docstring).
CLOCK = time.thread_time


def pin_one_core() -> set[int] | None:
    """Run this process on its first usable core (so the env and its anchors share one core); the
    cores it could use before (None where affinity is not supported), for :func:`unpin`."""
    if not hasattr(os, "sched_setaffinity"):
        return None
    before = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {sorted(before)[0]})
    return before


def unpin(cores: set[int] | None) -> None:
    """Undo :func:`pin_one_core`."""
    if cores is not None:
        os.sched_setaffinity(0, cores)


@dataclass
class EnvTimer:
    """One env timed in rounds: each round ``steps`` env steps from where the last ended (reset
    with seed 0 when an episode ends), then the same controls replayed on the bare model."""

    env_id: str
    action: Callable[[int], Any]
    kwargs: dict[str, Any] = field(default_factory=dict)
    env_s: list[float] = field(default_factory=list)  # CPU seconds per round (CLOCK)
    raw_s: list[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.env = gym.make(self.env_id, **self.kwargs)
        self.env.reset(seed=0)
        self.u = self.env.unwrapped

    def round(self, steps: int) -> None:
        u = self.u
        qpos0, qvel0, act0 = u.data.qpos.copy(), u.data.qvel.copy(), u.data.act.copy()
        actions = [self.action(i) for i in range(steps)]
        ctrls = np.empty((steps, u.model.nu))
        t0 = CLOCK()
        for i in range(steps):
            _, _, terminated, truncated, _ = self.env.step(actions[i])
            ctrls[i] = u.data.ctrl
            if terminated or truncated:
                self.env.reset(seed=0)
        self.env_s.append(CLOCK() - t0)
        data = mujoco.MjData(u.model)
        data.qpos[:], data.qvel[:], data.act[:] = qpos0, qvel0, act0
        mujoco.mj_forward(u.model, data)
        frame_skip = u.frame_skip
        t0 = CLOCK()
        for i in range(steps):
            data.ctrl[:] = ctrls[i]
            mujoco.mj_step(u.model, data, nstep=frame_skip)
        self.raw_s.append(CLOCK() - t0)

    def steps_per_s(self, steps: int) -> list[float]:
        return [steps / s for s in self.env_s]

    def overheads(self) -> list[float]:
        return [e / r for e, r in zip(self.env_s, self.raw_s)]

    def close(self) -> None:
        self.env.close()


def run_rounds(timers: list[EnvTimer], steps: int, rounds: int) -> None:
    """Time ``rounds`` rounds of every timer, taking turns round by round (one warm-up round first)."""
    for t in timers:
        t.round(min(steps, 50))
        t.env_s.clear()
        t.raw_s.clear()
    for _ in range(rounds):
        for t in timers:
            t.round(steps)


def _walk(i: int) -> np.ndarray:
    return np.array([1.0, 0.0, 1.0], dtype=np.float32)


def measure(steps: int = 300, rounds: int = 9) -> list[dict[str, Any]]:
    """Issue 24, item 2, on one core: Parkour-v0 (depth off) steps/s against Ant-v5's and its step
    time over raw physics, with Ant-v5's own overhead for reference (rows for bench_table.py)."""
    cores = pin_one_core()
    rng = np.random.default_rng(0)
    ours = EnvTimer("AwesomeDog/Parkour-v0", _walk, {"depth": False})
    ant = EnvTimer("Ant-v5", lambda i: rng.uniform(-1, 1, 8))
    try:
        run_rounds([ours, ant], steps, rounds)
    finally:
        ours.close()
        ant.close()
        unpin(cores)
    ours_sps, ant_sps = ours.steps_per_s(steps), ant.steps_per_s(steps)
    vs_ant = statistics.median([a / b for a, b in zip(ours_sps, ant_sps)])
    overhead = statistics.median(ours.overheads())
    ant_overhead = statistics.median(ant.overheads())
    note = f"one core, CPU time, {rounds} rounds of {steps} steps taking turns; medians"
    return [
        {
            "item": "2",
            "figure": "Parkour-v0 (depth off) steps/s",
            "value": statistics.median(ours_sps),
            "unit": "steps/s",
            "anchor": "Gymnasium Ant-v5 steps/s",
            "anchor_value": statistics.median(ant_sps),
            "ratio": vs_ant,
            "target": f">= {TARGET_VS_ANT:.1f}x",
            "meets": vs_ant >= TARGET_VS_ANT,
            "note": note,
        },
        {
            "item": "2",
            "figure": "Parkour-v0 (depth off) step time over raw physics",
            "value": overhead,
            "unit": "x",
            "anchor": "raw mj_step, same controls",
            "anchor_value": 1.0,
            "ratio": overhead,
            "target": f"<= {TARGET_OVERHEAD:.1f}x",
            "meets": overhead <= TARGET_OVERHEAD,
            "note": f"Ant-v5's own: {ant_overhead:.2f}x",
        },
    ]


def time_raw(steps: int) -> float:
    """Raw mj_step calls per second of our model (a standing dog on the course)."""
    env = gym.make("AwesomeDog/ParkourJoint-v0", depth=False)
    env.reset(seed=0)
    m, d = env.unwrapped.model, env.unwrapped.data
    t0 = CLOCK()
    mujoco.mj_step(m, d, nstep=steps * 10)
    return steps * 10 / (CLOCK() - t0)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=300, help="env steps per round (default 300)")
    p.add_argument("--rounds", type=int, default=9, help="rounds per env, taking turns (default 9)")
    p.add_argument("--depth", action="store_true", help="also time Parkour-v0 with depth images (slow)")
    args = p.parse_args()
    pin_one_core()
    n, rounds = args.steps, args.rounds
    still = lambda i: np.zeros(8, dtype=np.float32)  # noqa: E731
    rng = np.random.default_rng(0)
    cases = [
        ("Parkour-v0, depth off", EnvTimer("AwesomeDog/Parkour-v0", _walk, {"depth": False})),
        ("ParkourJoint-v0, depth off", EnvTimer("AwesomeDog/ParkourJoint-v0", still, {"depth": False})),
        ("Walk-v0", EnvTimer("AwesomeDog/Walk-v0", still)),
        ("Gymnasium Ant-v5", EnvTimer("Ant-v5", lambda i: rng.uniform(-1, 1, 8))),
    ]
    run_rounds([t for _, t in cases], n, rounds)
    depth_cases = []
    if args.depth:
        depth_cases = [
            ("Parkour-v0, depth 80x60 every step", EnvTimer("AwesomeDog/Parkour-v0", _walk, {"depth": (80, 60)})),
            (
                "Parkour-v0, depth 320x240 every 5th step (10 Hz)",
                EnvTimer("AwesomeDog/Parkour-v0", _walk, {"depth": True, "depth_every": 5}),
            ),
            ("Parkour-v0, depth 320x240 every step", EnvTimer("AwesomeDog/Parkour-v0", _walk, {"depth": True})),
        ]
        run_rounds([t for _, t in depth_cases], max(20, n // 10), 3)
    raw = time_raw(n)
    ant = cases[-1][1]
    print(
        f"Env throughput, one core (CPU time), {date.today()}, {platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}, MuJoCo {mujoco.__version__}, {rounds} rounds of {n} steps, "
        f"load average {os.getloadavg()[0]:.1f}\n"
    )
    print("| what | steps/s | overhead vs raw physics | sim s per CPU s |")
    print("|---|---:|---:|---:|")
    print(f"| raw mj_step (our model, 0.002 s) | {raw:,.0f} | - | {raw * 0.002:,.0f} |")
    for label, t in cases + depth_cases:
        steps = n if t in [c for _, c in cases] else max(20, n // 10)
        sps = statistics.median(t.steps_per_s(steps))
        dt = t.u.dt
        print(f"| {label} | {sps:,.0f} | {statistics.median(t.overheads()):.2f}x | {sps * dt:,.0f} |")
        t.close()
    ours = cases[0][1]
    vs_ant = statistics.median([a / b for a, b in zip(ours.steps_per_s(n), ant.steps_per_s(n))])
    print(
        f"\nParkour-v0 (depth off) / Ant-v5 steps/s: {vs_ant:.2f} (median of per-round ratios); "
        f"overhead ours {statistics.median(ours.overheads()):.2f}x vs Ant-v5 {statistics.median(ant.overheads()):.2f}x"
    )


if __name__ == "__main__":
    main()
