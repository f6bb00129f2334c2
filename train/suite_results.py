"""Records of a suite evaluation: the result JSON (written as records arrive), resume, summary and table.

The JSON keeps the shape of ``awesomedog evaluate --json`` (:func:`awesomedog_gym.metrics.write_json`)::

    {"episodes": [record, ...],            # sorted by job; each record also has "job", "course", "episode"
     "summary": {... overall ..., "by_suite": {"test-medium": {...}, ...}},
     "meta": {"run": SuiteRun.to_dict(), "jobs": N, "complete": bool, "provenance": {...}}}

:class:`ResultFile` rewrites it atomically after every record (a temporary file renamed over it),
so an interrupted run (Ctrl-C, a killed process, a lost node) leaves a valid JSON with every
record finished so far, and :func:`load_for_resume` gives them back to run only the missing jobs.
The final JSON is the same whether the run was interrupted or not, wall-clock fields apart
(``wall_time``, ``real_time_factor``, ``meta.provenance``).

Summary: an error record counts as an episode that did not finish (success rates are over all
episodes) and is counted under ``errors``; success and clean-lap rates carry Wilson 95% intervals.
"""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path
from typing import Any

from awesomedog_gym.metrics import EpisodeResult, mean_interval, summarise, wilson_interval
from awesomedog_gym.provenance import write_result_json

#: Record fields that depend on the wall clock, not on the episode.
WALL_CLOCK_FIELDS = ("wall_time", "real_time_factor")
_RESULT_FIELDS = tuple(f.name for f in fields(EpisodeResult))


def is_error(record: dict[str, Any]) -> bool:
    return "error" in record


def group_name(record: dict[str, Any]) -> str:
    """The suite a record's course belongs to (a generator course: its difficulty)."""
    course = record["course"]
    return str(course.get("suite") or course.get("difficulty"))


def summarise_records(records: list[dict[str, Any]]) -> dict[str, Any]:
    """:func:`awesomedog_gym.metrics.summarise` over the episodes that ran, with ``episodes``,
    ``success_rate`` and ``clean_success_rate`` over all records (an error: not finished), their
    Wilson 95% intervals (``*_ci95``, :func:`~awesomedog_gym.metrics.wilson_interval`; ``falls_ci95`` of
    the fall rate), ``mean_lap_time_ci95`` (:func:`~awesomedog_gym.metrics.mean_interval`), ``errors``,
    and the same per suite under ``by_suite``."""
    out = _summary(records)
    groups: dict[str, list[dict[str, Any]]] = {}
    for r in records:
        groups.setdefault(group_name(r), []).append(r)
    out["by_suite"] = {name: _summary(rs) for name, rs in groups.items()}
    return out


def _summary(records: list[dict[str, Any]]) -> dict[str, Any]:
    ran = [EpisodeResult(**{k: r[k] for k in _RESULT_FIELDS}) for r in records if not is_error(r)]
    s = summarise(ran) if ran else {}
    n = len(records)
    finished, clean = s.get("finished", 0), s.get("finished_clean", 0)
    s.update(
        episodes=n,
        errors=n - len(ran),
        finished=finished,
        finished_clean=clean,
        success_rate=finished / n if n else None,
        success_rate_ci95=list(wilson_interval(finished, n)) if n else None,
        clean_success_rate=clean / n if n else None,
        clean_success_rate_ci95=list(wilson_interval(clean, n)) if n else None,
        falls=s.get("falls", 0),
        falls_ci95=list(wilson_interval(s.get("falls", 0), n)) if n else None,
        mean_lap_time_ci95=_lap_interval(ran),
    )
    s.setdefault("mean_lap_time", None)
    return s


def _lap_interval(ran: list[EpisodeResult]) -> list[float] | None:
    """The 95% interval of the mean lap time of the finished laps (None under 2 of them)."""
    ci = mean_interval([r.lap_time for r in ran if r.finished])
    return None if ci is None else list(ci)


def failure(record: dict[str, Any]) -> str | None:
    """Why a record is not a finished lap (None if it is one)."""
    if is_error(record):
        return f"error: {record['error']}"
    if record["finished"]:
        return None
    if record.get("physics_error"):
        return f"physics diverged at {record['progress']:.1f} m"
    if record["fell"]:
        return f"fell at {record['progress']:.1f} m"
    return f"stopped at {record['progress']:.1f} m after {record['sim_time']:.1f} s"


