"""The leaderboard: ``awesomedog compare --suite test-easy --courses 50 --workers N AGENT...``.

Every agent runs the same courses with the same seeds (:class:`~awesomedog_gym.train.suite_eval.SuiteRun`
per agent, one pool of workers for all: :func:`~awesomedog_gym.train.suite_eval.run_local`), and one
table compares them: success (Wilson 95% interval), clean laps, falls, mean lap time of the finished
laps, and the lap time relative to the reference expert on the courses *both* finished (the agent
named ``expert``, else the first expert agent; 1.10 = 10% slower), and the settings each ran with.

Agents:

- ``expert``: the classical stack with the defaults (or ``--expert-config``);
- ``expert:gait=PATH[,fallback=FIELD[+FIELD]][,config=FILE]``: the expert driving a saved gait, and/or with
  the ExpertConfig overrides of the JSON object in FILE (instead of ``--expert-config``): a gait is
  compared with the expert settings tuned for it (``expert:config=FILE`` alone: the scripted gait);
- a saved model's path (``awesomedog train parkour``: its env is built with the observation it was
  trained on, :func:`awesomedog_gym.train.policies.model_env_kwargs`);
- a shipped agent's name (:mod:`awesomedog_gym.train.shipped`).

``--json FILE``: ``{"suite": ..., "suites": [...], "courses": N, "seed": S, "reference": NAME,
"agents": [{"agent", "policy", "settings", "episodes", "success_rate", "success_rate_ci95",
"clean_rate", "clean_rate_ci95", "fall_rate", "fall_rate_ci95", "falls", "errors", "mean_lap_time",
"mean_lap_time_ci95", "lap_time_vs_expert", "lap_time_diff_vs_expert" (s, on the courses both finished),
"lap_time_diff_vs_expert_ci95", "both_finished", "by_suite", "records"}, ...], "meta": {"provenance": ...}}`` (written atomically). ``--plot FILE``: a PNG.
Bad input (an unknown agent, a model for another env or observation, an empty or unknown suite) is a
:class:`~awesomedog_gym.errors.UsageError` before any lap runs.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from awesomedog_gym.errors import UsageError
from awesomedog_gym.json_object import parse_json_object

#: What an agent may be, for error messages.
AGENT_FORMS = (
    "'expert', 'expert:gait=PATH[,fallback=FIELD[+FIELD]][,config=FILE]', 'expert:config=FILE', "
    "the path of a saved model or the name of a shipped agent"
)


@dataclass(frozen=True)
class Agent:
    """One leaderboard entry: ``name`` as typed, ``policy`` a spec of :mod:`awesomedog_gym.train.policies`,
    ``expert_config`` ExpertConfig overrides (the expert only), ``settings`` what it runs with (for the table)."""

    name: str
    policy: str
    expert_config: dict[str, Any] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)

    @property
    def is_expert(self) -> bool:
        return self.policy == "expert" or self.policy.startswith("expert:")


def _read_config_file(path: str, agent: str) -> dict[str, Any]:
    p = Path(path)
    if not p.is_file():
        raise UsageError(f"agent {agent!r}: expert config file {p} does not exist")
    return parse_json_object(p.read_text(encoding="utf-8"), f"agent {agent!r}: {p}", UsageError)


def parse_agent(text: str, expert_overrides: dict[str, Any] | None = None) -> Agent:
    """The agent ``text`` names (see the module docstring); ``expert_overrides``: ``--expert-config``, for
    the expert agents without a ``config=`` of their own. A :class:`UsageError` names a bad one."""
    from awesomedog_gym.train.metadata import read_metadata
    from awesomedog_gym.train.policies import PolicySpec, expert_config
    from awesomedog_gym.train.shipped import describe_shipped

    if text == "expert" or text.startswith("expert:"):
        opts: dict[str, str] = {}
        for part in filter(None, text[len("expert:") :].split(",")) if text != "expert" else ():
            key, eq, value = part.partition("=")
            if not eq or key not in ("gait", "fallback", "config") or key in opts:
                raise UsageError(f"agent {text!r}: expected {AGENT_FORMS}")
            opts[key] = value
        if "fallback" in opts and "gait" not in opts:
            raise UsageError(f"agent {text!r}: a fallback goes with a gait")
        overrides = _read_config_file(opts["config"], text) if "config" in opts else dict(expert_overrides or {})
        try:
            expert_config(overrides)
        except ValueError as exc:
            raise UsageError(f"agent {text!r}: {exc}") from None
        policy = "expert"
        settings: dict[str, Any] = {"expert_config": overrides}  # {}: the defaults
        if "gait" in opts:
            read_metadata(opts["gait"])  # a missing file or a non-model is named here
            policy = f"expert:gait={opts['gait']}" + (f",fallback={opts['fallback']}" if "fallback" in opts else "")
            settings["gait"] = opts["gait"] + (f" (fallback {opts['fallback']})" if "fallback" in opts else "")
        return Agent(text, policy, overrides, settings)
    try:
        spec = PolicySpec.parse(text)
    except ValueError:
        raise UsageError(f"agent {text!r} is not {AGENT_FORMS} (no such file; shipped agents: {describe_shipped()})") from None
    if spec.kind != "model":
        raise UsageError(f"agent {text!r}: a leaderboard agent is {AGENT_FORMS}")
    meta = read_metadata(spec.path) or {}
    settings = {"model": spec.path}
    for key in ("trained_by", "observation_kwargs", "observation_keys", "timesteps"):
        if key in meta:
            settings[key] = meta[key]
    return Agent(text, spec.path, {}, settings)


def check_agent_fits(agent: Agent, env_id: str, env_kwargs: dict[str, Any], track: Any) -> None:
    """Build ``agent``'s env (on ``track``) and policy once, here, so a model for another env or observation
    layout is refused with one line before any worker starts."""
    from awesomedog_gym.train.metadata import read_metadata
    from awesomedog_gym.train.policies import make_env_and_policy

    if agent.is_expert:
        return
    meta = read_metadata(agent.policy) or {}
    if meta.get("env_id") not in (None, env_id) and meta.get("task") not in ("gait", "residual"):
        raise UsageError(f"agent {agent.name!r}: the model was trained for {meta['env_id']}, not {env_id}")
    try:
        env, _ = make_env_and_policy(agent.policy, env_id, {**env_kwargs, "track": track})
    except ValueError as exc:
        raise UsageError(f"agent {agent.name!r}: {exc}") from None
    env.close()


def _course_key(record: dict[str, Any]) -> tuple[Any, ...]:
    c = record["course"]
    return (c.get("suite"), c.get("index"), record.get("episode", 0))


def laps_both_finished(records: list[dict[str, Any]], reference: list[dict[str, Any]]) -> list[tuple[float, float]]:
    """(lap time of ``records``, of ``reference``) s, for each course both finished, in course order."""
    done = {_course_key(r): r["lap_time"] for r in records if not r.get("error") and r.get("finished")}
    ref = {_course_key(r): r["lap_time"] for r in reference if not r.get("error") and r.get("finished")}
    return [(done[k], ref[k]) for k in sorted(set(done) & set(ref))]


def relative_lap_time(records: list[dict[str, Any]], reference: list[dict[str, Any]]) -> tuple[float | None, int]:
    """Mean lap time of ``records`` over the mean of ``reference``'s, on the courses both finished; and how many."""
    both = laps_both_finished(records, reference)
    if not both:
        return None, 0
    return float(np.mean([lap for lap, _ in both]) / np.mean([ref for _, ref in both])), len(both)


