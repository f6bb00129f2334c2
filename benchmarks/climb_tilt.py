"""Every climb of the expert's laps: how it was approached, how far the trunk tilted, and whether it fell.

Runs the expert on courses of a suite (one lap each, start jitter 0.1 m / 10 deg, episode seed =
course index, as ``benchmarks/failure_census.py`` and ``awesomedog evaluate --suite``), traces each
lap (``benchmarks/lap_trace.py``, every 0.04 s) and cuts it into climbs: the stretches in a climbing
state (4 UPSTAIR, 5 DOWN_STAIR, 6 SLOPE). For each climb over a block (a step or a stair tier; humps
are ramps and get no block) it records:

- ``approach_deg``: the dog's direction of motion over the 0.4 s before its trunk is first over the
  block, against the block's nearest face normal (0 = square on, 45 = the worst), degrees;
- ``yaw_off_deg``: the trunk's yaw at that moment against the same normals, degrees;
- ``entry_speed``: m/s over the 0.2 s before the climb's state began;
- ``max_roll`` / ``max_pitch``: the largest |roll| and |pitch| during the climb, degrees;
- ``max_turn``: the largest |turn| command during it (the climb steering caps it at
  ``control.climb_steering.max_turn``, 2 by default);
- ``fell``: the lap fell during the climb or within 1.5 s of its end (the lap's last climb).

Prints tables by the block's height, approach angle, entry speed and largest turn: climbs, falls, and the median and 90th
percentile of the largest tilt of the climbs that did not fall (the margin a faster or differently
steered climb has). Tuning material: run it on ``train-*`` courses only.

    python benchmarks/climb_tilt.py --suite train-hard --courses 80-199 --workers 2 [--expert-config JSON] \\
        [--json climbs.json]
    python benchmarks/climb_tilt.py --tables climbs.json   # the tables of a JSON written before
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict
from multiprocessing import Pool
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from awesomedog_gym.experts.state_machine import State

#: The FSM states that climb.
CLIMB_STATES = (State.UPSTAIR, State.DOWN_STAIR, State.SLOPE)
#: s between trace rows (simulated): two control steps.
TRACE_EVERY = 0.04
#: Trace rows (of TRACE_EVERY) over which the approach direction and the entry speed are measured.
APPROACH_ROWS, ENTRY_ROWS = 10, 5
#: s: a fall this soon after a climb's end (the lap's trace ends there) is that climb's.
FALL_AFTER = 1.5


def _block_at(boxes: list[Any], x: float, y: float) -> tuple[Any, float] | None:
    """The highest block under the world point (x, y) and its height (m), or None."""
    best = None
    for b in boxes:
        h = float(b.height_at(np.array([x]), np.array([y]))[0])
        if h > 0 and (best is None or h > best[1]):
            best = (b, h)
    return best


def _off_normal(direction_deg: float, block_yaw: float) -> float:
    """Degrees between a direction and the nearest of a block's four face normals (0-45)."""
    rel = (direction_deg - math.degrees(block_yaw)) % 90.0
    return min(rel, 90.0 - rel)


def climbs_of_lap(rows: list[dict[str, float]], boxes: list[Any], fell: bool) -> list[dict[str, Any]]:
    """The climbs of one traced lap (rows of ``lap_trace.trace_lap``; see the module docstring)."""
    spans, start = [], None
    for i, r in enumerate(rows):
        climbing = r["state"] in CLIMB_STATES
        if climbing and start is None:
            start = i
        if start is not None and (not climbing or i == len(rows) - 1):
            spans.append((start, i))
            start = None
    out = []
    for n, (i0, i1) in enumerate(spans):
        seg = rows[i0 : i1 + 1]
        first, before = rows[i0], rows[max(0, i0 - ENTRY_ROWS)]
        dt = first["t"] - before["t"]
        speed = math.hypot(first["x"] - before["x"], first["y"] - before["y"]) / dt if dt > 0 else 0.0
        block, height, approach, yaw_off = None, None, None, None
        over = [(k, _block_at(boxes, r["x"], r["y"])) for k, r in enumerate(seg)]
        over = [(k, b) for k, b in over if b is not None]
        if over:
            k_top, (top, height) = max(over, key=lambda kb: kb[1][1])
            k_first = over[0][0]
            reach = rows[i0 + k_first]
            back = rows[max(0, i0 + k_first - APPROACH_ROWS)]
            dx, dy = reach["x"] - back["x"], reach["y"] - back["y"]
            heading = math.degrees(math.atan2(dy, dx)) if math.hypot(dx, dy) > 1e-3 else reach["yaw"]
            block, approach, yaw_off = top.name, _off_normal(heading, top.yaw), _off_normal(reach["yaw"], top.yaw)
        last = n == len(spans) - 1
        out.append(
            {
                "state": int(first["state"]),
                "t0": first["t"],
                "t1": seg[-1]["t"],
                "entry_speed": round(speed, 3),
                "block": block,
                "height": None if height is None else round(height, 4),
                "approach_deg": None if approach is None else round(approach, 1),
                "yaw_off_deg": None if yaw_off is None else round(yaw_off, 1),
                "max_roll": max(abs(r["roll"]) for r in seg),
                "max_pitch": max(abs(r["pitch"]) for r in seg),
                "max_turn": max(abs(r["turn"]) for r in seg),
                "fell": bool(fell and last and seg[-1]["t"] >= rows[-1]["t"] - FALL_AFTER),
            }
        )
    return out


