"""``awesomedog compare POLICY...``: several policies on the same seeds, one table, optional plots.

Policy specs:

- ``expert``: the classical stack, parkour envs (every parkour spec is built by
  :func:`awesomedog_gym.train.policies.make_env_and_policy`);
- ``expert:gait=PATH``: the expert driving a learned or residual gait saved at PATH;
  ``expert:gait=PATH,fallback=amplitude`` (fields joined by ``+``): a residual that walks the
  scripted gait alone outside its training range of those command fields
  (:class:`~awesomedog_gym.train.gaits.ResidualGait`);
- ``scripted``: on Walk-v0, the scripted gait (residual mode, zero action); on Parkour-v0
  a constant forward command (speed 1, turn 0, amplitude 1), a reference that needs no
  planner;
- a path: a saved stable-baselines3 model. On Walk-v0 it runs in the mode its metadata
  names (gait or residual); elsewhere it must fit the env's spaces.

On ``AwesomeDog/Walk-v0`` the commands and terrain settings come from ``--env-kwargs``,
else from the first saved model's metadata, else Walk-v0's defaults, with ``--terrain``
on top; every policy sees the same seeds, hence the same commands and terrain, and each saved
model runs with its own clock and action scale (``phase_period``, ``residual_scale``,
``action_scale`` from its metadata, as :class:`~awesomedog_gym.train.gaits.ResidualGait` does). The table
has finished, lap time, cones hit, falls and, where it applies, the command-tracking
errors (``speed err`` m/s, ``yaw err`` rad/s; see :mod:`awesomedog_gym.train.evaluate`).
``--plot out.png`` writes a bar chart; with ``--runs DIR...`` also ``out_curves.png``:
learning curves from each run's ``eval/evaluations.npz``, ``monitor/*.monitor.csv`` and
the TensorBoard ``walk/speed_error`` scalars.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path
from typing import Any

import numpy as np

from awesomedog_gym.json_object import parse_json_object

WALK_ID = "AwesomeDog/Walk-v0"


def _is_model_path(spec: str) -> bool:
    p = Path(spec)
    return p.exists() or p.with_name(p.name + ".zip").exists() or spec.endswith(".zip")


def _walk_base_kwargs(specs: list[str], override: dict[str, Any] | None) -> dict[str, Any]:
    if override is not None:
        return dict(override)
    from awesomedog_gym.train.metadata import ModelFileError, read_metadata

    for spec in specs:
        if _is_model_path(spec):
            try:
                meta = read_metadata(spec)
            except ModelFileError:
                continue  # the error is reported when the spec itself is loaded
            if meta and meta.get("env_id") == WALK_ID:
                return {k: v for k, v in meta.get("env_kwargs", {}).items() if k != "residual"}
    return {}


def model_walk_kwargs(meta: dict[str, Any], path: Path | None = None) -> dict[str, Any]:
    """The Walk-v0 keywords a saved gait model's observation and action mean, whatever else the env
    is given: the clock it was trained with, the radians per unit of its action, whether it feels its
    feet, reads a height scan or its period-mean yaw rate and, for a residual, the scripted gait as configured at training time (its base)."""
    from awesomedog_gym.envs.walk import observed_options

    kw = {k: meta[k] for k in ("phase_period", "residual_scale", "action_scale") if k in meta}
    kw.update(observed_options(meta.get("observation_layout", [])))
    if meta.get("task") == "residual":
        from awesomedog_gym.train.gaits import base_gait_from_meta

        kw["gait"] = base_gait_from_meta(meta, path)
    return kw


def evaluate_walk_specs(
    specs: list[str],
    terrain: str,
    episodes: int,
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
    max_steps: int | None = None,
    quiet: bool = True,
) -> list[dict[str, Any]]:
    """Each Walk-v0 policy spec on the same seeds: ``[{"policy", "summary", "episodes"}]``."""
    import gymnasium as gym

    from awesomedog_gym.train.evaluate import run_walk_episode, sb3_predictor, summarise_walk, zero_policy
    from awesomedog_gym.train.metadata import ModelFileError, load_sb3_model

    base = {**_walk_base_kwargs(specs, env_kwargs), "terrain": terrain}
    seeds = list(range(seed, seed + episodes))
    rows = []
    for spec in specs:
        extra: dict[str, Any] = {}
        if spec == "scripted":
            residual, predict = True, zero_policy
        elif spec.startswith("expert"):
            raise ValueError(
                f"policy {spec!r}: the expert drives the parkour envs, not {WALK_ID} (compare gaits there as saved models or 'scripted')"
            )
        elif _is_model_path(spec):
            model, meta, p = load_sb3_model(spec)
            if not meta or meta.get("task") not in ("gait", "residual"):
                raise ModelFileError(
                    f"model file {p} is not a Walk-v0 gait model (no gait metadata); compare it on the env it was trained for"
                )
            residual, predict = meta["task"] == "residual", sb3_predictor(model)
            extra = model_walk_kwargs(meta, p)
        else:
            raise ValueError(f"policy {spec!r} is neither 'scripted', 'expert[:gait=PATH]' nor the path of a saved model")
        kw = {**base, **extra, "residual": residual}
        env = gym.make(WALK_ID, **kw, **({"max_episode_steps": max_steps} if max_steps else {}))
        if spec != "scripted":
            from awesomedog_gym.train.metadata import describe_space, spaces_match

            if not spaces_match(model.observation_space, env.observation_space):
                raise ModelFileError(
                    f"model file {spec} takes {describe_space(model.observation_space)}, "
                    f"Walk-v0 gives {describe_space(env.observation_space)}"
                )
        eps = []
        for s in seeds:
            eps.append(run_walk_episode(env, predict, s))
            if not quiet:
                print(f"  {spec}: seed {s} speed error {eps[-1]['speed_error']:.4f}", file=sys.stderr)
        env.close()
        rows.append({"policy": spec, "summary": summarise_walk(eps), "episodes": eps})
    return rows


def evaluate_parkour_specs(
    specs: list[str],
    env_id: str,
    track: str,
    episodes: int,
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
    max_steps: int | None = None,
    quiet: bool = True,
    expert_config: Any = None,
) -> list[dict[str, Any]]:
    """Each parkour policy spec on the same seeds (lap metrics of :mod:`awesomedog_gym.metrics`);
    ``expert_config`` (an ExpertConfig, None: the defaults) for every ``expert`` spec."""
    from awesomedog_gym.metrics import run_episode, summarise
    from awesomedog_gym.train.policies import make_env_and_policy

    rows = []
    for spec in specs:
        env, policy = make_env_and_policy(
            spec,
            env_id,
            {"track": track, **(env_kwargs or {})},
            expert_config=expert_config if spec.startswith("expert") else None,
            max_steps=max_steps,
        )
        results = []
        for i in range(episodes):
            results.append(run_episode(env, policy, seed=seed + i))
            if not quiet:
                r = results[-1]
                print(
                    f"  {spec}: seed {seed + i} finished {r.finished} lap {r.lap_time:.1f} s progress {r.progress:.1f} m",
                    file=sys.stderr,
                )
        env.close()
        rows.append({"policy": spec, "summary": summarise(results), "episodes": [r.to_dict() for r in results]})
    return rows


def check_specs(specs: list[str], walk: bool) -> None:
    """Refuse a malformed spec, or one naming a file that is not a model archive, before anything is evaluated
    (a typo in the last spec then costs no laps of the first ones)."""
    from awesomedog_gym.train.policies import check_policy_spec

    for spec in specs:
        if walk and (spec == "expert" or spec.startswith("expert:")):
            raise ValueError(
                f"policy {spec!r}: the expert drives the parkour envs, not {WALK_ID} "
                "(compare gaits there as saved models or 'scripted')"
            )
        check_policy_spec(spec)


def format_compare_table(rows: list[dict[str, Any]], walk: bool) -> str:
    """One row per policy."""
    name_w = max(12, *(len(r["policy"]) for r in rows))
    if walk:
        head = f"{'policy':<{name_w}} {'episodes':>8} {'finished':>8} {'lap[s]':>7} {'cones':>5} {'falls':>5} {'speed err':>9} {'cycle err':>9} {'yaw err':>8} {'yaw cycle':>9} {'return':>7}"
        lines = [head, "-" * len(head)]
        for r in rows:
            s = r["summary"]
            lines.append(
                f"{r['policy']:<{name_w}} {s['episodes']:>8} {'-':>8} {'-':>7} {'-':>5} {s['falls']:>5} "
                f"{s['speed_error']:>9.4f} {s['speed_error_cycle']:>9.4f} {s['yaw_rate_error']:>8.4f} {s['yaw_rate_error_cycle']:>9.4f} {s['mean_return']:>7.1f}"
            )
        return "\n".join(lines)
    head = f"{'policy':<{name_w}} {'episodes':>8} {'finished':>8} {'lap[s]':>7} {'cones':>5} {'falls':>5} {'progress[m]':>11} {'speed err':>9}"
    lines = [head, "-" * len(head)]
    for r in rows:
        s = r["summary"]
        lap = f"{s['mean_lap_time']:.1f}" if s.get("mean_lap_time") is not None else "-"
        prog = np.mean([e["progress"] for e in r["episodes"]]) if r["episodes"] else float("nan")
        lines.append(
            f"{r['policy']:<{name_w}} {s['episodes']:>8} {s['finished']:>8} {lap:>7} {s['mean_cones_hit']:>5.1f} {s['falls']:>5} {prog:>11.2f} {'-':>9}"
        )
    return "\n".join(lines)


# ----------------------------------------------------------------------------- plots
def _save_figure(fig: Any, path: str | Path) -> Path:
    """Lay out, write (parent folders created) and close a matplotlib figure."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_bars(rows: list[dict[str, Any]], walk: bool, path: str | Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [r["policy"] if len(r["policy"]) < 28 else "…" + r["policy"][-26:] for r in rows]
    if walk:
        panels = [
            ("speed error [m/s]", [r["summary"]["speed_error"] for r in rows]),
            ("yaw-rate error [rad/s]", [r["summary"]["yaw_rate_error"] for r in rows]),
            ("falls", [r["summary"]["falls"] for r in rows]),
        ]
    else:
        panels = [
            ("progress [m]", [float(np.mean([e["progress"] for e in r["episodes"]])) for r in rows]),
            ("finished", [r["summary"]["finished"] for r in rows]),
            ("mean cones hit", [r["summary"]["mean_cones_hit"] for r in rows]),
        ]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.6))
    for ax, (label, values) in zip(axes, panels):
        ax.bar(range(len(values)), values, color="tab:blue")
        ax.set_xticks(range(len(values)), names, rotation=20, ha="right", fontsize=8)
        ax.set_title(label)
        ax.grid(axis="y", alpha=0.3)
    return _save_figure(fig, path)