def paired_lap_difference(
    records: list[dict[str, Any]], reference: list[dict[str, Any]]
) -> tuple[float, list[float] | None] | None:
    """s: the mean of (this lap time - the reference's) over the courses both finished, and its 95%
    interval (:func:`~awesomedog_gym.metrics.mean_interval` of the per-course differences: the pairing
    removes the spread between courses); None when no course was finished by both."""
    from awesomedog_gym.metrics import mean_interval

    diffs = [lap - ref for lap, ref in laps_both_finished(records, reference)]
    if not diffs:
        return None
    ci = mean_interval(diffs)
    return float(np.mean(diffs)), None if ci is None else list(ci)


def agent_row(agent: Agent, records: list[dict[str, Any]], reference: list[dict[str, Any]] | None) -> dict[str, Any]:
    """One agent's entry of the JSON's ``agents`` (see the module docstring)."""
    from awesomedog_gym.train.suite_results import summarise_records

    s = summarise_records(records)
    ratio, both = relative_lap_time(records, reference) if reference is not None else (None, 0)
    paired = paired_lap_difference(records, reference) if reference is not None else None
    n = s["episodes"]
    return {
        "agent": agent.name,
        "policy": agent.policy,
        "settings": agent.settings,
        "episodes": n,
        "success_rate": s["success_rate"],
        "success_rate_ci95": s["success_rate_ci95"],
        "clean_rate": s["clean_success_rate"],
        "clean_rate_ci95": s["clean_success_rate_ci95"],
        "fall_rate": s["falls"] / n if n else None,
        "fall_rate_ci95": s["falls_ci95"],
        "falls": s["falls"],
        "errors": s["errors"],
        "mean_lap_time": s["mean_lap_time"],
        "mean_lap_time_ci95": s["mean_lap_time_ci95"],
        "lap_time_vs_expert": ratio,
        "lap_time_diff_vs_expert": None if paired is None else paired[0],
        "lap_time_diff_vs_expert_ci95": None if paired is None else paired[1],
        "both_finished": both,
        "by_suite": s["by_suite"],
        "records": records,
    }


