"""The whole expert stack's lap against real time, on one core, and where a lap's time goes.

One expert lap of the original course (``ExpertPolicy.env_kwargs()``: 120x90 depth at 5 Hz, the
default ``ExpertConfig``), pinned to one core with the depth caster on one thread; the real-time
factor is simulated seconds over the process's CPU seconds (so other jobs on the machine do not
count against it), and ``--profile`` prints the top entries of a cProfile of the lap by cumulative
time, and ``--stages`` a table of the lap's CPU time by stage (each stage's own time, its
sub-stages' taken out: the env's physics, depth cast, gait and the rest of its step; the expert's
registration, mapping, map projections, planning, behaviour, control and the rest of its step).

    python benchmarks/expert_lap.py [--seed 0] [--profile 25] [--stages]

Issue 24, item 5: at least 20x real time (the original stack ran in real time).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import gymnasium as gym

import awesomedog_gym  # noqa: F401  (registers the envs)
from awesomedog_gym.envs.base import DogEnv
from awesomedog_gym.experts import mapper as mapper_module
from awesomedog_gym.experts.behaviour import Behaviour
from awesomedog_gym.experts.control_stage import Control
from awesomedog_gym.experts.expert_policy import ExpertPolicy
from awesomedog_gym.experts.perception import Perception
from awesomedog_gym.experts.planning import Planning
from awesomedog_gym.experts.voxel_map import NumpyVoxelMap
from awesomedog_gym.gait import ScriptedGait
from awesomedog_gym.metrics import run_episode
from awesomedog_gym.physics import DogPhysics
from awesomedog_gym.sensors import DepthCamera

TARGET_REAL_TIME = 20.0  # x: issue 24, item 5


#: The timed stages: (name, owner, attribute). A stage's time excludes the stages called inside it,
#: so the rows add up to the lap (with "episode loop (rest)", the time outside every stage).
STAGES: tuple[tuple[str, Any, str], ...] = (
    ("env: physics (mj_step)", DogPhysics, "step"),
    ("env: depth cast", DepthCamera, "render_batch"),
    ("env: scripted gait", ScriptedGait, "targets"),
    ("env: step (rest)", DogEnv, "step"),
    ("expert: registration", Perception, "_register"),
    ("expert: mapping (cloud, voxels, heights)", Perception, "observe"),
    ("expert: map projections", NumpyVoxelMap, "project"),
    ("expert: map 1 rule (relative)", mapper_module, "relative_obstacle_map"),
    ("expert: planning", Planning, "replan"),
    ("expert: behaviour", Behaviour, "step"),
    ("expert: control", Control, "step"),
    ("expert: predict (rest)", ExpertPolicy, "predict"),
)


class StageClock:
    """CPU seconds spent in each stage (``seconds``), exclusive of the stages running inside it, and
    its calls (``calls``)."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = {}
        self.calls: dict[str, int] = {}
        self._stack: list[list[Any]] = []  # [name, start, time of the stages inside]

    def wrap(self, name: str, function: Callable[..., Any]) -> Callable[..., Any]:
        def timed(*args: Any, **kwargs: Any) -> Any:
            frame = [name, time.process_time(), 0.0]
            self._stack.append(frame)
            try:
                return function(*args, **kwargs)
            finally:
                self._stack.pop()
                spent = time.process_time() - frame[1]
                self.seconds[name] = self.seconds.get(name, 0.0) + spent - frame[2]
                self.calls[name] = self.calls.get(name, 0) + 1
                if self._stack:
                    self._stack[-1][2] += spent

        return timed

    def split(self, cpu_time: float) -> dict[str, float]:
        """CPU seconds by stage, in :data:`STAGES` order, and "episode loop (rest)": the lap's
        ``cpu_time`` outside every stage (the rows add up to it)."""
        named = {name: self.seconds[name] for name, _, _ in STAGES if name in self.seconds}
        named["episode loop (rest)"] = cpu_time - sum(self.seconds.values())
        return named


@contextmanager
def timed_stages(clock: StageClock) -> Iterator[None]:
    """Every :data:`STAGES` entry timed into ``clock`` while the block runs (restored after)."""
    saved = [
        (owner, attr, owner.__dict__[attr] if isinstance(owner, type) else getattr(owner, attr)) for _, owner, attr in STAGES
    ]
    try:
        for name, owner, attr in STAGES:
            setattr(owner, attr, clock.wrap(name, getattr(owner, attr)))
        yield
    finally:
        for owner, attr, original in saved:
            setattr(owner, attr, original)


def lap(seed: int = 0, profile: cProfile.Profile | None = None, clock: StageClock | None = None) -> dict[str, Any]:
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
        if clock is not None:
            with timed_stages(clock):
                result = run_episode(env, expert, seed=seed)
        else:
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
    """Issue 24, item 5: the expert lap's real-time factor on one core, and its CPU seconds by stage
    (``stages``: :data:`STAGES` and the episode loop's rest), a row for bench_table.py."""
    clock = StageClock()
    r = lap(clock=clock)
    stages = clock.split(r["cpu_time"])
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
            "stages": stages,
        }
    ]


def stage_table(clock: StageClock, cpu_time: float, sim_time: float) -> str:
    """Markdown rows: each stage's CPU seconds, share of the lap, calls and ms per call."""
    rows = ["| stage | CPU s | share | calls | ms per call |", "|---|---:|---:|---:|---:|"]
    for name, sec in clock.split(cpu_time).items():
        calls = clock.calls.get(name, 1)
        rows.append(f"| {name} | {sec:.2f} | {sec / cpu_time:.0%} | {calls} | {sec / calls * 1e3:.2f} |")
    rows.append(f"| **lap** ({sim_time:.1f} s simulated) | **{cpu_time:.2f}** | 100% | | |")
    return "\n".join(rows)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--profile", type=int, default=0, help="print this many cProfile entries (by cumulative time)")
    p.add_argument("--stages", action="store_true", help="print the lap's CPU time by stage")
    args = p.parse_args()
    profile = cProfile.Profile() if args.profile else None
    clock = StageClock() if args.stages else None
    r = lap(args.seed, profile, clock)
    print(
        f"expert lap, seed {args.seed}: {r['sim_time']:.1f} s simulated in {r['cpu_time']:.1f} CPU s on one core "
        f"= {r['real_time_factor']:.1f}x real time (target >= {TARGET_REAL_TIME:.0f}x), finished {r['finished']}"
    )
    if clock is not None:
        print(stage_table(clock, r["cpu_time"], r["sim_time"]))
    if profile is not None:
        out = io.StringIO()
        pstats.Stats(profile, stream=out).sort_stats("cumulative").print_stats(args.profile)
        print(out.getvalue())


if __name__ == "__main__":
    main()
