"""Scale of the suite evaluation: the same K courses with ``--workers 1`` and ``--workers 2`` (issue 20's
target: 2 workers take at most 0.6x the time of 1), and a check that both give the same records.

    .venv/bin/python benchmarks/suite_scale.py                       # 100 courses of test-medium, the expert
    .venv/bin/python benchmarks/suite_scale.py --courses 6 --json docs/results/suite_scale.json

Each run is the command a user types (``awesomedog evaluate --suite ... --workers N --json ...``) in a
fresh process, timed from start to exit (worker start-up included). The table: workers, wall time,
episodes per minute, time against the first row; then whether the records agree (wall-clock fields
apart). Run it on an otherwise idle machine: other jobs on the cores change the ratio.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def timed_run(workers: int, args: argparse.Namespace, out: Path) -> float:
    """Wall seconds of one ``awesomedog evaluate --suite`` with ``workers`` processes."""
    cmd = [
        sys.executable,
        "-m",
        "awesomedog_gym.cli",
        "evaluate",
        "--suite",
        args.suite,
        "--courses",
        str(args.courses),
        "--policy",
        args.policy,
        "--seed",
        str(args.seed),
        "--workers",
        str(workers),
        "--quiet",
        "--json",
        str(out),
    ]
    if args.max_steps:
        cmd += ["--max-steps", str(args.max_steps)]
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t0


def records(path: Path) -> list[dict]:
    from awesomedog_gym.train.suite_results import without_wall_clock

    return without_wall_clock(json.loads(path.read_text()))["episodes"]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--suite", default="test-medium")
    p.add_argument("--courses", type=int, default=100, help="K courses of the suite")
    p.add_argument("--policy", default="expert")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-steps", type=int, default=None, help="cap each episode (default: whole laps)")
    p.add_argument("--workers", default="1,2", help="worker counts to time, comma-separated; the first is the reference")
    p.add_argument("--json", default=None, help="also write the table as JSON (with provenance)")
    args = p.parse_args()
    counts = [int(w) for w in args.workers.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        outs = {w: Path(tmp) / f"workers{w}.json" for w in counts}
        for w in counts:
            wall = timed_run(w, args, outs[w])
            rows.append({"workers": w, "wall_s": wall, "episodes_per_min": 60 * args.courses / wall})
            print(f"  workers {w}: {wall:.1f} s", file=sys.stderr)
        same = all(records(outs[w]) == records(outs[counts[0]]) for w in counts[1:])
    ref = rows[0]["wall_s"]
    print(
        f"{args.policy} on {args.courses} courses of {args.suite}" + (f", {args.max_steps} steps each" if args.max_steps else "")
    )
    print(f"{'workers':>7} {'wall[s]':>8} {'episodes/min':>12} {'time ratio':>10}")
    for r in rows:
        r["ratio"] = r["wall_s"] / ref
        print(f"{r['workers']:>7} {r['wall_s']:>8.1f} {r['episodes_per_min']:>12.1f} {r['ratio']:>9.2f}x")
    print(f"records identical across worker counts (wall-clock fields apart): {same}")
    if args.json:
        from awesomedog_gym.provenance import provenance

        out = Path(args.json)
        out.parent.mkdir(parents=True, exist_ok=True)
        payload = {
            "suite": args.suite,
            "courses": args.courses,
            "policy": args.policy,
            "seed": args.seed,
            "max_steps": args.max_steps,
            "rows": rows,
            "records_identical": same,
            "provenance": provenance(),
        }
        out.write_text(json.dumps(payload, indent=2))
        print(f"wrote {out}")
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
