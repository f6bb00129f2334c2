"""One expert lap of one course, traced: every ``--every`` s the state, the pose, the tilt, the command
and the scripted gait's internals, as a table (stdout) or a CSV.

For finding why a lap of :mod:`failure_census` fell or hit a cone: the same job (start jitter
0.1 m / 10 deg, episode seed = ``--seed`` + course index), so the trace is that lap's. Columns:
``t`` (s, simulated), ``state`` (the FSM's: 3 FOLLOW_PATH, 4 UPSTAIR, 6 SLOPE, ...), ``x y z``
(m, world frame, the trunk), ``yaw pitch roll`` (deg; pitch positive nose down), ``speed turn amp``
(the command), ``yaw_i speed_i`` (the gait's integrals, rad/s and m/s), ``ground`` (m, under the
trunk), ``cones`` (hit so far). Tuning material: run it on ``train-*`` courses only.

    python benchmarks/lap_trace.py --suite train-medium --course 46 [--from 20 --to 40] [--csv t.csv]
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
from typing import Any

import numpy as np

COLUMNS = ("t", "state", "x", "y", "z", "yaw", "pitch", "roll", "speed", "turn", "amp", "yaw_i", "speed_i", "ground", "cones")


def trace_lap(
    suite: str, index: int, seed: int, every: float, odometry_noise: float = 0.0
) -> tuple[dict[str, Any], list[dict[str, float]]]:
    """The lap's record and its trace rows (see the module docstring)."""
    from awesomedog_gym.gait_sim import euler_of_rotation
    from awesomedog_gym.train.suite_eval import report_lap_job, run_job

    rows: list[dict[str, float]] = []

    def observe(env: Any, policy: Any):
        expert = getattr(policy, "expert", policy)
        inner = env.unwrapped
        next_t = [0.0]

        def on_step(obs: Any, action: Any, info: dict[str, Any]) -> None:
            t = float(inner.data.time)
            if t + 1e-9 < next_t[0]:
                return
            next_t[0] = t + every
            q = inner.data.qpos
            roll, pitch, yaw = (math.degrees(a) for a in euler_of_rotation(inner.reader.rotation(inner.data)))
            cmd = np.asarray(action, dtype=float).ravel()
            gait = getattr(inner, "gait", None)
            rows.append(
                {
                    "t": round(t, 2),
                    "state": int(expert.state),
                    "x": round(float(q[0]), 3),
                    "y": round(float(q[1]), 3),
                    "z": round(float(q[2]), 3),
                    "yaw": round(yaw, 1),
                    "pitch": round(pitch, 1),
                    "roll": round(roll, 1),
                    "speed": round(float(cmd[0]), 2) if len(cmd) > 0 else math.nan,
                    "turn": round(float(cmd[1]), 2) if len(cmd) > 1 else math.nan,
                    "amp": round(float(cmd[2]), 2) if len(cmd) > 2 else math.nan,
                    "yaw_i": round(float(getattr(gait, "yaw_i", math.nan)), 3),
                    "speed_i": round(float(getattr(gait, "speed_i", math.nan)), 3),
                    "ground": round(float(inner.track.ground_height(float(q[0]), float(q[1]))), 3),
                    "cones": int(info.get("cones_hit", 0)),
                }
            )

        return on_step

    job = report_lap_job(suite, index, seed, odometry_noise)
    record = run_job(job, observe)
    return record, rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--suite", default="train-medium")
    p.add_argument("--course", type=int, required=True, help="course index in the suite")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--every", type=float, default=0.1, help="s between rows (simulated)")
    p.add_argument("--from", dest="t_from", type=float, default=0.0, help="first row's time, s")
    p.add_argument("--to", dest="t_to", type=float, default=math.inf, help="last row's time, s")
    p.add_argument("--odometry-noise", type=float, default=0.0)
    p.add_argument("--csv", default=None, help="write all rows here instead of printing the window")
    args = p.parse_args()
    if args.every <= 0:
        p.error(f"--every must be > 0, got {args.every}")
    record, rows = trace_lap(args.suite, args.course, args.seed, args.every, args.odometry_noise)
    outcome = f"finished {record['finished']}, cones {record['cones_hit']}, fell {record['fell']}, {record['sim_time']:.1f} s"
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=COLUMNS)
            writer.writeheader()
            writer.writerows(rows)
        print(f"{args.suite}/{args.course}: {outcome}; {len(rows)} rows -> {args.csv}")
        return
    shown = [r for r in rows if args.t_from <= r["t"] <= args.t_to]
    out = sys.stdout
    out.write(" ".join(f"{c:>7}" for c in COLUMNS) + "\n")
    for r in shown:
        out.write(" ".join(f"{r[c]:>7}" for c in COLUMNS) + "\n")
    print(f"{args.suite}/{args.course}: {outcome}")


if __name__ == "__main__":
    main()