def climb_job(args: tuple[str, int, dict[str, Any]]) -> dict[str, Any]:
    """One traced lap of course ``index`` of ``suite`` (seed = index) and its climbs."""
    from awesomedog_gym.suites import CourseSpec
    from awesomedog_gym.train.lap_trace import trace_lap
    from awesomedog_gym.train.suite_eval import report_lap_job

    suite, index, config = args
    track = CourseSpec.from_dict(report_lap_job(suite, index, index).course).track()
    record, rows = trace_lap(suite, index, index, TRACE_EVERY, expert_config=config)
    lap = {k: record.get(k) for k in ("finished", "fell", "cones_hit", "lap_time")}
    return {"suite": suite, "course": index, **lap, "climbs": climbs_of_lap(rows, list(track.boxes), bool(record.get("fell")))}


def _quantile(values: list[float], q: float) -> float:
    return float(np.quantile(values, q)) if values else math.nan


def tables(laps: list[dict[str, Any]]) -> str:
    """The markdown tables of the module docstring, for the block climbs of ``laps``."""
    climbs = [c for lap in laps for c in lap["climbs"] if c["block"] is not None]
    falls = sum(1 for lap in laps if lap["fell"])
    lines = [
        f"{len(laps)} laps: {sum(1 for lap in laps if lap['finished'])} finished, {falls} fell; "
        f"{len(climbs)} climbs over a block, {sum(c['fell'] for c in climbs)} of the falls in one"
    ]
    by = (
        ("height", (0, 0.06, 0.08, 0.09, 0.1, 1.0), "block top over the floor (m; a stair's upper tier: both rises)"),
        ("approach_deg", (0, 5, 10, 15, 20, 46), "approach off square-on (deg)"),
        ("entry_speed", (0, 0.3, 0.4, 0.5, 0.6, 2.0), "speed at the climb's start (m/s)"),
        ("max_turn", (0, 1.0, 1.5, 1.99, 100.0), "largest turn command in the climb"),
    )
    for key, edges, label in by:
        lines += [
            "",
            f"| {label} | climbs | falls | largest roll, median / p90 (not fallen) | largest pitch, median / p90 |",
            "|---|---:|---:|---|---|",
        ]
        groups: dict[int, list[dict[str, Any]]] = defaultdict(list)
        for c in climbs:
            k = int(np.searchsorted(edges, c[key], side="right")) - 1
            groups[min(max(k, 0), len(edges) - 2)].append(c)
        for k in sorted(groups):
            cs = groups[k]
            ok = [c for c in cs if not c["fell"]]
            roll, pitch = [c["max_roll"] for c in ok], [c["max_pitch"] for c in ok]
            name = f">= {edges[k]:g}" if k == len(edges) - 2 else f"{edges[k]:g}-{edges[k + 1]:g}"
            lines.append(
                f"| {name} | {len(cs)} | {sum(c['fell'] for c in cs)} | {_quantile(roll, 0.5):.0f} / {_quantile(roll, 0.9):.0f} | "
                f"{_quantile(pitch, 0.5):.0f} / {_quantile(pitch, 0.9):.0f} |"
            )
    return "\n".join(lines)


def main() -> int:
    from awesomedog_gym.json_object import parse_json_object
    from awesomedog_gym.provenance import write_result_json
    from awesomedog_gym.suites import parse_course_selection
    from awesomedog_gym.train.policies import expert_config

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--suite", default="train-hard")
    p.add_argument("--courses", default="20", help="'20-59', '0,3,7' or '20' (the first 20)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--expert-config", default=None, help="ExpertConfig overrides (JSON object)")
    p.add_argument("--json", default=None, help="write the laps and their climbs here")
    p.add_argument("--tables", default=None, metavar="JSON", help="print the tables of a JSON this script wrote, run nothing")
    args = p.parse_args()
    if args.tables:
        path = Path(args.tables)
        if not path.is_file():
            p.error(f"--tables {path}: no such file")
        data = parse_json_object(path.read_text(encoding="utf-8"), f"--tables {path}")
        if not isinstance(data.get("laps"), list):
            p.error(f"--tables {path}: not a climb_tilt.py JSON (no 'laps' list)")
        print(tables(data["laps"]))
        return 0
    if args.workers < 1:
        p.error(f"--workers must be >= 1, got {args.workers}")
    if not args.suite.startswith("train-"):
        p.error(f"--suite {args.suite}: tuning material, train-* suites only")
    try:
        courses = parse_course_selection(args.courses)
        config = parse_json_object(args.expert_config, "--expert-config") if args.expert_config else {}
        expert_config(config)  # a bad field is refused here, in one line, not in every worker
    except ValueError as exc:
        p.error(str(exc))
    jobs = [(args.suite, i, config) for i in courses]
    laps = []
    with Pool(args.workers) as pool:
        for lap in tqdm(pool.imap_unordered(climb_job, jobs), total=len(jobs), desc="laps", file=sys.stderr):
            laps.append(lap)
    laps.sort(key=lambda lap: lap["course"])
    print(tables(laps))
    if args.json:
        payload = {"suite": args.suite, "courses": courses, "expert_config": config, "trace_every": TRACE_EVERY, "laps": laps}
        print(f"wrote {write_result_json(args.json, payload)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
