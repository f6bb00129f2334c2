"""What a course change costs at reset: ms per ``reset()`` on the same course, a new course, a cached course.

The env is ``Parkour-v0`` on ``track="suite:train-<level>"`` (a suite cycles in order, so
every reset's course is known): ``num_courses=1`` keeps one course (no switch), ``num_courses=0``
visits a new course at each reset (generate + compile + rebuild: a cache miss), and
``num_courses=3`` cycles three courses that after the first round all sit in the env's LRU
cache (a switch without compile). The original course (``track="course"``, never switched)
is the reference. Then the parts of a miss alone: the generator, ``build_world`` (MjSpec +
compile), the env's cached bundle (``_CourseWorld.build``: compile + lookups), and the
expert's rebuild for a new track (``ExpertPolicy._set_track``). Median over ``--resets``
resets (after one warm-up round), one core.

    python benchmarks/course_switch.py [--resets 30] [--level medium]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from datetime import date
from typing import Callable

import gymnasium as gym
import mujoco

import awesomedog_gym  # noqa: F401
from awesomedog_gym.course_gen import generate_course
from awesomedog_gym.envs.parkour import _CourseWorld
from awesomedog_gym.experts.expert_policy import ExpertPolicy
from awesomedog_gym.suites import get_suite
from awesomedog_gym.world import build_world


def _pin_one_core() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})


def _median_ms(fn: Callable[[int], object], n: int, warmup: int) -> float:
    for i in range(warmup):
        fn(i)
    times = []
    for i in range(warmup, warmup + n):
        t0 = time.perf_counter()
        fn(i)
        times.append(time.perf_counter() - t0)
    return 1000 * statistics.median(times)


def reset_ms(n: int, warmup: int, **kwargs) -> tuple[float, int, int]:
    """(median ms per reset, cache hits, cache misses over the timed resets) of Parkour-v0 with ``kwargs``."""
    env = gym.make("AwesomeDog/Parkour-v0", **kwargs)
    u = env.unwrapped
    for _ in range(warmup):
        env.reset(seed=0)
    hits, misses = u._course_cache.hits, u._course_cache.misses
    ms = _median_ms(lambda i: env.reset(seed=i), n, 0)
    env.close()
    return ms, u._course_cache.hits - hits, u._course_cache.misses - misses


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--resets", type=int, default=30)
    p.add_argument("--level", default="medium", choices=("easy", "medium", "hard"))
    args = p.parse_args()
    _pin_one_core()
    n, suite = args.resets, f"suite:train-{args.level}"
    rows: list[tuple[str, str, float, str]] = []
    for depth, depth_label in ((True, "depth 320x240"), ((120, 90), "depth 120x90 (the expert's)"), (False, "depth off")):
        cases = [
            ("original course (track='course')", {"track": "course"}, 1),
            ("same course (num_courses=1)", {"track": suite, "num_courses": 1}, 1),
            ("new course (num_courses=0: a miss each reset)", {"track": suite, "num_courses": 0}, 1),
            ("cached course (num_courses=3, cycled)", {"track": suite, "num_courses": 3}, 3),
        ]
        for label, kw, warmup in cases:
            ms, hits, misses = reset_ms(n, warmup, depth=depth, **kw)
            rows.append((label, depth_label, ms, f"{hits} hits / {misses} misses"))

    seeds = get_suite(f"train-{args.level}").generator_seeds
    tracks = [generate_course(seeds[i], args.level) for i in range(n + 1)]
    parts = [
        ("generate_course", lambda i: generate_course(seeds[1000 + i], args.level)),
        ("build_world (MjSpec + compile)", lambda i: build_world(tracks[i])),
        ("_CourseWorld.build (compile + lookups)", lambda i: _CourseWorld.build(tracks[i], False, 0.002)),
    ]
    env = gym.make("AwesomeDog/Parkour-v0", **ExpertPolicy.env_kwargs())
    expert = ExpertPolicy.for_env(env)
    parts.append(("ExpertPolicy._set_track (mapper, route, FSM)", lambda i: expert._set_track(tracks[i])))
    part_ms = [(label, _median_ms(fn, n, 1)) for label, fn in parts]

    print(
        f"Course switch at reset, Parkour-v0, one core, {date.today()}, {platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}, MuJoCo {mujoco.__version__}, train-{args.level}, median of {n} resets\n"
    )
    print("| reset | depth | ms per reset | course cache |")
    print("|---|---|---:|---|")
    for label, depth_label, ms, cache in rows:
        print(f"| {label} | {depth_label} | {ms:.2f} | {cache} |")
    print("\n| part of a new course | ms |")
    print("|---|---:|")
    for label, ms in part_ms:
        print(f"| {label} | {ms:.2f} |")


if __name__ == "__main__":
    main()
