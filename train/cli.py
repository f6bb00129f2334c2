"""The ``train``, ``compare`` and ``tune`` verbs of the ``awesomedog`` command line.

``awesomedog_gym.cli.build_parser`` calls :func:`add_train_parser`,
:func:`add_compare_parser` and :func:`add_tune_parser`; the heavy imports (torch, stable-baselines3) happen only when
a verb runs.
"""

from __future__ import annotations

import argparse

from awesomedog_gym.cli_args import COUNT, COUNT_OR_ZERO, SEED, existing_dir, number, output_dir, output_file
from awesomedog_gym.train.parkour_trainer import PARKOUR_ALGOS  # light, as the trainer below
from awesomedog_gym.train.trainer import VEC_KINDS  # light: the trainer imports torch and SB3 only when it trains

GAIT_ALGOS = ("ppo", "sac")


def cmd_train(args: argparse.Namespace) -> int:
    from awesomedog_gym.errors import UsageError

    if args.seeds is not None:
        return _sweep(args)
    if args.ray_address is not None:
        raise UsageError("--ray-address goes with --seeds")
    out = args.out or f"runs/{args.task}_{args.algo}_s{args.seed}"
    if args.task == "parkour":
        if args.algo not in PARKOUR_ALGOS:
            raise UsageError(f"--algo {args.algo}: the parkour trains with {', '.join(PARKOUR_ALGOS)}")
        if args.stop_at_steps is not None or args.no_eval:
            raise UsageError("--stop-at-steps and --no-eval go with the gait tasks")
        from awesomedog_gym.train.parkour_trainer import train_parkour

        train_parkour(
            args.algo,
            timesteps=args.timesteps,
            seed=args.seed,
            n_envs=args.n_envs,
            out=out,
            config=args.config,
            vec=args.vec,
            progress_bar=not args.quiet,
            max_minutes=args.max_minutes,
            torch_threads=args.torch_threads,
            eval_freq=args.eval_freq,
        )
        return 0
    if args.algo not in GAIT_ALGOS:
        raise UsageError(
            f"--algo {args.algo}: a {args.task} trains with {', '.join(GAIT_ALGOS)} (bc and dagger: the parkour task)"
        )
    from awesomedog_gym.train.trainer import train

    train(
        args.task,
        algo=args.algo,
        timesteps=args.timesteps,
        seed=args.seed,
        n_envs=args.n_envs,
        out=out,
        config=args.config,
        vec=args.vec,
        progress_bar=not args.quiet,
        max_minutes=args.max_minutes,
        final_eval=not args.no_eval,
        eval_freq=args.eval_freq,
        torch_threads=args.torch_threads,
        stop_at_steps=args.stop_at_steps,
    )
    return 0


def _sweep(args: argparse.Namespace) -> int:
    """``--seeds``: the same run for each seed, as Ray tasks (:mod:`awesomedog_gym.train.sweep`)."""
    from awesomedog_gym.errors import UsageError
    from awesomedog_gym.train.sweep import format_sweep, parse_seeds, run_sweep

    seeds = parse_seeds(args.seeds)
    if args.task == "parkour":
        if args.algo not in PARKOUR_ALGOS:
            raise UsageError(f"--algo {args.algo}: the parkour trains with {', '.join(PARKOUR_ALGOS)}")
        from awesomedog_gym.train.parkour_trainer import load_parkour_config

        load_parkour_config(args.algo, args.config)  # a bad config is refused here, not in every trial
        kwargs = {"timesteps": args.timesteps, "n_envs": args.n_envs, "config": args.config, "vec": args.vec,
                  "max_minutes": args.max_minutes, "eval_freq": args.eval_freq}  # fmt: skip
    else:
        if args.algo not in GAIT_ALGOS:
            raise UsageError(f"--algo {args.algo}: a {args.task} trains with {', '.join(GAIT_ALGOS)}")
        from awesomedog_gym.train.trainer import load_config

        load_config(args.task, args.algo, args.config)
        kwargs = {"timesteps": args.timesteps, "n_envs": args.n_envs, "config": args.config, "vec": args.vec,
                  "max_minutes": args.max_minutes, "final_eval": not args.no_eval, "eval_freq": args.eval_freq,
                  "stop_at_steps": args.stop_at_steps}  # fmt: skip
    out = args.out or f"runs/{args.task}_{args.algo}_sweep"
    rows = run_sweep(args.task, args.algo, seeds, out, kwargs, address=args.ray_address, quiet=args.quiet)
    print(format_sweep(rows))
    print(f"wrote {out}/sweep.json")
    return 0 if all("error" not in r for r in rows) else 1


