"""Result tables regenerated from the result JSONs, and the markdown blocks that hold them.

A table is a function of the repository root (the checkout holding ``docs/experiments/``)
that returns markdown, registered under a name in :data:`TABLES`::

    @register_table("suite-baselines")
    def suite_baselines(root: Path) -> str:
        return lap_table(root, [LapRow("expert", "awesomedog evaluate ...", ("suites/expert_*.json",))])

In a markdown file (the README) a generated table sits between two markers, and only the text
between them is rewritten::

    <!-- table:NAME -->
    ...generated...
    <!-- /table:NAME -->

:func:`stale_tables` names the blocks whose text differs from what the generator gives now,
:func:`rewrite` replaces them; ``benchmarks/report.py --check`` / ``--write`` is the command line.
Paths in row specs are globs relative to ``docs/experiments/``.
"""

from __future__ import annotations

import json
import re
from collections.abc import Callable, Iterable
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from awesomedog_gym.metrics import EpisodeResult, summarise, wilson_interval

TableFn = Callable[[Path], str]

#: The registered tables: name -> function(repository root) -> markdown.
TABLES: dict[str, TableFn] = {}

EXPERIMENTS = Path("docs") / "experiments"

#: Laps below which a rate is printed without its interval: one seed set, the course's unit of
#: evaluation (10 jittered starts, seeds 100-109 in the original benchmark). With fewer the 95%
#: interval spans most of [0, 1] (1 of 1: 0.21-1.00) and says nothing.
MIN_LAPS_FOR_INTERVAL = 10

_NAME = r"[A-Za-z0-9_.-]+"
_OPEN = re.compile(rf"^<!-- table:({_NAME}) -->[ \t]*$", re.M)
_CLOSE = re.compile(rf"^<!-- /table:({_NAME}) -->[ \t]*$", re.M)


class ReportError(ValueError):
    """A table cannot be generated or a markdown file's markers are malformed; the message says where."""


def register_table(name: str) -> Callable[[TableFn], TableFn]:
    """Decorator: register ``fn(root) -> markdown`` as table ``name`` (letters, digits, ``_.-``)."""
    if not re.fullmatch(_NAME, name):
        raise ValueError(f"table name {name!r}: use letters, digits, '_', '.', '-'")

    def add(fn: TableFn) -> TableFn:
        if name in TABLES:
            raise ValueError(f"table {name!r} is registered twice")
        TABLES[name] = fn
        return fn

    return add


def default_root() -> Path:
    """The checkout this package runs from (an editable install: the folder above ``awesomedog_gym/``)."""
    return Path(__file__).resolve().parents[1]


# ----------------------------------------------------------------------------- markdown blocks
def blocks(text: str, source: str = "markdown") -> dict[str, tuple[int, int]]:
    """Each generated block of ``text``: name -> (start, end) of the text between its markers.

    Raises :class:`ReportError` for an opening marker without its closing one (or the reverse),
    a block inside another, or a name used twice."""
    found: dict[str, tuple[int, int]] = {}
    closes = {m.start(): m for m in _CLOSE.finditer(text)}
    pos = 0
    for m in _OPEN.finditer(text):
        name = m.group(1)
        line = text.count("\n", 0, m.start()) + 1
        if m.start() < pos:
            raise ReportError(f"{source}:{line}: table {name!r} opens inside another table's block")
        end = next((c for start, c in sorted(closes.items()) if start > m.end()), None)
        if end is None or end.group(1) != name:
            raise ReportError(f"{source}:{line}: table {name!r} has no closing <!-- /table:{name} --> before the next marker")
        if name in found:
            raise ReportError(f"{source}:{line}: table {name!r} appears twice")
        found[name] = (m.end() + 1, end.start())
        closes.pop(end.start())
        pos = end.end()
    if closes:
        start, c = min(closes.items())
        raise ReportError(f"{source}:{text.count(chr(10), 0, start) + 1}: <!-- /table:{c.group(1)} --> closes no open table")
    return found


def render(name: str, root: Path | None = None) -> str:
    """Table ``name`` as it is generated now (ending in one newline)."""
    if name not in TABLES:
        raise ReportError(f"table {name!r} is not registered (known: {', '.join(sorted(TABLES)) or 'none'})")
    return TABLES[name](default_root() if root is None else Path(root)).rstrip("\n") + "\n"


