"""The whole expert stack's lap against real time, on one core, and where a lap's time goes.

One expert lap of the original course (``ExpertPolicy.env_kwargs()``: 120x90 depth at 5 Hz, the
default ``ExpertConfig``), pinned to one core with the depth caster on one thread; the real-time
factor is simulated seconds over the process's CPU seconds (so other jobs on the machine do not
count against it), and ``--profile`` prints the top entries of a cProfile of the lap by cumulative
time (the stages: perception, planning, behaviour, control, and the env's physics and depth).

    python benchmarks/expert_lap.py [--seed 0] [--profile 25]

Issue 24, item 5: at least 20x real time (the original stack ran in real time).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import time
from typing import Any

import gymnasium as gym

import awesomedog_gym  # noqa: F401  (registers the envs)
from awesomedog_gym.experts.expert_policy import ExpertPolicy
from awesomedog_gym.metrics import run_episode

TARGET_REAL_TIME = 20.0  # x: issue 24, item 5


def lap(seed: int = 0, profile: cProfile.Profile | None = None) -> dict[str, Any]:
    """One expert lap on one core (the first this process may use): sim seconds, CPU seconds,
    real-time factor, the lap's result."""
    cores = os.sched_getaffinity(0) if hasattr(os, "sched_setaffinity") else None
    if cores is not None:
        os.sched_setaffinity(0, {min(cores)})
    env = gym.make("AwesomeDog/Parkour-v0", **ExpertPolicy.env_kwargs())  # pinned first: the caster takes one thread
    expert = ExpertPolicy.for_env(env)
    try:
        start = time.process_time()
        if profile is not None:
            profile.enable()
        result = run_episode(env, expert, seed=seed)
        if profile is not None:
            profile.disable()
        cpu = time.process_time() - start
    finally:
        env.close()
        if cores is not None:
            os.sched_setaffinity(0, cores)
    return {"sim_time": result.sim_time, "cpu_time": cpu, "real_time_factor": result.sim_time / cpu, "finished": result.finished}


def measure(quick: bool = False) -> list[dict[str, Any]]:
    """Issue 24, item 5: the expert lap's real-time factor on one core (a row for bench_table.py)."""
    r = lap()
    return [
        {
            "item": "5",
            "figure": "expert lap, whole stack, sim s per CPU s",
            "value": r["real_time_factor"],
            "unit": "x",
            "anchor": "real time",
            "anchor_value": 1.0,
            "ratio": r["real_time_factor"],
            "target": f">= {TARGET_REAL_TIME:.0f}x",
            "meets": r["real_time_factor"] >= TARGET_REAL_TIME,
            "note": f"original course, seed 0, one core, {r['sim_time']:.1f} s simulated in {r['cpu_time']:.1f} CPU s",
        }
    ]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--profile", type=int, default=0, help="print this many cProfile entries (by cumulative time)")
    args = p.parse_args()
    profile = cProfile.Profile() if args.profile else None
    r = lap(args.seed, profile)
    print(
        f"expert lap, seed {args.seed}: {r['sim_time']:.1f} s simulated in {r['cpu_time']:.1f} CPU s on one core "
        f"= {r['real_time_factor']:.1f}x real time (target >= {TARGET_REAL_TIME:.0f}x), finished {r['finished']}"
    )
    if profile is not None:
        out = io.StringIO()
        pstats.Stats(profile, stream=out).sort_stats("cumulative").print_stats(args.profile)
        print(out.getvalue())


if __name__ == "__main__":
    main()
