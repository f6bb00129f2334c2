"""Parkour-v0 with its 320x240 depth camera, numpy's OpenBLAS on one thread (the package's
default) against one thread per core (OpenBLAS's own default), wall clock on all cores.

Each setting runs in its own process (OpenBLAS reads ``OPENBLAS_NUM_THREADS`` when it loads),
the two alternating ``--pairs`` times; each process steps the env ``--rounds`` rounds of
``--steps`` steps after a warm-up round and reports the median round. Prints a markdown table;
``--json`` also writes it with provenance (awesomedog_gym/blas_threads.py says why).

    python benchmarks/blas_threads.py [--steps 25] [--rounds 4] [--pairs 3] [--json PATH]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from awesomedog_gym.provenance import write_result_json

ROOT = Path(__file__).resolve().parents[1]

_CHILD = """
import json, statistics, sys, time
import numpy as np, gymnasium as gym, awesomedog_gym
from threadpoolctl import threadpool_info
steps, rounds = int(sys.argv[1]), int(sys.argv[2])
env = gym.make("AwesomeDog/Parkour-v0")
env.reset(seed=0)
action = np.array([1.0, 0.1, 1.0], dtype=np.float32)
rates = []
for r in range(rounds + 1):
    t = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    if r:
        rates.append(steps / (time.perf_counter() - t))
blas = [i["num_threads"] for i in threadpool_info() if i["internal_api"] == "openblas" and "numpy" in i["filepath"]]
print(json.dumps({"steps_per_s": statistics.median(rates), "openblas_threads": blas}))
"""


def run_setting(threads: str | None, steps: int, rounds: int) -> dict:
    """One process's median steps/s; ``threads`` None: the package's default (unset variable)."""
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if threads is not None:
        env["OPENBLAS_NUM_THREADS"] = threads
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(steps), str(rounds)], env=env, capture_output=True, text=True, check=True, cwd=ROOT
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=25, help="env steps per round (default 25)")
    ap.add_argument("--rounds", type=int, default=4, help="timed rounds per process (default 4)")
    ap.add_argument("--pairs", type=int, default=3, help="processes per setting, alternating (default 3)")
    ap.add_argument("--json", help="also write the table and its provenance to this JSON file")
    args = ap.parse_args()
    if min(args.steps, args.rounds, args.pairs) < 1:
        ap.error("--steps, --rounds and --pairs must be >= 1")
    cores = str(os.cpu_count() or 1)
    settings = {"package default (one OpenBLAS thread)": None, f"OPENBLAS_NUM_THREADS={cores} (one per core)": cores}
    results: dict[str, list[float]] = {k: [] for k in settings}
    threads_seen: dict[str, list[int]] = {}
    load_before = os.getloadavg()[0]
    for _ in range(args.pairs):
        for name, threads in settings.items():
            r = run_setting(threads, args.steps, args.rounds)
            results[name].append(r["steps_per_s"])
            threads_seen[name] = r["openblas_threads"]
    base = statistics.median(results[f"OPENBLAS_NUM_THREADS={cores} (one per core)"])
    rows = [
        {
            "setting": name,
            "openblas_threads": threads_seen[name],
            "steps_per_s": statistics.median(v),
            "all": v,
            "ratio": statistics.median(v) / base,
        }
        for name, v in results.items()
    ]
    print(
        f"Parkour-v0, 320x240 depth every step, {cores} CPUs, load average {load_before:.1f} before / "
        f"{os.getloadavg()[0]:.1f} after; wall clock, median of {args.pairs} processes x {args.rounds} rounds "
        f"of {args.steps} steps\n"
    )
    print("| setting | numpy's OpenBLAS threads | steps/s | x one per core |")
    print("|---|---|---:|---:|")
    for r in rows:
        print(f"| {r['setting']} | {r['openblas_threads']} | {r['steps_per_s']:.1f} | {r['ratio']:.2f}x |")
    if args.json:
        write_result_json(args.json, {"steps": args.steps, "rounds": args.rounds, "pairs": args.pairs, "rows": rows})


if __name__ == "__main__":
    main()