def stale_tables(text: str, root: Path | None = None, source: str = "markdown") -> list[str]:
    """Names of the blocks in ``text`` whose contents differ from the generator's, in file order."""
    return [name for name, (a, b) in blocks(text, source).items() if text[a:b] != render(name, root)]


def rewrite(text: str, root: Path | None = None, source: str = "markdown") -> tuple[str, list[str]]:
    """``text`` with every generated block replaced by the generator's, and the names that changed."""
    spans = blocks(text, source)
    changed = [name for name, (a, b) in spans.items() if text[a:b] != render(name, root)]
    out, pos = [], 0
    for name, (a, b) in sorted(spans.items(), key=lambda kv: kv[1]):
        out += [text[pos:a], render(name, root)]
        pos = b
    out.append(text[pos:])
    return "".join(out), changed


# ----------------------------------------------------------------------------- reading results
def experiment_files(root: Path, patterns: Iterable[str]) -> list[Path]:
    """The files under ``root/docs/experiments`` matching each glob, in name order; a glob that
    matches nothing is an error (a table must not silently lose its data)."""
    base = Path(root) / EXPERIMENTS
    out: list[Path] = []
    for pattern in patterns:
        matched = sorted(base.glob(pattern))
        if not matched:
            raise ReportError(f"no result file matches {EXPERIMENTS / pattern} under {root}")
        out += matched
    return out


def read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ReportError(f"cannot read {path}: {exc}") from None
    if not isinstance(data, dict):
        raise ReportError(f"{path}: the top level must be an object")
    return data


_EPISODE_FIELDS = {f.name for f in fields(EpisodeResult)}


def read_laps(path: Path) -> list[EpisodeResult]:
    """The laps of a lap JSON (``awesomedog evaluate --json``)."""
    episodes = read_json(path).get("episodes")
    if not isinstance(episodes, list) or not episodes:
        raise ReportError(f"{path} holds no laps")
    try:
        return [EpisodeResult(**{k: v for k, v in e.items() if k in _EPISODE_FIELDS}) for e in episodes]
    except TypeError as exc:
        raise ReportError(f"{path}: a lap lacks a field ({exc})") from None


def provenance_note(paths: list[Path]) -> str:
    """One line: what ``meta.provenance`` of ``paths`` records (MuJoCo, commit, dates, machine)."""
    records = [read_json(p).get("meta", {}).get("provenance") for p in paths]
    have = [r for r in records if isinstance(r, dict)]
    if not have:
        these = "This JSON file predates" if len(paths) == 1 else f"These {len(paths)} JSON files predate"
        return f"{these} `meta.provenance` (versions, commit, date, machine unrecorded)."

    def values(get: Callable[[dict[str, Any]], Any]) -> str:
        return ", ".join(sorted({str(get(r)) for r in have}))

    dates = sorted(str(r.get("date", ""))[:10] for r in have)
    span = dates[0] if dates[0] == dates[-1] else f"{dates[0]} to {dates[-1]}"
    which = "all" if len(have) == len(paths) else f"{len(have)} of"
    return (
        f"Recorded in {which} {len(paths)} JSON files: {span}, MuJoCo {values(lambda r: r.get('versions', {}).get('mujoco'))}, "
        f"commit {values(lambda r: str(r.get('commit'))[:12])}, {values(lambda r: r.get('machine'))}."
    )


# ----------------------------------------------------------------------------- formatting
def rate(successes: int, n: int) -> str:
    """``k/n``, and with at least :data:`MIN_LAPS_FOR_INTERVAL` trials the percentage and its Wilson 95% interval."""
    if n < MIN_LAPS_FOR_INTERVAL:
        return f"{successes}/{n}"
    lo, hi = wilson_interval(successes, n)
    return f"{successes}/{n} = {100 * successes / n:.0f}% ({100 * lo:.0f}-{100 * hi:.0f}%)"


def seed_ranges(seeds: Iterable[int]) -> str:
    """Seeds as ranges of consecutive values (``100-109, 300-309``); many ranges shortened to first ... last."""
    ordered = sorted(set(seeds))
    runs: list[list[int]] = []
    for s in ordered:
        if runs and s == runs[-1][-1] + 1:
            runs[-1].append(s)
        else:
            runs.append([s])
    text = [f"{r[0]}-{r[-1]}" if len(r) > 1 else f"{r[0]}" for r in runs]
    if len(text) > 3:
        return f"{len(text)} sets: {text[0]}, {text[1]}, ..., {text[-1]}"
    return ", ".join(text)