def format_summary(summary: dict[str, Any]) -> str:
    """One row per suite (and an ``all`` row when there are several): episodes, success with its
    Wilson 95% interval, clean laps, falls, errors, mean lap time of the finished laps."""
    head = f"{'suite':<14} {'episodes':>8} {'success [95% CI]':>22} {'clean laps':>10} {'falls':>5} {'errors':>6} {'mean lap[s]':>11}"
    rows = [head, "-" * len(head)]
    groups = list(summary["by_suite"].items())
    if len(groups) > 1:
        groups.append(("all", summary))
    for name, s in groups:
        lo, hi = s["success_rate_ci95"]
        rate = f"{100 * s['success_rate']:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]"
        lap = f"{s['mean_lap_time']:.2f}" if s.get("mean_lap_time") is not None else "-"
        rows.append(
            f"{name:<14} {s['episodes']:>8} {rate:>22} {100 * s['clean_success_rate']:>9.1f}% {s['falls']:>5} "
            f"{s['errors']:>6} {lap:>11}"
        )
    return "\n".join(rows)


def without_wall_clock(payload: dict[str, Any]) -> dict[str, Any]:
    """A result JSON with the fields that depend on the wall clock removed (to compare two runs)."""
    episodes = [{k: v for k, v in r.items() if k not in WALL_CLOCK_FIELDS} for r in payload["episodes"]]

    def strip(s: dict[str, Any]) -> dict[str, Any]:
        return {
            k: (v if k != "by_suite" else {n: strip(g) for n, g in v.items()}) for k, v in s.items() if k != "real_time_factor"
        }

    meta = {k: v for k, v in payload["meta"].items() if k != "provenance"}
    return {"episodes": episodes, "summary": strip(payload["summary"]), "meta": meta}


class ResultFile:
    """The result JSON of one run, rewritten atomically (with the summary so far) after every record
    (:func:`awesomedog_gym.provenance.write_result_json`: ``meta.provenance`` is the last write's)."""

    def __init__(self, path: str | Path, run: dict[str, Any], jobs: int, records: list[dict[str, Any]] = ()) -> None:
        self.path = Path(path)
        self.run = run
        self.jobs = int(jobs)
        self.records = {int(r["job"]): r for r in records}

    def add(self, record: dict[str, Any]) -> None:
        self.records[int(record["job"])] = record
        self.write()

    def sorted_records(self) -> list[dict[str, Any]]:
        return [self.records[k] for k in sorted(self.records)]

    def write(self) -> Path:
        records = self.sorted_records()
        meta = {"run": self.run, "jobs": self.jobs, "complete": len(records) == self.jobs}
        return write_result_json(self.path, {"episodes": records, "summary": summarise_records(records), "meta": meta})


def load_for_resume(path: str | Path, run: dict[str, Any], jobs: list[Any]) -> list[dict[str, Any]]:
    """The finished records of the result JSON at ``path``, checked to come from this run (the same
    ``run`` config; each record's course, episode and seed those of its job). A ``ValueError`` names
    a missing or unreadable file and what differs."""
    p = Path(path)
    try:
        payload = json.loads(p.read_text())
    except FileNotFoundError:
        raise ValueError(f"--resume {p}: no such file") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"--resume {p}: not a readable result JSON ({exc})") from None
    stored = payload.get("meta", {}).get("run") if isinstance(payload, dict) and isinstance(payload.get("meta"), dict) else None
    if not isinstance(stored, dict) or not isinstance(payload.get("episodes"), list):
        raise ValueError(f"--resume {p}: not the JSON of a suite evaluation (no meta.run or episodes)")
    here = json.loads(json.dumps(run))
    diff = [
        f"{k} {stored.get(k)!r} there, {here.get(k)!r} here"
        for k in sorted(set(stored) | set(here))
        if stored.get(k) != here.get(k)
    ]
    if diff:
        raise ValueError(f"--resume {p} was written by another run configuration: {'; '.join(diff)}")
    by_index = {j.index: j for j in jobs}
    records = []
    for r in payload["episodes"]:
        job = by_index.get(r.get("job")) if isinstance(r, dict) else None
        if job is None or (r.get("course"), r.get("episode"), r.get("seed")) != (job.course, job.episode, job.seed):
            raise ValueError(f"--resume {p}: record {r.get('job') if isinstance(r, dict) else r!r} is not one of this run's jobs")
        records.append(r)
    return records
