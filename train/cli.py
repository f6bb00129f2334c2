"""The ``train`` and ``compare`` verbs of the ``awesomedog`` command line.

``awesomedog_gym.cli.build_parser`` calls :func:`add_train_parser` and
:func:`add_compare_parser`; the heavy imports (torch, stable-baselines3) happen only when
a verb runs.
"""

from __future__ import annotations

import argparse

from awesomedog_gym.cli_args import COUNT, SEED, existing_dir, number, output_dir, output_file
from awesomedog_gym.train.trainer import VEC_KINDS  # light: the trainer imports torch and SB3 only when it trains


def cmd_train(args: argparse.Namespace) -> int:
    from awesomedog_gym.train.trainer import train

    out = args.out or f"runs/{args.task}_{args.algo}_s{args.seed}"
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


def add_train_parser(subparsers) -> argparse.ArgumentParser:
    t = subparsers.add_parser(
        "train",
        help="train a learned gait or a residual on the scripted gait (stable-baselines3, Walk-v0)",
        description="Train on AwesomeDog/Walk-v0 and write TensorBoard logs, evaluations, checkpoints, the final model "
        "(with its gait metadata) and evaluation.json (speed-tracking error vs the scripted gait, same seeds) to --out.",
    )
    t.add_argument(
        "task", choices=["gait", "residual"], help="gait: joint targets from scratch; residual: offsets on the scripted gait"
    )
    t.add_argument("--algo", choices=["ppo", "sac"], default="ppo")
    t.add_argument(
        "--timesteps", type=COUNT, default=None, help="env steps to train (default: the config's timesteps, else 200000)"
    )
    t.add_argument("--seed", type=SEED, default=0)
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
        help="evaluate several policies on the same seeds and print one table",
        description="POLICY: 'expert', 'expert:gait=PATH' (the expert driving a learned/residual gait), 'scripted' "
        "(Walk-v0: the scripted gait), or the path of a saved SB3 model. On AwesomeDog/Walk-v0 the table "
        "has the command-tracking errors; on the parkour envs finished / lap time / cones hit / falls.",
    )
    c.add_argument("policies", nargs="+", metavar="POLICY")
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