@dataclass(frozen=True)
class LapRow:
    """One row of a lap table: a label, the command that made its JSONs, globs under docs/experiments."""

    label: str
    command: str
    files: tuple[str, ...]


def lap_table(root: Path, rows: list[LapRow]) -> str:
    """Laps, finished and clean (finished with no cone hit) rates with Wilson 95% intervals, falls,
    cones per lap and the mean lap time of the finished laps (sim s), one row per :class:`LapRow`;
    then the commands and the provenance the JSONs record."""
    lines = [
        "| run | seeds | laps | finished | finished, no cone | falls | cones per lap | mean lap (s) |",
        "|---|---|---:|---|---|---:|---:|---:|",
    ]
    commands, all_paths = [], []
    for row in rows:
        paths = experiment_files(root, row.files)
        all_paths += paths
        laps = [lap for p in paths for lap in read_laps(p)]
        s = summarise(laps)
        lap = f"{s['mean_lap_time']:.1f}" if s["mean_lap_time"] is not None else "-"
        cones = sum(r.cones_hit for r in laps) / len(laps)
        lines.append(
            f"| {row.label} | {seed_ranges(r.seed for r in laps)} | {len(laps)} | {rate(s['finished'], len(laps))} | "
            f"{rate(s['finished_clean'], len(laps))} | {s['falls']} | {cones:.2f} | {lap} |"
        )
        commands.append(f"- {row.label}: `{row.command}` ({', '.join(f'`{EXPERIMENTS / f}`' for f in row.files)})")
    return "\n".join([*lines, "", *commands, "", provenance_note(all_paths)]) + "\n"


# ----------------------------------------------------------------------------- the README's tables
JITTER = "--start-jitter 0.1 --start-jitter-deg 10"
EXPERT_ROWS = [
    LapRow("expert, exact start", "awesomedog evaluate --policy expert --seed 0", ("expert-lap/expert_seed0.json",)),
    LapRow(
        "expert, start jitter 0.1 m, 10 deg",
        f"awesomedog evaluate --policy expert --episodes 20 --seed 100 {JITTER}",
        ("climb-margin/course_jitter.json",),
    ),
    LapRow(
        "expert, jitter + odometry drift 0.03 m/m",
        f"awesomedog evaluate --policy expert --episodes 20 --seed 100 {JITTER} --odometry-noise 0.03",
        ("climb-margin/course_drift.json",),
    ),
]


@register_table("expert")
def expert_table(root: Path) -> str:
    """The expert on the original course (Parkour-v0, static cones)."""
    return lap_table(root, EXPERT_ROWS)


WALK30 = "residual-tracking/residual_walk30.json"
WALK_ROWS = [
    ("scripted gait", "scripted"),
    ("residual, packaged recipe, seed 0", "runs/res_T/model.zip"),
    ("residual, packaged recipe, seed 1", "runs/res_T1/model.zip"),
    ("residual, packaged recipe, seed 2", "runs/res_T2/model.zip"),
]


@register_table("walk-tracking")
def walk_tracking_table(root: Path) -> str:
    """Walk-v0 speed tracking, the scripted gait against the packaged residual recipe, 30 seeds per terrain."""
    path = experiment_files(root, [WALK30])[0]
    data = read_json(path)
    summaries: dict[str, dict[str, dict[str, Any]]] = {}
    for terrain in ("flat", "steps"):
        rows = data.get(terrain, {}).get("rows")
        if not isinstance(rows, list):
            raise ReportError(f"{path}: no {terrain!r} rows")
        summaries[terrain] = {r["policy"]: r["summary"] for r in rows}
    lines = [
        "| gait | flat: speed error (m/s) | steps: speed error (m/s) | falls on steps | error against the scripted gait |",
        "|---|---:|---:|---:|---:|",
    ]
    ref = summaries["flat"]["scripted"]["speed_error"] + summaries["steps"]["scripted"]["speed_error"]
    for label, policy in WALK_ROWS:
        try:
            flat, steps = summaries["flat"][policy], summaries["steps"][policy]
        except KeyError:
            raise ReportError(f"{path}: no row for policy {policy!r}") from None
        lines.append(
            f"| {label} | {flat['speed_error']:.3f} | {steps['speed_error']:.3f} | {steps['falls']}/{steps['episodes']} | "
            f"{(flat['speed_error'] + steps['speed_error']) / ref:.2f} |"
        )
    seeds = data["flat"].get("seed")
    return (
        "\n".join(
            [
                *lines,
                "",
                f"Seeds {seeds}-{seeds + summaries['flat']['scripted']['episodes'] - 1} on each terrain "
                f"(`{EXPERIMENTS / WALK30}`); the last column: (flat + steps error) / the scripted gait's. "
                + provenance_note([path]),
            ]
        )
        + "\n"
    )