def add_train_parser(subparsers) -> argparse.ArgumentParser:
    t = subparsers.add_parser(
        "train",
        help="train a gait or a residual (Walk-v0), or a parkour agent (PPO, BC, DAgger on generated courses)",
        description="gait/residual: train on AwesomeDog/Walk-v0 and write TensorBoard logs, evaluations, checkpoints, the "
        "final model (with its gait metadata) and evaluation.json (speed-tracking error vs the scripted gait, same seeds) "
        "to --out. parkour: PPO with the privileged scan, or BC/DAgger of the expert into a depth student, on generated "
        "courses (awesomedog_gym.train.parkour_trainer); compare the result with `awesomedog compare --suite`.",
    )
    t.add_argument(
        "task",
        choices=["gait", "residual", "parkour"],
        help="gait: joint targets from scratch; residual: offsets on the scripted gait; parkour: the lap itself",
    )
    t.add_argument(
        "--algo", choices=[*GAIT_ALGOS, *PARKOUR_ALGOS[1:]], default="ppo", help="gaits: ppo, sac; parkour: ppo, bc, dagger"
    )
    t.add_argument(
        "--timesteps", type=COUNT, default=None, help="env steps to train (default: the config's timesteps, else 200000)"
    )
    t.add_argument("--seed", type=SEED, default=0)
    t.add_argument(
        "--seeds",
        default=None,
        metavar="S,S,...",
        help="a sweep: the same run for each seed, as Ray tasks (local Ray, or --ray-address), into --out/seed<S>, one table",
    )
    t.add_argument("--ray-address", default=None, metavar="ADDR", help="with --seeds: the Ray cluster to run the trials on")
    t.add_argument("--n-envs", type=COUNT, default=None, help="training envs (default: the config's n_envs, else 2)")
    t.add_argument(
        "--vec",
        choices=VEC_KINDS,
        default=None,
        help="dummy: all envs in this process; subproc: a process per env (SB3 SubprocVecEnv); "
        "chunked: the envs split over a process per usable core (default: the config's vec, else dummy)",
    )
    t.add_argument("--out", type=output_dir, default=None, help="run directory (default runs/<task>_<algo>_s<seed>)")
    t.add_argument("--config", default=None, help="JSON config (default: the packaged train/configs/<task>_<algo>.json)")
    t.add_argument("--max-minutes", type=number(0, above=True), default=None, help="stop training after this much wall time")
    t.add_argument(
        "--stop-at-steps",
        type=COUNT,
        default=None,
        metavar="STEPS",
        help="stop after STEPS env steps, the learning-rate schedule still over --timesteps: rebuilds a run that "
        "--max-minutes stopped (STEPS = the timesteps its model.zip metadata or evaluation.json records)",
    )
    t.add_argument(
        "--eval-freq", type=COUNT, default=None, help="env steps between periodic evaluations (default from the config)"
    )
    t.add_argument("--torch-threads", type=COUNT, default=1)
    t.add_argument("--no-eval", action="store_true", help="skip the final comparison with the scripted gait")
    t.add_argument("--quiet", action="store_true", help="no progress bar")
    t.set_defaults(func=cmd_train)
    return t


def cmd_compare(args: argparse.Namespace) -> int:
    from awesomedog_gym.train.compare import compare_main

    return compare_main(args)