def learning_curves(run_dir: str | Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Curves of a training run: ``eval_return`` (evaluations.npz), ``train_return`` (monitor CSVs,
    against cumulative env steps), ``speed_error`` (TensorBoard ``walk/speed_error``)."""
    run = Path(run_dir)
    if not run.is_dir():
        raise ValueError(f"training run directory {run} does not exist")
    curves: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    npz = run / "eval" / "evaluations.npz"
    if npz.is_file():
        with np.load(npz) as d:
            curves["eval_return"] = (d["timesteps"].astype(float), d["results"].mean(axis=1))
    lengths, rewards, times = [], [], []
    for f in sorted((run / "monitor").glob("*.monitor.csv")):
        with f.open() as fh:
            fh.readline()  # the JSON header line
            for row in csv.DictReader(fh):
                rewards.append(float(row["r"]))
                lengths.append(int(row["l"]))
                times.append(float(row["t"]))
    if rewards:
        order = np.argsort(times)
        steps = np.cumsum(np.array(lengths)[order]).astype(float)
        curves["train_return"] = (steps, np.array(rewards)[order])
    tb = run / "tb"
    if tb.is_dir():
        try:
            from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
        except ImportError:  # tensorboard is optional
            EventAccumulator = None
        if EventAccumulator is not None:
            for events in sorted(tb.glob("*/events.out.tfevents.*")):
                acc = EventAccumulator(str(events))
                acc.Reload()
                if "walk/speed_error" in acc.Tags().get("scalars", []):
                    sc = acc.Scalars("walk/speed_error")
                    curves["speed_error"] = (np.array([s.step for s in sc], float), np.array([s.value for s in sc]))
    return curves


def plot_curves(run_dirs: list[str], path: str | Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = [
        ("eval_return", "eval return (deterministic)"),
        ("train_return", "training episode return, running mean"),
        ("speed_error", "rollout speed error [m/s], running mean"),
    ]
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.8))
    for run in run_dirs:
        curves = learning_curves(run)
        for ax, (key, _title) in zip(axes, keys):
            if key in curves:
                x, y = curves[key]
                if key in ("train_return", "speed_error") and len(y) > 20:
                    k = max(1, len(y) // 50)
                    y = np.convolve(y, np.ones(k) / k, mode="valid")  # running mean over k episodes / rollouts
                    x = x[k - 1 :]
                ax.plot(x, y, label=Path(run).name)
    for ax, (_, title) in zip(axes, keys):
        ax.set_title(title)
        ax.set_xlabel("env steps")
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend(fontsize=7)
    return _save_figure(fig, path)


# ----------------------------------------------------------------------------- CLI
def compare_main(args: argparse.Namespace) -> int:
    """The ``compare`` verb; bad input raises a ``ValueError`` naming it (``awesomedog_gym.cli.main`` prints it as one line)."""
    from awesomedog_gym.env_keywords import check_env_kwargs
    from awesomedog_gym.errors import UsageError

    if getattr(args, "suite", None) is not None:  # the leaderboard: agents over suites of courses
        from awesomedog_gym.train.leaderboard import leaderboard_main

        return leaderboard_main(args)
    if getattr(args, "courses", None) is not None or getattr(args, "workers", None) is not None:
        raise UsageError("--courses and --workers go with --suite")
    env_kwargs, expert_overrides = None, {}
    if getattr(args, "env_kwargs", None):
        env_kwargs = parse_json_object(args.env_kwargs, "--env-kwargs", UsageError)
    check_env_kwargs(args.env, env_kwargs or {})
    if getattr(args, "expert_config", None):
        expert_overrides = parse_json_object(args.expert_config, "--expert-config", UsageError)
    walk = args.env == WALK_ID
    check_specs(args.policies, walk)
    if walk:
        rows = evaluate_walk_specs(args.policies, args.terrain, args.episodes, args.seed, env_kwargs, args.max_steps, args.quiet)
    else:
        config = None
        if expert_overrides:
            from awesomedog_gym.experts.expert_policy import ExpertConfig

            config = ExpertConfig().with_overrides(expert_overrides)
        rows = evaluate_parkour_specs(
            args.policies, args.env, args.track, args.episodes, args.seed, env_kwargs, args.max_steps, args.quiet, config
        )
    where = f"{args.env} terrain={args.terrain}" if walk else f"{args.env} track={args.track}"
    print(f"{where}, seeds {args.seed}..{args.seed + args.episodes - 1}")
    print(format_compare_table(rows, walk))
    if args.json:
        from awesomedog_gym.provenance import write_result_json

        payload = {
            "env": args.env,
            "terrain": args.terrain,
            "track": args.track,
            "seed": args.seed,
            "expert_config": expert_overrides,
            "rows": rows,
        }
        print(f"wrote {write_result_json(args.json, payload)}")  # meta.provenance: versions, commit, command, date, machine
    if args.plot:
        print(f"wrote {plot_bars(rows, walk, args.plot)}")
        if args.runs:
            p = Path(args.plot)
            print(f"wrote {plot_curves(args.runs, p.with_name(p.stem + '_curves.png'))}")
    return 0