@register_table("difficulties")
def difficulties_table(root: Path) -> str:
    """The course generator's difficulty levels (awesomedog_gym.course_gen.DIFFICULTIES)."""
    from awesomedog_gym.course_gen import difficulty_table

    return difficulty_table() + "\n"


SUITE_BASELINE = "suite-baseline/expert_{suite}.json"
SUITE_BASELINE_SUITES = ("test-easy", "test-medium", "test-hard")


def suite_row(path: Path, label: str) -> str:
    """One row of a suite table from a suite-evaluation JSON: episodes, finished and clean rates with
    Wilson 95% intervals (an error record counts as not finished), falls, errors, mean lap of the finished laps."""
    episodes = read_json(path).get("episodes")
    if not isinstance(episodes, list) or not episodes:
        raise ReportError(f"{path} holds no laps")
    ran = [EpisodeResult(**{k: v for k, v in e.items() if k in _EPISODE_FIELDS}) for e in episodes if "error" not in e]
    s = summarise(ran) if ran else {"finished": 0, "finished_clean": 0, "falls": 0, "mean_lap_time": None}
    n = len(episodes)
    lap = f"{s['mean_lap_time']:.1f}" if s["mean_lap_time"] is not None else "-"
    return (
        f"| {label} | {n} | {rate(s['finished'], n)} | {rate(s['finished_clean'], n)} | {s['falls']} | {n - len(ran)} | {lap} |"
    )


@register_table("suite-baseline")
def suite_baseline_table(root: Path) -> str:
    """The expert (default settings) on the held-out test suites, one lap per course, start jitter 0.1 m / 10 deg."""
    lines = [
        "| suite | laps | finished | finished, no cone | falls | errors | mean lap (s) |",
        "|---|---:|---|---|---:|---:|---:|",
    ]
    paths = [experiment_files(root, [SUITE_BASELINE.format(suite=s)])[0] for s in SUITE_BASELINE_SUITES]
    lines += [suite_row(p, f"`{s}`") for p, s in zip(paths, SUITE_BASELINE_SUITES)]
    command = (
        f"awesomedog evaluate --policy expert --suite test-easy --courses 100 --workers 2 --seed 0 {JITTER} "
        f"--json docs/experiments/{SUITE_BASELINE.format(suite='test-easy')}"
    )
    others = ", ".join(f"`{s}`" for s in SUITE_BASELINE_SUITES[1:])
    return "\n".join([*lines, "", f"`{command}` (and the same with {others})", "", provenance_note(paths)]) + "\n"


def newest_study(root: Path, patterns: tuple[str, ...], **fields: str) -> str | None:
    """The first of ``patterns`` (paths under docs/experiments, newest study first), filled in with
    ``fields``, whose file exists; None if none does."""
    candidates = (pattern.format(**fields) for pattern in patterns)
    return next((name for name in candidates if (root / EXPERIMENTS / name).exists()), None)


#: The expert's suite JSONs, newest study first: a suite re-measured by a later study (only those a
#: change could move) is read from it, the others from the study before.
ANY_COURSE = (
    "climb-margin/expert_{rule}_{suite}.json",
    "trot-height/expert_{rule}_{suite}.json",
    "finish-line/expert_{rule}_{suite}.json",
    "climb-integrals/expert_{rule}_{suite}.json",
)
#: (label, the JSON of each suite (None: not measured), the --expert-config of the command)
MAP1_RULE_ROWS = (
    ("new default: map 1 by height over the local ground", "relative", ""),
    ("new default, odometry drift 0.03 m/m (x-y)", "relative_drift", " --odometry-noise 0.03"),
    ("original rule: map 1 the band z >= 0.15 m", "original", """ --expert-config '{"perception": {"map1_rule": "original"}}'"""),
)


