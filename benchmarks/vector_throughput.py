"""Native vector envs against a SyncVectorEnv of the same N, on the machine's cores (issue 24, item 3).

For each env id: ``gym.make_vec(id, num_envs=N)`` (the native vector env: physics on one thread
per usable core, Parkour's gaits batched) and ``gym.make_vec(id, num_envs=N,
vectorization_mode="sync")`` step the same actions in short rounds that take turns; the speed-up
is the median of the per-round ratios of their times (so a burst of load on a shared machine
hits both alike). Prints a markdown table of env steps/s (N envs x vector steps per second), and the CPU time per
env step of each (all threads): the share of the gain that does not need a free core.

    python benchmarks/vector_throughput.py [--num-envs 8,16] [--steps 40] [--rounds 9]

:func:`measure` returns the rows for ``benchmarks/bench_table.py``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from typing import Any

import gymnasium as gym
import numpy as np

import awesomedog_gym  # noqa: F401
from awesomedog_gym.envs.vector import usable_cores

#: Issue 24, item 3: at least 1.7x a SyncVectorEnv of the same N on 2 cores.
TARGET_SPEEDUP = 1.7
#: The env ids and the keywords they are timed with (depth off: depth images are item 1's).
ENVS: dict[str, dict[str, Any]] = {
    "AwesomeDog/Parkour-v0": {"depth": False},
    "AwesomeDog/ParkourJoint-v0": {"depth": False},
    "AwesomeDog/Walk-v0": {},
}


def _actions(venv: gym.vector.VectorEnv, env_id: str, steps: int, seed: int) -> list[np.ndarray]:
    """Walking commands (Parkour-v0: full speed ahead with a slow random turn) or small random joint actions."""
    rng = np.random.default_rng(seed)
    n = venv.num_envs
    if env_id == "AwesomeDog/Parkour-v0":
        return [np.column_stack([np.ones(n), rng.uniform(-1, 1, n), np.ones(n)]).astype(np.float32) for _ in range(steps)]
    return [rng.uniform(-0.3, 0.3, (n, 8)).astype(np.float32) for _ in range(steps)]


def time_pair(env_id: str, num_envs: int, steps: int, rounds: int) -> dict[str, float]:
    """Env steps/s of the native and the sync vector env (medians) and the median per-round speed-up."""
    kw = ENVS[env_id]
    native = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kw)
    sync = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="sync", **kw)
    times: dict[str, list[float]] = {"native": [], "sync": []}
    cpu: dict[str, list[float]] = {"native": [], "sync": []}
    try:
        for venv in (native, sync):
            venv.reset(seed=0)
        for r in range(rounds + 1):  # round 0 warms up
            actions = _actions(native, env_id, steps, r)
            for name, venv in (("native", native), ("sync", sync)):
                t0, c0 = time.perf_counter(), time.process_time()
                for a in actions:
                    venv.step(a)
                if r:
                    times[name].append(time.perf_counter() - t0)
                    cpu[name].append(time.process_time() - c0)
    finally:
        native.close()
        sync.close()
    per_s = {name: statistics.median([steps * num_envs / t for t in ts]) for name, ts in times.items()}
    speedup = statistics.median([s / n for n, s in zip(times["native"], times["sync"])])
    cpu_us = {name: statistics.median(ts) / (steps * num_envs) * 1e6 for name, ts in cpu.items()}
    return {
        "native": per_s["native"],
        "sync": per_s["sync"],
        "speedup": speedup,
        "native_cpu_us": cpu_us["native"],
        "sync_cpu_us": cpu_us["sync"],
    }


def measure(num_envs: tuple[int, ...] = (8, 16), steps: int = 40, rounds: int = 9) -> list[dict[str, Any]]:
    """Issue 24, item 3: one row per env id and N (rows for bench_table.py)."""
    rows = []
    cores = usable_cores()
    for env_id in ENVS:
        for n in num_envs:
            r = time_pair(env_id, n, steps, rounds)
            rows.append(
                {
                    "item": "3",
                    "figure": f"{env_id.split('/')[-1]} native vector env, N={n}, env steps/s",
                    "value": r["native"],
                    "unit": "steps/s",
                    "anchor": f"SyncVectorEnv, N={n}",
                    "anchor_value": r["sync"],
                    "ratio": r["speedup"],
                    "target": f">= {TARGET_SPEEDUP:.1f}x",
                    "meets": r["speedup"] >= TARGET_SPEEDUP,
                    "note": f"{cores} cores, {rounds} rounds of {steps} vector steps taking turns, wall time, medians; "
                    f"CPU per env step {r['native_cpu_us']:.0f} us native, {r['sync_cpu_us']:.0f} us sync",
                }
            )
    return rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--num-envs", default="8,16", help="comma-separated N (default 8,16)")
    p.add_argument("--steps", type=int, default=40, help="vector steps per round (default 40)")
    p.add_argument("--rounds", type=int, default=9, help="rounds (default 9)")
    args = p.parse_args()
    try:
        sizes = tuple(int(v) for v in args.num_envs.split(","))
    except ValueError:
        p.error(f"--num-envs must be comma-separated whole numbers, got {args.num_envs!r}")
    rows = measure(sizes, args.steps, args.rounds)
    print(f"Vector envs on {usable_cores()} cores, load average {os.getloadavg()[0]:.1f}\n")
    print("| env, N | native env steps/s | SyncVectorEnv env steps/s | speed-up | CPU per env step |")
    print("|---|---:|---:|---:|---|")
    for r in rows:
        name = r["figure"].replace(" native vector env", "").replace(", env steps/s", "")
        cpu = r["note"].split("; ")[-1].replace("CPU per env step ", "")
        print(f"| {name} | {r['value']:,.0f} | {r['anchor_value']:,.0f} | {r['ratio']:.2f}x | {cpu} |")


if __name__ == "__main__":
    main()