def format_leaderboard(rows: list[dict[str, Any]], reference: str | None) -> str:
    """The table, one row per agent, and the settings each ran with."""
    name_w = max(10, *(len(r["agent"]) for r in rows))
    head = (
        f"{'agent':<{name_w}} {'episodes':>8} {'success [95% CI]':>22} {'clean':>6} {'falls':>6} "
        f"{'lap[s]':>7} {'lap vs ' + (reference or 'expert'):>{max(14, 7 + len(reference or 'expert'))}} {'both':>5} "
        f"{'lap diff[s] [95% CI]':>22}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        lo, hi = r["success_rate_ci95"]
        rate = f"{100 * r['success_rate']:.1f}% [{100 * lo:.1f}, {100 * hi:.1f}]"
        lap = f"{r['mean_lap_time']:.2f}" if r["mean_lap_time"] is not None else "-"
        rel = f"x{r['lap_time_vs_expert']:.3f}" if r["lap_time_vs_expert"] is not None else "-"
        diff, diff_ci = r.get("lap_time_diff_vs_expert"), r.get("lap_time_diff_vs_expert_ci95")
        gap = "-" if diff is None else f"{diff:+.2f}" + ("" if diff_ci is None else f" [{diff_ci[0]:+.2f}, {diff_ci[1]:+.2f}]")
        lines.append(
            f"{r['agent']:<{name_w}} {r['episodes']:>8} {rate:>22} {100 * r['clean_rate']:>5.1f}% {100 * r['fall_rate']:>5.1f}% "
            f"{lap:>7} {rel:>{max(14, 7 + len(reference or 'expert'))}} {r['both_finished']:>5} {gap:>22}"
        )
    lines.append("settings:")
    for r in rows:
        shown = {k: (v if v or k != "expert_config" else "defaults") for k, v in r["settings"].items()}
        lines.append(f"  {r['agent']}: " + ", ".join(f"{k}={v}" for k, v in shown.items()))
    return "\n".join(lines)


def plot_leaderboard(rows: list[dict[str, Any]], path: str | Path, title: str) -> Path:
    """Success rate (with its 95% interval), fall rate and lap time relative to the reference, per agent."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from awesomedog_gym.train.compare import _save_figure

    names = [r["agent"] if len(r["agent"]) < 24 else "…" + r["agent"][-22:] for r in rows]
    x = np.arange(len(rows))
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.8))
    rate = np.array([r["success_rate"] for r in rows])
    ci = np.array([r["success_rate_ci95"] for r in rows])
    errors = np.clip([rate - ci[:, 0], ci[:, 1] - rate], 0.0, None)  # a rate of 0 or 1 sits on its interval's end (rounding)
    axes[0].bar(x, rate, yerr=errors, capsize=4, color="tab:green")
    axes[0].set_title("success rate (95% CI)")
    axes[0].set_ylim(0, 1)
    axes[1].bar(x, [r["fall_rate"] for r in rows], color="tab:red")
    axes[1].set_title("fall rate")
    axes[1].set_ylim(0, 1)
    rel = [r["lap_time_vs_expert"] if r["lap_time_vs_expert"] is not None else 0.0 for r in rows]
    axes[2].bar(x, rel, color="tab:blue")
    axes[2].axhline(1.0, color="k", lw=0.8)
    axes[2].set_title("lap time / expert's (courses both finished)")
    for ax in axes:
        ax.set_xticks(x, names, rotation=20, ha="right", fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(title, fontsize=10)
    return _save_figure(fig, path)


@dataclass
class AgentRuns:
    """What :func:`run_agents` measured: one row per agent (:func:`agent_row`), the reference agent's name
    (None: no expert among them) and how many courses of each suite every agent ran."""

    rows: list[dict[str, Any]]
    reference: str | None
    courses: int


def run_agents(
    agents: list[Agent],
    suites: tuple[str, ...],
    courses: int | None,
    seed: int,
    env_id: str,
    env_kwargs: dict[str, Any],
    max_steps: int | None,
    workers: int | None,
    quiet: bool = False,
    label: str = "awesomedog compare",
) -> AgentRuns:
    """Every agent on the same courses of ``suites`` with the same seeds, one pool of ``workers`` for all
    (a progress bar on stderr unless ``quiet``); a model that does not fit the env is refused first."""
    from tqdm import tqdm

    from awesomedog_gym.suites import CourseSpec
    from awesomedog_gym.train.suite_eval import SuiteRun, run_local

    runs = [
        SuiteRun(
            suites=suites,
            courses=courses,
            seed=seed,
            policy=a.policy,
            env_id=env_id,
            env_kwargs=env_kwargs,
            expert_config=a.expert_config,
            max_steps=max_steps,
        )
        for a in agents
    ]
    first = runs[0].jobs()[0]
    for a in agents:
        check_agent_fits(a, env_id, env_kwargs, CourseSpec.from_dict(first.course).track())
    jobs, owner = [], []
    for k, run in enumerate(runs):
        for job in run.jobs():
            owner.append((k, job.index))
            jobs.append(replace(job, index=len(jobs)))
    bar = tqdm(total=len(jobs), desc="laps", unit="ep", disable=quiet, file=sys.stderr, dynamic_ncols=True, leave=False)
    try:
        records = run_local(
            jobs,
            workers=workers,
            on_record=lambda r: bar.update(1),
            report=lambda m: bar.write(f"{label}: {m}", file=sys.stderr),
        )
    finally:
        bar.close()
    per_agent: list[list[dict[str, Any]]] = [[] for _ in agents]
    for record in records:
        k, index = owner[record["job"]]
        per_agent[k].append({**record, "job": index})
    ref_k = next(
        (k for k, a in enumerate(agents) if a.name == "expert"), next((k for k, a in enumerate(agents) if a.is_expert), None)
    )
    reference = per_agent[ref_k] if ref_k is not None else None
    rows = [agent_row(a, rs, reference) for a, rs in zip(agents, per_agent)]
    return AgentRuns(rows, agents[ref_k].name if ref_k is not None else None, len(runs[0].course_indices(suites[0])))


def parse_suites(text: str) -> tuple[str, ...]:
    """``"test-easy,test-medium"`` -> the suite names; a :class:`UsageError` when it names none."""
    suites = tuple(s.strip() for s in text.split(",") if s.strip())
    if not suites:
        raise UsageError("--suite: no suite named (e.g. --suite test-easy)")
    return suites


def leaderboard_main(args: argparse.Namespace) -> int:
    """``awesomedog compare --suite ...`` (see the module docstring)."""
    from awesomedog_gym.env_keywords import check_env_kwargs
    from awesomedog_gym.provenance import write_result_json
    from awesomedog_gym.train.suite_cli import PARKOUR_ENV_IDS

    suites = parse_suites(args.suite)
    if args.env not in PARKOUR_ENV_IDS:
        raise UsageError(f"--env {args.env}: the leaderboard runs laps on {' or '.join(PARKOUR_ENV_IDS)}")
    if args.runs:
        raise UsageError("--runs draws training curves: it goes without --suite")
    env_kwargs = parse_json_object(args.env_kwargs, "--env-kwargs", UsageError) if args.env_kwargs else {}
    check_env_kwargs(args.env, env_kwargs)
    overrides = parse_json_object(args.expert_config, "--expert-config", UsageError) if args.expert_config else {}
    agents = [parse_agent(a, overrides) for a in args.policies]
    measured = run_agents(agents, suites, args.courses, args.seed, args.env, env_kwargs, args.max_steps, args.workers, args.quiet)
    rows, ref_name, n_courses = measured.rows, measured.reference, measured.courses
    print(f"{args.env} on {', '.join(suites)}: {n_courses} courses each, seeds {args.seed} + course index, same for every agent")
    print(format_leaderboard(rows, ref_name))
    if args.json:
        payload = {
            "suite": ",".join(suites),
            "suites": list(suites),
            "courses": n_courses,
            "seed": args.seed,
            "env": args.env,
            "env_kwargs": env_kwargs,
            "max_steps": args.max_steps,
            "reference": ref_name,
            "agents": rows,
        }
        print(f"wrote {write_result_json(args.json, payload)}")
    if args.plot:
        print(f"wrote {plot_leaderboard(rows, args.plot, f'{args.env} on {args.suite}, {n_courses} courses')}")
    return 0