@register_table("map1-rules")
def map1_rules_table(root: Path) -> str:
    """The expert on the test suites under each map-1 rule, one lap per course, start jitter 0.1 m /
    10 deg (the earlier default, a 0.10 m band, is named in the commands: the suite-baseline JSONs)."""
    lines = [
        "| suite | expert | laps | finished | finished, no cone | falls | errors | mean lap (s) |",
        "|---|---|---:|---|---|---:|---:|---:|",
    ]
    paths: list[Path] = []
    for suite in SUITE_BASELINE_SUITES:
        for label, rule, _ in MAP1_RULE_ROWS:
            newest = newest_study(root, ANY_COURSE, rule=rule, suite=suite)
            if newest is None:
                continue
            paths += experiment_files(root, [newest])
            lines.append(suite_row(paths[-1], f"`{suite}` | {label}"))
    base = f"awesomedog evaluate --policy expert --suite test-medium --courses 100 --workers 2 --seed 0 {JITTER}"
    commands = [
        f"`{base}` (and each suite); "
        + "; ".join(f'add `{config.strip()}` for "{label}"' for label, _, config in MAP1_RULE_ROWS if config)
        + "; the earlier default (the band z >= 0.10 m) on the same suites: docs/experiments/suite-baseline"
    ]
    return "\n".join([*lines, "", *commands, "", provenance_note(paths)]) + "\n"


#: The leaderboard's JSONs, newest study first: each suite is read from the newest study that ran it.
LEADERBOARD = (
    "climb-margin/leaderboard_{suite}.json",
    "student-lower-trot/leaderboard_{suite}.json",
    "trot-height/leaderboard_{suite}.json",
    "finish-line/leaderboard_{suite}.json",
)
LEADERBOARD_SUITES = ("test-easy", "test-medium")


def leaderboard_rows(path: Path, suite: str) -> list[str]:
    """The rows of one ``awesomedog compare --suite ... --json`` file: per agent its laps, finished and
    clean rates (Wilson 95% intervals), falls, mean lap of the finished laps, and that lap time over
    the expert's on the courses both finished."""
    agents = read_json(path).get("agents")
    if not isinstance(agents, list) or not agents:
        raise ReportError(f"{path} holds no agents")
    rows = []
    for a in agents:
        try:
            n = int(a["episodes"])
            finished, clean = round(a["success_rate"] * n), round(a["clean_rate"] * n)
        except (KeyError, TypeError, ValueError) as err:
            raise ReportError(f"{path}: agent entry without episodes/success_rate/clean_rate ({err})") from err
        lap = "-" if a.get("mean_lap_time") is None else f"{a['mean_lap_time']:.1f}"
        ratio = a.get("lap_time_vs_expert")
        vs = "-" if ratio is None else f"{ratio:.2f} ({a.get('both_finished', 0)} courses)"
        rows.append(
            f"| `{suite}` | {a['agent']} | {n} | {rate(finished, n)} | {rate(clean, n)} | {a.get('falls', 0)} | {lap} | {vs} |"
        )
    return rows


@register_table("leaderboard")
def leaderboard_table(root: Path) -> str:
    """The leaderboard: the expert and the learned baselines on the same held-out test courses."""
    lines = [
        "| suite | agent | laps | finished | finished, no cone | falls | mean lap (s) | lap time / expert's |",
        "|---|---|---:|---|---|---:|---:|---:|",
    ]
    paths, names = [], []
    for suite in LEADERBOARD_SUITES:
        newest = newest_study(root, LEADERBOARD, suite=suite)
        if newest is None:
            continue
        paths += experiment_files(root, [newest])
        names.append(f"docs/experiments/{newest}")
        lines += leaderboard_rows(paths[-1], suite)
    if not paths:
        raise ReportError(f"no leaderboard JSON under {root / EXPERIMENTS} ({', '.join(LEADERBOARD)})")
    command = (
        "awesomedog compare --suite test-easy --courses 100 --workers 2 expert ppo-scan bc-depth dagger-depth dagger-depth-medium"
    )
    where = ", ".join(names)
    return (
        "\n".join([*lines, "", f"`{command}` (and `--suite test-medium`; the JSONs: {where})", "", provenance_note(paths)]) + "\n"
    )


