"""The lap target, set by set: lap JSONs of several configurations (``awesomedog evaluate --json``,
one file per 10-seed set) matched by their first seed, one row per set and a row over all laps.

    .venv/bin/python benchmarks/lap_sets.py \\
        --column "scripted default" docs/experiments/expert-lap/expert_jitter.json docs/experiments/expert-lap/lap_seeds*_scr_def_*.json \\
        --column "AB seed 2, brake" docs/experiments/lap-target/lap_seeds*_ABs2fb_fastnarrow35_brake.json

The first ``--column`` is the reference. Each cell: mean lap time over the finished laps (s) /
falls / cones hit; the other columns add their lap-time change against the reference and "meets"
where the issue's lap target holds on that set: at least ``--faster`` (10%) faster, no fall, no
more cones than the reference. A set missing from a column is left blank.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

from awesomedog_gym.metrics import read_json


@dataclass
class LapSet:
    """Laps of one set: finished lap times (s), falls and cones hit."""

    laps: int = 0
    lap_times: tuple[float, ...] = ()
    falls: int = 0
    cones: int = 0

    def __add__(self, other: "LapSet") -> "LapSet":
        return LapSet(
            self.laps + other.laps, self.lap_times + other.lap_times, self.falls + other.falls, self.cones + other.cones
        )

    @property
    def mean_lap(self) -> float:
        return sum(self.lap_times) / len(self.lap_times) if self.lap_times else float("nan")


def read_column(paths: list[str]) -> dict[int, LapSet]:
    """Lap sets by first seed (``meta.seed``, else the first episode's seed)."""
    sets: dict[int, LapSet] = {}
    for path in paths:
        try:
            laps_file = read_json(path)
        except ValueError as exc:
            raise SystemExit(f"lap_sets: {exc}") from None
        if laps_file is None:
            raise SystemExit(f"lap_sets: {path} holds no laps")
        meta, episodes = laps_file
        seed = meta.get("seed", episodes[0].get("seed") if episodes else None)
        if seed is None:
            raise SystemExit(f"lap_sets: {path} names no seed")
        if int(seed) in sets:
            raise SystemExit(f"lap_sets: two files for seeds {seed} in one column ({path})")
        sets[int(seed)] = LapSet(
            len(episodes),
            tuple(e["lap_time"] for e in episodes if e["finished"]),
            sum(bool(e["fell"]) for e in episodes),
            sum(int(e["cones_hit"]) for e in episodes),
        )
    return sets


def meets(s: LapSet, ref: LapSet, faster: float) -> bool:
    """The lap target on one set: at least ``faster`` quicker than ``ref``, no fall, no more cones."""
    change = s.mean_lap / ref.mean_lap - 1.0
    return change <= -faster + 1e-9 and s.falls == 0 and s.cones <= ref.cones  # "at least": -10.0% meets


def cell(s: LapSet | None, ref: LapSet | None, faster: float) -> str:
    if s is None:
        return ""
    text = f"{s.mean_lap:.1f} / {s.falls} / {s.cones}"
    if ref is None:
        return text
    change = s.mean_lap / ref.mean_lap - 1.0
    return f"{text} ({100 * change:+.1f}%{', meets' if meets(s, ref, faster) else ''})"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--column",
        nargs="+",
        action="append",
        required=True,
        metavar=("LABEL", "JSON"),
        help="a label and the lap JSONs of one configuration (the first column is the reference)",
    )
    ap.add_argument("--faster", type=float, default=0.10, help="the lap-time cut the target asks (fraction)")
    args = ap.parse_args(argv)
    if any(len(c) < 2 for c in args.column):
        ap.error("each --column needs a label and at least one JSON")
    labels = [c[0] for c in args.column]
    columns = [read_column(c[1:]) for c in args.column]
    ref = columns[0]
    seeds = sorted(set().union(*columns))
    print("| seeds | " + " | ".join(labels) + " |")
    print("|---" * (len(labels) + 1) + "|")
    for seed in seeds:
        laps = next(c[seed].laps for c in columns if seed in c)
        row = [cell(c.get(seed), None if k == 0 else ref.get(seed), args.faster) for k, c in enumerate(columns)]
        print(f"| {seed}-{seed + laps - 1} | " + " | ".join(row) + " |")
    common = [s for s in seeds if all(s in c for c in columns)]
    totals = [sum((c[s] for s in common), LapSet()) for c in columns]
    met = [sum(meets(c[s], ref[s], args.faster) for s in common) for c in columns[1:]]
    print(
        f"| all {totals[0].laps} laps (the {len(common)} sets in every column) | {cell(totals[0], None, args.faster)} | "
        + " | ".join(f"{cell(t, totals[0], args.faster)}, {m} of {len(common)} sets meet" for t, m in zip(totals[1:], met))
        + " |"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
