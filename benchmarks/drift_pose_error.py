"""The pose the expert's map is built at, under odometry drift, with and without registration.

::

    python benchmarks/drift_pose_error.py                          # train-medium courses 0-2, drift 0.03 m/m in x-y and z
    python benchmarks/drift_pose_error.py --courses 0-5 --odometry-z-noise 0 --json out.json

Each course of the suite is driven once per registration method (``cones``: the floor fit and
the cones as landmarks, :mod:`awesomedog_gym.experts.registration`; ``none``: the odometry's pose
as it is) from the same seed, so both laps see the same drift until their paths part. At every
inserted depth frame the pose the frame went into the map at (``Perception.last_pose``) is
compared with the true pose (``info["true_pose"]``): x-y and z error (m) and yaw error (deg),
final and max over the lap, beside the odometry's own. Also the lap's outcome and the
registration's cost per frame (ms, wall). Tune only on train-* suites. Prints a Markdown table;
``--json`` writes it with provenance.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import awesomedog_gym  # noqa: F401
from awesomedog_gym.experts.expert_policy import ExpertConfig, ExpertPolicy
from awesomedog_gym.provenance import write_result_json

METHODS = ("cones", "none")


def parse_courses(text: str) -> list[int]:
    """``"0-2,5"`` -> [0, 1, 2, 5]."""
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out.extend(range(int(lo), int(hi or lo) + 1))
    return out


def yaw_error(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def one_lap(
    suite: str, index: int, method: str, noise: float, z_noise: float, seed: int, overrides: dict[str, Any]
) -> dict[str, Any]:
    config = ExpertConfig.from_dict({"perception": {"registration": {**overrides, "method": method}}})
    env = gym.make(
        "AwesomeDog/Parkour-v0",
        track=f"suite:{suite}",
        odometry_noise=noise,
        odometry_z_noise=z_noise,
        **ExpertPolicy.env_kwargs(config),
    )
    expert = ExpertPolicy.for_env(env, config=config)
    obs, info = env.reset(seed=seed, options={"course_index": index})
    expert.reset()  # follows the env's course: the perception (and its registration) of this one
    registration = expert.perception.registration
    spent = [0.0]
    register = registration.register

    def timed(*args: Any) -> Any:
        t = time.perf_counter()
        out = register(*args)
        spent[0] += time.perf_counter() - t
        return out

    registration.register = timed  # type: ignore[method-assign]
    errors, odometry = [], []
    frames = 0
    terminated = truncated = False
    while not (terminated or truncated):
        action, _ = expert.predict(obs)
        if expert.perception.frames_inserted > frames:  # this step's frame went into the map
            frames = expert.perception.frames_inserted
            true, mapped, odom = info["true_pose"], expert.perception.last_pose, obs["pose"]
            errors.append((math.hypot(*(mapped[:2] - true[:2])), abs(mapped[2] - true[2]), yaw_error(mapped[3], true[3])))
            odometry.append((math.hypot(*(odom[:2] - true[:2])), abs(odom[2] - true[2])))
        obs, _, terminated, truncated, info = env.step(action)
    env.close()
    e, o = np.array(errors), np.array(odometry)
    return {
        "course": index,
        "method": method,
        "finished": bool(info["finished"]),
        "clean": bool(info["finished"] and info["cones_hit"] == 0),
        "cones_hit": int(info["cones_hit"]),
        "fell": bool(info["fallen"]),
        "lap_time": float(info["lap_time"]),
        "xy_final": float(e[-1, 0]),
        "xy_max": float(e[:, 0].max()),
        "z_final": float(e[-1, 1]),
        "z_max": float(e[:, 1].max()),
        "yaw_max_deg": math.degrees(float(e[:, 2].max())),
        "odom_xy_final": float(o[-1, 0]),
        "odom_xy_max": float(o[:, 0].max()),
        "odom_z_max": float(o[:, 1].max()),
        "frames": frames,
        "ms_per_frame": 1000 * spent[0] / max(frames, 1) if method != "none" else 0.0,
    }


def table(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| course | registration | finished / clean / fell | lap s | map x-y err final / max m | map z err final / max m "
        "| map yaw err max deg | odometry x-y final / max m | odometry z max m | ms / frame |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['course']} | {r['method']} | {'yes' if r['finished'] else 'no'} / {'yes' if r['clean'] else 'no'} / "
            f"{'yes' if r['fell'] else 'no'} | {r['lap_time']:.1f} | {r['xy_final']:.3f} / {r['xy_max']:.3f} | "
            f"{r['z_final']:.3f} / {r['z_max']:.3f} | {r['yaw_max_deg']:.2f} | {r['odom_xy_final']:.3f} / "
            f"{r['odom_xy_max']:.3f} | {r['odom_z_max']:.3f} | {r['ms_per_frame']:.1f} |"
        )
    for method in METHODS:
        mine = [r for r in rows if r["method"] == method]
        if mine:
            lines.append(
                f"| all | {method} | {sum(r['finished'] for r in mine)}/{len(mine)} finished, "
                f"{sum(r['clean'] for r in mine)} clean, {sum(r['fell'] for r in mine)} fell | | "
                f"mean max {np.mean([r['xy_max'] for r in mine]):.3f} | mean max {np.mean([r['z_max'] for r in mine]):.3f} | "
                f"{max(r['yaw_max_deg'] for r in mine):.2f} | | | |"
            )
    return "\n".join(lines)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--suite", default="train-medium", help="a train-* suite (tune only on those)")
    p.add_argument("--courses", default="0-2", help="course indices, e.g. 0-2,5")
    p.add_argument("--odometry-noise", type=float, default=0.03, help="x-y drift, m per m travelled")
    p.add_argument("--odometry-z-noise", type=float, default=0.03, help="z drift, m per m travelled")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--methods", default=",".join(METHODS), help="registration methods, comma-separated")
    p.add_argument(
        "--registration", default="{}", metavar="JSON", help="RegistrationConfig overrides, e.g. '{\"dead_band_cells\": 0.5}'"
    )
    p.add_argument("--json", default=None, help="write the rows as JSON (with provenance)")
    args = p.parse_args()
    try:
        courses = parse_courses(args.courses)
    except ValueError:
        print(f"--courses: expected indices like 0-2,5, got {args.courses!r}", file=sys.stderr)
        return 2
    try:
        overrides = json.loads(args.registration)
        ExpertConfig.from_dict({"perception": {"registration": overrides}})
    except (ValueError, AttributeError) as exc:
        print(f"--registration: {exc}", file=sys.stderr)
        return 2
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    bad = [m for m in methods if m not in METHODS]
    if bad:
        print(f"--methods: unknown {', '.join(bad)}; known: {', '.join(METHODS)}", file=sys.stderr)
        return 2
    runs = [(i, m) for i in courses for m in methods]
    rows = [
        one_lap(args.suite, i, m, args.odometry_noise, args.odometry_z_noise, args.seed, overrides)
        for i, m in tqdm(runs, desc="laps", file=sys.stderr)
    ]
    print(
        f"suite {args.suite}, odometry drift {args.odometry_noise} m/m (x-y), {args.odometry_z_noise} m/m (z), "
        f"seed {args.seed}, registration overrides {overrides}"
    )
    print(table(rows))
    if args.json:
        write_result_json(
            args.json,
            {
                "meta": {
                    "suite": args.suite,
                    "odometry_noise": args.odometry_noise,
                    "odometry_z_noise": args.odometry_z_noise,
                    "seed": args.seed,
                    "registration": overrides,
                },
                "rows": rows,
            },
            command=sys.argv,
        )
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