def add_compare_parser(subparsers) -> argparse.ArgumentParser:
    c = subparsers.add_parser(
        "compare",
        help="evaluate several policies on the same seeds and print one table (with --suite: the leaderboard)",
        description="POLICY: 'expert', 'expert:gait=PATH' (the expert driving a learned/residual gait), 'scripted' "
        "(Walk-v0: the scripted gait), the path of a saved SB3 model or a shipped agent's name. On AwesomeDog/Walk-v0 "
        "the table has the command-tracking errors; on the parkour envs finished / lap time / cones hit / falls. "
        "With --suite: the leaderboard (agents also 'expert:config=FILE', 'expert:gait=PATH,config=FILE'), every agent "
        "on the same courses and seeds: success, clean laps, falls, lap time and lap time relative to the expert.",
    )
    c.add_argument("policies", nargs="+", metavar="POLICY")
    g = c.add_argument_group(
        "leaderboard", "with --suite: every agent on the same courses and seeds, in parallel (awesomedog_gym.train.leaderboard)"
    )
    g.add_argument(
        "--suite", default=None, metavar="NAME[,NAME...]", help="suites of courses (e.g. test-easy) instead of --track"
    )
    g.add_argument(
        "--courses", type=COUNT, default=None, metavar="N", help="the first N courses of each suite (default: 100, or all)"
    )
    g.add_argument("--workers", type=COUNT, default=None, metavar="N", help="worker processes (default: the usable cores)")
    c.add_argument("--env", default="AwesomeDog/Parkour-v0", help="env id (AwesomeDog/Walk-v0 for gaits)")
    c.add_argument("--track", default="course", help="parkour envs: track name or path")
    c.add_argument("--terrain", default="flat", help="Walk-v0: flat, steps, slopes or mix")
    c.add_argument("--episodes", type=COUNT, default=3)
    c.add_argument("--seed", type=SEED, default=0)
    c.add_argument("--env-kwargs", default=None, help="JSON object of env keywords (e.g. '{\"depth\": false}')")
    c.add_argument("--max-steps", type=COUNT, default=None, help="cap each episode at this many steps")
    c.add_argument(
        "--expert-config",
        default=None,
        metavar="JSON",
        help="parkour envs: ExpertConfig field overrides for every expert policy, as for awesomedog evaluate",
    )
    c.add_argument(
        "--plot", type=output_file, default=None, help="write a bar chart PNG here (and <stem>_curves.png from --runs)"
    )
    c.add_argument(
        "--runs", nargs="*", type=existing_dir, default=[], help="training run directories to draw learning curves from"
    )
    c.add_argument("--json", type=output_file, default=None, help="write all results as JSON")
    c.add_argument("--quiet", action="store_true")
    c.set_defaults(func=cmd_compare)
    return c


def cmd_tune(args: argparse.Namespace) -> int:
    from awesomedog_gym.train.settings_tuning import tune_main

    return tune_main(args)


def add_tune_parser(subparsers) -> argparse.ArgumentParser:
    from awesomedog_gym.train.settings_tuning import DEFAULT_CANDIDATES, LAP_LIMIT_S

    t = subparsers.add_parser(
        "tune",
        help="the expert settings for a gait: each candidate on training courses, the lowest clean-lap cost wins",
        description="GAIT: 'scripted' or the path of a saved gait (awesomedog train gait/residual). Every candidate "
        "(ExpertConfig overrides) drives it on the same train-* courses and seeds; a lap finished without a cone "
        f"costs its lap time, any other the {LAP_LIMIT_S:.0f} s lap limit; the lowest mean cost wins "
        "(awesomedog_gym.train.settings_tuning).",
    )
    t.add_argument("gait", metavar="GAIT")
    t.add_argument(
        "--gait-fallback",
        default=None,
        metavar="FIELD[+FIELD]",
        help="a residual walks the scripted gait alone outside its training range of these command fields (e.g. amplitude)",
    )
    t.add_argument(
        "--candidates",
        default=str(DEFAULT_CANDIDATES),
        metavar="FILE",
        help="the candidate settings (default: the package's set)",
    )
    t.add_argument("--suite", default="train-medium", metavar="NAME[,NAME...]", help="train-* suites to tune on")
    t.add_argument("--courses", type=COUNT, default=40, metavar="N", help="the first N courses of each suite")
    t.add_argument("--seed", type=SEED, default=0)
    t.add_argument("--workers", type=COUNT, default=None, metavar="N", help="worker processes (default: the usable cores)")
    t.add_argument("--max-steps", type=COUNT, default=None, help="cap each lap at this many steps (a capped lap costs the limit)")
    t.add_argument(
        "--max-extra-falls",
        type=COUNT_OR_ZERO,
        default=None,
        metavar="N",
        help="choose only among candidates that fall at most N times more than the first (the defaults) on each suite "
        "(default: no such guard)",
    )
    t.add_argument("--json", type=output_file, default=None, help="write every candidate's laps and the choice as JSON")
    t.add_argument("--plot", type=output_file, default=None, help="write a PNG of the candidates' costs and rates")
    t.add_argument("--write-config", type=output_file, default=None, metavar="FILE", help="write the chosen overrides here")
    t.add_argument("--quiet", action="store_true")
    t.set_defaults(func=cmd_tune)
    return t
