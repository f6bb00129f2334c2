"""Every obstacle of a census's laps, passed or not: what the expert climbs, by kind and height.

Reads the JSONs of ``benchmarks/failure_census.py`` (one lap per course), rebuilds each lap's course
and goes through its obstacles in route order (the generator's ``ob<i>_*`` blocks and ramps): an
obstacle is *passed* when the lap's progress went beyond its far end, *fell at* when the lap's fall
happened near it (the census names the nearest block), *stopped at* when the lap ended on or before
it without a fall (a time-out), and *not reached* after a failure earlier on the route. Prints a
markdown table by kind (step, stair, hump) and rise (a step's height, a stair's larger tier rise, a
hump's peak), each with passed / tried and, from 10 tried, its Wilson 95% interval (``report.rate``).

    python benchmarks/climb_outcomes.py census_a.json [census_b.json ...] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections import Counter
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from awesomedog_gym.progress import CenterlineProgress
from awesomedog_gym.provenance import write_result_json
from awesomedog_gym.report import rate
from awesomedog_gym.suites import CourseSpec, SuiteError
from awesomedog_gym.track import Track

#: An obstacle's blocks and ramps are named ``ob<i>_<part>`` by the generator (course_gen._blocks).
_TAG = re.compile(r"^(ob\d+)_(\w+)$")
#: Rise bins (m): the generator's hard level spans 0.06-0.10 m steps (course_gen.DIFFICULTIES).
RISE_BINS = (0.0, 0.06, 0.07, 0.08, 0.09, 0.10 + 1e-9, 1.0)
#: Progress past an obstacle's far end (m) that counts it as passed: half the dog's length, so the
#: hind legs are off it too.
PAST_END = 0.25


@dataclass(frozen=True)
class Obstacle:
    """One obstacle of a course: its tag, kind, rise (m) and its extent along the route (m of arc length)."""

    tag: str
    kind: str
    rise: float
    start: float
    end: float


def obstacles(track: Track) -> list[Obstacle]:
    """The course's obstacles in route order (grouped by the generator's ``ob<i>`` tags)."""
    progress = CenterlineProgress(track.centerline)
    parts: dict[str, list[tuple[str, float, list[float]]]] = {}
    for shape in (*track.boxes, *track.ramps):
        m = _TAG.match(shape.name)
        if m is None:
            continue
        height = shape.height if hasattr(shape, "height") else max(shape.height_start, shape.height_end)
        arcs = [progress.project(corner) for corner in shape.corners()]
        parts.setdefault(m.group(1), []).append((m.group(2), float(height), arcs))
    out = []
    for tag, pieces in parts.items():
        names = {name for name, _, _ in pieces}
        heights = {name: h for name, h, _ in pieces}
        arcs = sorted(a for _, _, arc in pieces for a in arc)
        if "stair_lower" in names and "stair_upper" in names:
            lower, upper = heights["stair_lower"], heights["stair_upper"]
            kind, rise = "stair", max(lower, upper - lower)
        elif any(name.startswith("hump") for name in names):
            kind, rise = "hump", max(heights.values())
        else:
            kind, rise = "step", max(heights.values())
        # The two corners farthest along the route span the far edge: their mean is its arc length.
        out.append(Obstacle(tag, kind, rise, arcs[0], (arcs[-1] + arcs[-2]) / 2))
    return sorted(out, key=lambda o: o.start)


def outcomes(lap: dict[str, Any], track: Track) -> list[tuple[Obstacle, str]]:
    """(obstacle, outcome) for each obstacle of one census lap, in route order."""
    fall = lap.get("fall")
    fell_at = None
    if fall:
        m = _TAG.match(str(fall.get("block", {}).get("name", "")))
        fell_at = m.group(1) if m else None
    out, ended = [], False
    for ob in obstacles(track):
        if ended:
            out.append((ob, "not reached"))
        elif ob.tag == fell_at:
            out.append((ob, "fell at"))
            ended = True
        elif lap["finished"] or lap["progress"] > ob.end + PAST_END:
            out.append((ob, "passed"))
        else:
            out.append((ob, "fell at" if lap["fell"] else "stopped at"))
            ended = True
    return out


def rise_bin(rise: float) -> str:
    lo, hi = next((lo, hi) for lo, hi in zip(RISE_BINS, RISE_BINS[1:]) if lo <= rise < hi)
    return f"{lo:.2f}-{hi:.2f}" if hi < 1.0 else f">= {lo:.2f}"


def table(rows: list[dict[str, Any]]) -> str:
    """Markdown: per kind and rise bin, passed / tried (Wilson 95%), falls, stops."""
    counts: dict[tuple[str, str], Counter] = {}
    for r in rows:
        counts.setdefault((r["kind"], rise_bin(r["rise"])), Counter())[r["outcome"]] += 1
    lines = ["| kind | rise (m) | passed / tried | falls | stops | not reached |", "|---|---|---|---:|---:|---:|"]
    for (kind, rise), c in sorted(counts.items()):
        tried = c["passed"] + c["fell at"] + c["stopped at"]
        passed = rate(c["passed"], tried)
        lines.append(f"| {kind} | {rise} | {passed} | {c['fell at']} | {c['stopped at']} | {c['not reached']} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("census", nargs="+", type=Path, help="failure_census.py --json files")
    p.add_argument("--json", default=None, help="also write the per-obstacle rows and the table here")
    args = p.parse_args(argv)
    rows = []
    for path in args.census:
        try:
            data = json.loads(path.read_text())
            suite, laps = data["suite"], data["laps"]
        except (OSError, json.JSONDecodeError, KeyError, TypeError) as exc:
            print(f"climb_outcomes: {path} is not a failure_census.py JSON ({type(exc).__name__}: {exc})", file=sys.stderr)
            return 2
        for lap in laps:
            try:
                track = CourseSpec(suite=suite, index=int(lap["course"])).track()
                lap_outcomes = outcomes(lap, track)
            except (SuiteError, KeyError, TypeError, ValueError) as exc:
                print(f"climb_outcomes: {path}: lap {lap.get('course', '?')!r}: {type(exc).__name__}: {exc}", file=sys.stderr)
                return 2
            for ob, outcome in lap_outcomes:
                rows.append({"census": path.name, "suite": suite, "course": lap["course"], **asdict(ob), "outcome": outcome})
    text = table(rows)
    print(text)
    if args.json:
        write_result_json(args.json, {"census": [str(p) for p in args.census], "rows": rows, "table": text})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
