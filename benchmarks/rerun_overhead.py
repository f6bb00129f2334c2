"""What recording a lap for Rerun costs: the same expert lap (same seed) with and without ``--rerun``.

::

    python benchmarks/rerun_overhead.py                      # the course, seed 0, 2 laps of each
    python benchmarks/rerun_overhead.py --track suite:test-hard --repeats 3   # test-hard course 0

Laps alternate (plain, recorded, plain, ...) so that a machine whose load drifts hurts both alike.
Per lap: the wall time of the lap alone (``EpisodeResult.wall_time``), the process CPU time (all
threads: Rerun encodes and writes on its own), the time to finish the file after the lap, and the
file's size. Prints a Markdown table (docs/rerun.md) and the versions and machine it ran on.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import gymnasium as gym

import awesomedog_gym  # noqa: F401
from awesomedog_gym.experts.expert_policy import ExpertPolicy
from awesomedog_gym.experts.rerun_log import LapRecording
from awesomedog_gym.metrics import run_episode


def one_lap(track: str, seed: int, path: Path | None, max_steps: int | None) -> dict[str, float]:
    limit = {"max_episode_steps": max_steps} if max_steps else {}
    env = gym.make("AwesomeDog/Parkour-v0", track=track, **ExpertPolicy.env_kwargs(), **limit)
    expert = ExpertPolicy.for_env(env)
    recording = LapRecording(path) if path is not None else None
    cpu = time.process_time()
    on_step = recording.observe(env, expert) if recording is not None else None
    result = run_episode(env, expert, seed=seed, on_step=on_step)
    cpu_lap = time.process_time() - cpu
    t = time.perf_counter()
    if recording is not None:
        recording.close()
    env.close()
    return {
        "wall": result.wall_time,
        "cpu": cpu_lap,
        "close": time.perf_counter() - t,
        "sim": result.sim_time,
        "steps": result.steps,
        "progress": result.progress,
        "mb": path.stat().st_size / 1e6 if path is not None else 0.0,
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--track", default="course")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--repeats", type=int, default=2)
    p.add_argument("--max-steps", type=int, default=None)
    args = p.parse_args()
    rows: dict[str, list[dict[str, float]]] = {"without": [], "with --rerun": []}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeats):
            rows["without"].append(one_lap(args.track, args.seed, None, args.max_steps))
            rows["with --rerun"].append(one_lap(args.track, args.seed, Path(tmp) / f"lap{k}.rrd", args.max_steps))
    base = statistics.median(r["wall"] for r in rows["without"])
    first = rows["without"][0]
    print(
        f"{args.track}, seed {args.seed}: {first['steps']} control steps, {first['sim']:.2f} s of sim time, "
        f"progress {first['progress']:.2f} m; median of {args.repeats} laps each"
    )
    print()
    print("| lap | wall [s] | CPU [s] | finishing the file [s] | file [MB] | wall vs without |")
    print("|---|---|---|---|---|---|")
    for name, laps in rows.items():
        med = {key: statistics.median(r[key] for r in laps) for key in ("wall", "cpu", "close", "mb")}
        print(
            f"| {name} | {med['wall']:.2f} | {med['cpu']:.2f} | {med['close']:.2f} | {med['mb']:.1f} | {med['wall'] / base:.2f}x |"
        )
    import mujoco
    import rerun

    print()
    print(
        f"rerun-sdk {rerun.__version__}, mujoco {mujoco.__version__}, {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}, {time.strftime('%Y-%m-%d')}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
