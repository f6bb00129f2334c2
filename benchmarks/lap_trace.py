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

from awesomedog_gym.train.lap_trace import COLUMNS, trace_lap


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
