"""The expert settings tuned for a gait: ``awesomedog tune GAIT --suite train-medium --courses 40``.

A gait is compared with the expert settings tuned *for it*: a residual gait once looked 10% faster
than the scripted one only because it ran with a faster expert configuration (the scripted gait
with that configuration was as fast). So every gait gets the same tuning budget: each candidate of
one fixed set (:data:`DEFAULT_CANDIDATES`, ExpertConfig overrides) drives the gait on the same
training courses with the same seeds (:func:`awesomedog_gym.train.leaderboard.run_agents`), and the
candidate with the lowest **clean-lap cost** wins (:func:`clean_lap_cost`): the mean over the laps of
the lap time of a lap finished without a cone, and the lap limit (:data:`LAP_LIMIT_S`) for any
other lap. A failure thus costs what the benchmark's time limit costs, so safety and speed are one
number in seconds and no weight between them is chosen by hand.

That cost charges a fall no more than a cone, and on hard courses a faster setting can buy its lower
cost with a few more falls (docs/experiments/default-speed: chosen on 60 + 60 training courses, it
then fell 17 times on 100 ``test-hard`` courses against the defaults' 8). ``--max-extra-falls N``
guards that (:func:`fall_guard`): a candidate may be chosen only if on every suite it falls at most
``N`` times more than the first candidate (the reference: the candidate files list the defaults
first); ``0`` is the rule of docs/experiments/bend-braking. Without it every candidate may be chosen.

Only ``train-*`` suites: the ``test-*`` suites are for reporting, never for tuning (a
:class:`~awesomedog_gym.errors.UsageError`). ``--json FILE`` writes every candidate's leaderboard
row (with its laps) and the choice; ``--plot FILE`` a PNG of the candidates; ``--write-config FILE`` the chosen overrides as a JSON object, for
``awesomedog compare ... 'expert:gait=PATH,config=FILE'``.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from awesomedog_gym import LAP_LIMIT_STEPS
from awesomedog_gym.control import CONTROL_DT
from awesomedog_gym.errors import UsageError

#: The candidate sets shipped with the package (name -> overrides); ``--candidates FILE`` reads another.
DEFAULT_CANDIDATES = Path(__file__).resolve().parent / "configs" / "expert_settings_candidates.json"

#: s: the parkour envs' lap limit (their registered ``LAP_LIMIT_STEPS`` control steps of ``CONTROL_DT``), what
#: a lap that does not finish clean costs.
LAP_LIMIT_S = LAP_LIMIT_STEPS * CONTROL_DT


@dataclass(frozen=True)
class Candidate:
    """One set of expert settings to try: ``name`` for the table, ``overrides`` ExpertConfig overrides."""

    name: str
    overrides: dict[str, Any]


def load_candidates(path: str | Path = DEFAULT_CANDIDATES) -> list[Candidate]:
    """The candidates of the JSON file at ``path``: ``{"candidates": {NAME: OVERRIDES, ...}}`` (a
    ``"description"`` beside it is free text). Each is checked against ExpertConfig now, so a bad key
    is named (with its candidate) before any lap runs."""
    from awesomedog_gym.json_object import parse_json_object
    from awesomedog_gym.train.policies import expert_config

    p = Path(path)
    if not p.is_file():
        raise UsageError(f"--candidates {p}: no such file")
    data = parse_json_object(p.read_text(encoding="utf-8"), f"--candidates {p}", UsageError)
    raw = data.get("candidates")
    if not isinstance(raw, dict) or not raw:
        raise UsageError(f'--candidates {p}: expected {{"candidates": {{NAME: OVERRIDES, ...}}}} with at least one')
    candidates = []
    for name, overrides in raw.items():
        if not isinstance(overrides, dict):
            raise UsageError(f"--candidates {p}: candidate {name!r} is not a JSON object of ExpertConfig overrides")
        try:
            expert_config(overrides)
        except ValueError as exc:
            raise UsageError(f"--candidates {p}: candidate {name!r}: {exc}") from None
        candidates.append(Candidate(str(name), overrides))
    return candidates


def lap_cost(record: dict[str, Any], limit_s: float = LAP_LIMIT_S) -> float:
    """s: the lap time of a lap finished without a cone, else ``limit_s`` (a fall, a timeout, a cone, an error)."""
    clean = record.get("finished") and not record.get("error") and record.get("cones_hit", 0) == 0
    return float(record["lap_time"]) if clean else float(limit_s)


def clean_lap_cost(records: list[dict[str, Any]], limit_s: float = LAP_LIMIT_S) -> float:
    """s: the mean of :func:`lap_cost` over ``records`` (the tuning's objective, lower is better)."""
    if not records:
        raise ValueError("no laps to score")
    return sum(lap_cost(r, limit_s) for r in records) / len(records)


def pick_best(rows: list[dict[str, Any]], eligible: list[bool] | None = None) -> int:
    """The index of the row with the lowest ``clean_lap_cost`` among the ``eligible`` ones (None: all); a
    tie goes to the earlier candidate (the file's order: the defaults first)."""
    if not rows:
        raise ValueError("no candidates to pick from")
    allowed = [k for k in range(len(rows)) if eligible is None or eligible[k]]
    if not allowed:
        raise ValueError("no eligible candidate to pick from")
    return min(allowed, key=lambda k: (rows[k]["clean_lap_cost"], k))


def falls_by_suite(row: dict[str, Any]) -> dict[str, int]:
    """Suite name -> the falls of one candidate's row (the leaderboard row's per-suite summaries)."""
    return {suite: int(summary["falls"]) for suite, summary in row["by_suite"].items()}


def fall_guard(rows: list[dict[str, Any]], max_extra_falls: int) -> list[bool]:
    """Which rows may be chosen: those that fall at most ``max_extra_falls`` times more than the first row
    (the reference, always eligible) on every suite of its laps. The rows must come from the same
    courses and seeds (:func:`awesomedog_gym.train.leaderboard.run_agents`), so the counts are paired."""
    if not rows:
        raise ValueError("no candidates to guard")
    if isinstance(max_extra_falls, bool) or not isinstance(max_extra_falls, int) or max_extra_falls < 0:
        raise ValueError(f"max_extra_falls must be a whole number >= 0, got {max_extra_falls!r}")
    reference = falls_by_suite(rows[0])
    eligible = []
    for row in rows:
        falls = falls_by_suite(row)
        if set(falls) != set(reference):
            raise ValueError(f"candidate {row.get('agent')!r} ran other suites than the reference's ({sorted(reference)})")
        eligible.append(all(falls[s] <= reference[s] + max_extra_falls for s in reference))
    eligible[0] = True
    return eligible


def gait_policy(gait: str, fallback: str | None) -> str:
    """The policy spec of the expert driving ``gait`` (``scripted``: the package's gait, else a saved gait's
    path), for :class:`~awesomedog_gym.train.leaderboard.Agent`."""
    if gait == "scripted":
        if fallback:
            raise UsageError("--gait-fallback goes with a saved gait, not 'scripted'")
        return "expert"
    from awesomedog_gym.train.metadata import read_metadata

    meta = read_metadata(gait)  # a missing file or a non-model is named here
    if not meta or meta.get("task") not in ("gait", "residual"):
        raise UsageError(f"gait {gait!r} is not a saved Walk-v0 gait (awesomedog train gait/residual)")
    return f"expert:gait={gait}" + (f",fallback={fallback}" if fallback else "")


def check_training_suites(suites: tuple[str, ...]) -> None:
    """A :class:`UsageError` for a suite tuning may not look at (``test-*``: those report results)."""
    held_out = [s for s in suites if not s.startswith("train-")]
    if held_out:
        raise UsageError(f"--suite {','.join(held_out)}: tune on train-* suites only (test-* suites report results)")


def format_tuning(
    rows: list[dict[str, Any]], best: int, eligible: list[bool] | None = None, max_extra_falls: int | None = None
) -> str:
    """The candidates' table: clean-lap cost, success, clean laps, falls (in total and per suite), mean
    lap; the chosen one marked ``*``, one the fall guard ruled out ``x``."""
    name_w = max(9, *(len(r["agent"]) for r in rows))
    suites = list(falls_by_suite(rows[0]))
    per_suite = len(suites) > 1
    falls_head = "falls" + (f" ({' / '.join(suites)})" if per_suite else "")
    head = f"  {'candidate':<{name_w}} {'cost[s]':>8} {'finished':>9} {'clean':>6} {'lap[s]':>7}  {falls_head}"
    lines = [head, "-" * len(head)]
    for k, r in enumerate(rows):
        lap = f"{r['mean_lap_time']:.2f}" if r["mean_lap_time"] is not None else "-"
        mark = "*" if k == best else ("x" if eligible is not None and not eligible[k] else " ")
        falls = str(r["falls"])
        if per_suite:
            by = falls_by_suite(r)
            falls += f" ({' / '.join(str(by[s]) for s in suites)})"
        lines.append(
            f"{mark} {r['agent']:<{name_w}} {r['clean_lap_cost']:>8.2f} {100 * r['success_rate']:>8.1f}% "
            f"{100 * r['clean_rate']:>5.1f}% {lap:>7}  {falls}"
        )
    rule = (
        ""
        if max_extra_falls is None
        else f" of those with at most {max_extra_falls} more falls than {rows[0]['agent']} on each suite"
    )
    lines.append(f"* lowest clean-lap cost{rule} (a lap not finished clean costs {LAP_LIMIT_S:.0f} s)")
    if eligible is not None and not all(eligible):
        lines.append(f"x ruled out by --max-extra-falls {max_extra_falls}")
    return "\n".join(lines)


def plot_tuning(rows: list[dict[str, Any]], best: int, path: str | Path, title: str, eligible: list[bool] | None = None) -> Path:
    """Per candidate: the clean-lap cost (the chosen one darker, one the fall guard ruled out hatched), and
    the finished, clean and fall rates."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from awesomedog_gym.train.compare import _save_figure

    x = np.arange(len(rows))
    names = [r["agent"] for r in rows]
    fig, axes = plt.subplots(1, 2, figsize=(12, 3.8))
    colours = ["tab:blue" if k == best else "tab:gray" for k in range(len(rows))]
    hatches = ["//" if eligible is not None and not eligible[k] else "" for k in range(len(rows))]
    for bar, hatch in zip(axes[0].bar(x, [r["clean_lap_cost"] for r in rows], color=colours), hatches):
        bar.set_hatch(hatch)
    axes[0].set_title(
        f"clean-lap cost (s; a lap not finished clean = {LAP_LIMIT_S:.0f} s)"
        + ("; hatched: too many falls" if any(hatches) else "")
    )
    width = 0.27
    for i, (key, label, colour) in enumerate(
        (("success_rate", "finished", "tab:green"), ("clean_rate", "clean", "tab:olive"), ("fall_rate", "fell", "tab:red"))
    ):
        axes[1].bar(x + (i - 1) * width, [r[key] for r in rows], width, label=label, color=colour)
    axes[1].set_ylim(0, 1.2)
    axes[1].set_title("rates")
    axes[1].legend(fontsize=8, ncol=3, loc="upper center")
    for ax in axes:
        ax.set_xticks(x, names, rotation=20, ha="right", fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(title, fontsize=10)
    return _save_figure(fig, path)


def tune_main(args: argparse.Namespace) -> int:
    """``awesomedog tune`` (see the module docstring)."""
    from awesomedog_gym.provenance import write_result_json
    from awesomedog_gym.train.leaderboard import Agent, parse_suites, run_agents

    suites = parse_suites(args.suite)
    check_training_suites(suites)
    policy = gait_policy(args.gait, args.gait_fallback)
    candidates = load_candidates(args.candidates)
    agents = [Agent(c.name, policy, c.overrides, {"gait": args.gait, "expert_config": c.overrides}) for c in candidates]
    env_id = "AwesomeDog/Parkour-v0"
    measured = run_agents(
        agents, suites, args.courses, args.seed, env_id, {}, args.max_steps, args.workers, args.quiet, "awesomedog tune"
    )
    rows = [{**r, "clean_lap_cost": clean_lap_cost(r["records"])} for r in measured.rows]
    guard = args.max_extra_falls
    eligible = fall_guard(rows, guard) if guard is not None else None
    best = pick_best(rows, eligible)
    print(
        f"the expert driving {args.gait} on {', '.join(suites)}: {measured.courses} courses each, "
        f"seeds {args.seed} + course index, {len(candidates)} candidates"
    )
    print(format_tuning(rows, best, eligible, guard))
    chosen = candidates[best]
    print(f"chosen: {chosen.name} {json.dumps(chosen.overrides)}")
    if args.json:
        payload = {
            "gait": args.gait,
            "gait_fallback": args.gait_fallback,
            "suites": list(suites),
            "courses": measured.courses,
            "seed": args.seed,
            "max_steps": args.max_steps,
            "lap_limit_s": LAP_LIMIT_S,
            "chosen": {"name": chosen.name, "overrides": chosen.overrides},
            "fall_guard": None
            if eligible is None
            else {
                "max_extra_falls": guard,
                "reference": rows[0]["agent"],
                "eligible": [r["agent"] for r, ok in zip(rows, eligible) if ok],
            },
            "candidates": rows,
        }
        print(f"wrote {write_result_json(args.json, payload)}")
    if args.plot:
        title = f"the expert driving {args.gait} on {', '.join(suites)}, {measured.courses} courses"
        print(f"wrote {plot_tuning(rows, best, args.plot, title, eligible)}")
    if args.write_config:
        from awesomedog_gym.json_object import write_json_atomic

        print(f"wrote {write_json_atomic(args.write_config, chosen.overrides)}")
    return 0