#: The gaits comparison's studies, newest first: each holds the compare JSON and both gaits' tunings.
GAIT_STUDIES = ("gait-settings-lower-trot", "gait-settings")
GAITS = "gaits_test-medium.json"
GAIT_TUNINGS = {"scripted gait": "tune_scripted.json", "residual-ab2": "tune_residual.json"}


def _interval(value: float | None, ci: list[float] | None, signed: bool = False) -> str:
    """``48.2 (47.1-49.3)``: a value and its 95% interval (``-`` without a value)."""
    if value is None:
        return "-"
    fmt = "{:+.1f}" if signed else "{:.1f}"
    return fmt.format(value) + ("" if ci is None else f" ({fmt.format(ci[0])} to {fmt.format(ci[1])})")


@register_table("gaits")
def gaits_table(root: Path) -> str:
    """The scripted gait against the residual gait on the held-out medium courses, each driven by the
    expert settings tuned for it on the training courses (``awesomedog tune``); the lap-time difference
    is paired, course by course, against the first row."""
    study = newest_study(root, tuple(f"{name}/{GAITS}" for name in GAIT_STUDIES))
    if study is None:
        raise ReportError(f"no gaits comparison under {root / EXPERIMENTS} ({', '.join(GAIT_STUDIES)})")
    folder = study.split("/")[0]
    paths = experiment_files(root, [study, *(f"{folder}/{name}" for name in GAIT_TUNINGS.values())])
    board = read_json(paths[0])
    chosen = {gait: read_json(path).get("chosen", {}) for gait, path in zip(GAIT_TUNINGS, paths[1:])}
    lines = [
        "| gait | expert settings | laps | finished | falls | mean lap (s, 95%) | lap - first row's (s, 95%) |",
        "|---|---|---:|---|---|---:|---|",
    ]
    for k, a in enumerate(board.get("agents", [])):
        settings = a.get("settings", {})
        gait = str(settings.get("gait", "scripted gait")).split(" (")[0]
        config = settings.get("expert_config", {})
        own = chosen.get(gait, {})
        if own and own.get("overrides") == config:
            label = f"`{own['name']}`, tuned for it"
        else:
            label = "defaults" if not config else "other"
        n = int(a["episodes"])
        diff = _interval(a.get("lap_time_diff_vs_expert"), a.get("lap_time_diff_vs_expert_ci95"), signed=True)
        diff = "-" if k == 0 else f"{diff} ({a.get('both_finished', 0)} courses)"
        lines.append(
            f"| {gait} | {label} | {n} | {rate(round(a['success_rate'] * n), n)} | {rate(a['falls'], n)} | "
            f"{_interval(a.get('mean_lap_time'), a.get('mean_lap_time_ci95'))} | {diff} |"
        )
    where = f"docs/experiments/{folder}"
    names = {gait: c.get("name") for gait, c in chosen.items()}
    if len(set(names.values())) == 1:
        picked = f"both chose `{next(iter(names.values()))}`"
    else:
        picked = ", ".join(f"the {gait} chose `{name}`" for gait, name in names.items())
    commands = (
        "`awesomedog tune scripted --suite train-medium --courses 40 --workers 2 --write-config scripted.json`, "
        "`awesomedog tune residual-ab2 --gait-fallback amplitude --suite train-medium --courses 40 --workers 2 "
        f"--write-config residual.json` ({picked}), then "
        f"`awesomedog compare --suite test-medium --courses 100 --workers 2 expert:config={where}/scripted.config.json "
        f"expert:gait=residual-ab2,fallback=amplitude,config={where}/residual.config.json` (the JSONs: {where})"
    )
    return "\n".join([*lines, "", commands, "", provenance_note(paths)]) + "\n"


BENCH = "throughput/bench.json"
#: A bench figure measured at several vector sizes: "<what>, N=<n>, <unit text>".
_BENCH_SIZES = re.compile(r"^(?P<head>.*), N=(?P<n>\d+), (?P<tail>.*)$")


def _bench_value(value: Any, unit: str) -> str:
    """A bench figure with its unit: ``20.4 ms``, ``1,483 steps/s``; blank for a bare ratio."""
    if not isinstance(value, (int, float)) or unit == "x":
        return ""
    return f"{value:,.0f} {unit}" if abs(value) >= 100 else f"{value:.1f} {unit}"


def _bench_cells(r: dict[str, Any]) -> tuple[str, str, str, str, str, str]:
    """(figure, value, anchor, ratio, target, met) of one bench row."""
    unit = r["unit"]
    anchor = r["anchor"] if unit == "x" else f"{r['anchor']} ({_bench_value(r['anchor_value'], unit)})"
    ratio = "-" if r.get("ratio") is None else f"{r['ratio']:.2f}x"
    met = {True: "yes", False: "no"}.get(r.get("meets"), "-")
    return r["figure"], _bench_value(r["value"], unit), anchor, ratio, str(r["target"]), met


def _bench_line(item: str, rows: list[dict[str, Any]]) -> str:
    """One table line for an item's rows: one figure at several vector sizes (``..., N=8, ...``) as
    ``N = 8 / 16`` with its values joined by ' / '; different figures joined by '; '."""
    cells = [_bench_cells(r) for r in rows]
    sizes = [_BENCH_SIZES.match(c[0]) for c in cells]
    if len(rows) > 1 and all(sizes) and len({(m["head"], m["tail"]) for m in sizes}) == 1:
        figure = f"{sizes[0]['head']}, N = {' / '.join(m['n'] for m in sizes)}, {sizes[0]['tail']}"
        anchor = re.sub(r",? ?N=\d+", "", rows[0]["anchor"])
        if rows[0]["unit"] != "x":
            anchor += f" ({' / '.join(_bench_value(r['anchor_value'], r['unit']) for r in rows)})"
        joined = [figure, " / ".join(c[1] for c in cells), anchor, " / ".join(c[3] for c in cells), cells[0][4]]
        joined.append(" / ".join(c[5] for c in cells))
    else:
        joined = ["; ".join(c[k] for c in cells if c[k]) for k in range(6)]
    return "| " + " | ".join([item, *joined]) + " |"


@register_table("bench")
def bench_table(root: Path) -> str:
    """Issue 24's speed figures from the last ``make bench`` (``benchmarks/bench_table.py``): each
    against its anchor, measured in that one run; one line per item and figure (the vector envs: one per env)."""
    paths = experiment_files(root, [BENCH])
    data = read_json(paths[0])
    rows = data.get("rows")
    if not isinstance(rows, list) or not rows or not all(isinstance(r, dict) for r in rows):
        raise ReportError(f"{paths[0]} holds no rows")
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        m = _BENCH_SIZES.match(str(r.get("figure", "")))
        groups.setdefault((str(r.get("item")), m["head"] if m else ""), []).append(r)
    lines = ["| item | figure | value | anchor | ratio | target | met |", "|---|---|---:|---|---:|---|---|"]
    for (item, _), members in groups.items():
        try:
            lines.append(_bench_line(item, members))
        except (KeyError, TypeError) as err:
            raise ReportError(f"{paths[0]}: a row without item/figure/value/unit/anchor/target ({err})") from err
    load = data.get("load_average_1min")
    if isinstance(load, dict) and all(isinstance(load.get(k), (int, float)) for k in ("before", "after")):
        when = f"load average {load['before']:.1f} before, {load['after']:.1f} after; "
    else:
        when = ""
    command = f"`make bench` ({when}the rows' notes and earlier runs: docs/experiments/throughput)"
    return "\n".join([*lines, "", command + _lap_profile(rows), "", provenance_note(paths)]) + "\n"


def _lap_profile(rows: list[dict[str, Any]]) -> str:
    """The lap row's CPU time by stage (``stages``: name -> s, from ``expert_lap.py``) as a sentence of
    shares, largest first; empty where the row has none."""
    stages = next((r.get("stages") for r in rows if isinstance(r.get("stages"), dict)), None)
    if not stages or not all(isinstance(v, (int, float)) for v in stages.values()):
        return ""
    total = sum(stages.values())
    if total <= 0:
        return ""
    parts = [f"{name} {100 * sec / total:.0f}%" for name, sec in sorted(stages.items(), key=lambda kv: -kv[1])]
    return f". Item 5's lap by stage (CPU time; `python benchmarks/expert_lap.py --stages`): {', '.join(parts)}."
