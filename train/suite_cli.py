"""``awesomedog evaluate --suite NAME[,NAME...]``: a policy over the courses of suites, in parallel.

::

    awesomedog evaluate --suite test-medium --courses 100 --workers 2 --json out.json
    awesomedog evaluate --suite test-easy,test-medium --ray-address ray://head:10001 --json out.json
    awesomedog evaluate --suite test-medium --courses 100 --resume out.json   # after an interruption
    awesomedog evaluate --suite test-medium --course-index 3 --seed 0         # replay one course
    awesomedog evaluate --suite test-medium --course-index 3 --seed 0 --rerun lap.rrd   # ... into a Rerun recording

Episode seeds: ``--seed`` + course index (+ episode number x 100000 with several episodes per
course, :func:`~awesomedog_gym.train.suite_eval.episode_seed`), so ``--course-index I`` with the
same ``--seed`` replays course I's record (with ``--rerun FILE`` / ``--rerun-serve``: in this process, recorded
for Rerun, docs/rerun.md). The JSON (``--json``) is rewritten after every record
(:mod:`~awesomedog_gym.train.suite_results`); ``--resume FILE`` checks that FILE came from the same
run configuration and runs only its missing jobs, into FILE unless ``--json`` names another.
Bad input: one line on stderr, exit code 2 (:mod:`awesomedog_gym.errors`).
"""

from __future__ import annotations

import argparse
import math
import shlex
import sys
from typing import Any

from awesomedog_gym.cli_args import COUNT, SEED
from awesomedog_gym.errors import UsageError
from awesomedog_gym.json_object import parse_json_object

DEFAULT_ENV_ID = "AwesomeDog/Parkour-v0"
#: The envs with a course (a suite evaluation runs laps).
PARKOUR_ENV_IDS = ("AwesomeDog/Parkour-v0", "AwesomeDog/ParkourJoint-v0")
#: Exit code of a run stopped by Ctrl-C (128 + SIGINT, as a shell reports it).
EXIT_INTERRUPTED = 130


def add_suite_arguments(parser: argparse.ArgumentParser) -> None:
    """The suite options of ``awesomedog evaluate`` (the other options keep their meaning)."""
    g = parser.add_argument_group(
        "suite evaluation", "with --suite: courses of suites, in parallel (awesomedog_gym.train.suite_cli)"
    )
    g.add_argument(
        "--suite",
        default=None,
        metavar="NAME[,NAME...]",
        help="evaluate on these suites (course, train-<level>, test-<level>) instead of --track",
    )
    g.add_argument(
        "--courses",
        type=COUNT,
        default=None,
        metavar="N",
        help="the first N courses of each suite (default: 100, or the whole suite if smaller)",
    )
    g.add_argument("--course-index", type=SEED, default=None, metavar="I", help="only course I of each suite (a replay)")
    g.add_argument(
        "--episodes-per-course",
        type=COUNT,
        default=1,
        metavar="K",
        help="episodes on each course; episode e of course i has seed --seed + i + e * 100000",
    )
    g.add_argument("--workers", type=COUNT, default=None, metavar="N", help="worker processes (default: the usable cores)")
    g.add_argument(
        "--max-steps",
        type=COUNT,
        default=None,
        metavar="STEPS",
        help="cap each episode at STEPS control steps (with or without --suite)",
    )
    g.add_argument(
        "--resume",
        default=None,
        metavar="FILE",
        help="run only the jobs missing from FILE (the --json of an interrupted run with the same options)",
    )
    g.add_argument("--ray", action="store_true", help="one Ray task per job on a local Ray (needs the 'distributed' extra)")
    g.add_argument("--ray-address", default=None, metavar="ADDR", help="one Ray task per job on the Ray cluster at ADDR")


#: The options that only a suite evaluation reads, with the value each has when not given.
SUITE_ONLY_OPTIONS = {
    "courses": ("--courses", None),
    "course_index": ("--course-index", None),
    "episodes_per_course": ("--episodes-per-course", 1),
    "workers": ("--workers", None),
    "resume": ("--resume", None),
    "ray": ("--ray", False),
    "ray_address": ("--ray-address", None),
}


def check_no_suite_options(args: argparse.Namespace) -> None:
    """Without ``--suite``, refuse the options only a suite evaluation reads (they would be ignored)."""
    given = [flag for name, (flag, unset) in SUITE_ONLY_OPTIONS.items() if getattr(args, name, unset) != unset]
    if given:
        raise UsageError(f"{', '.join(given)} {'goes' if len(given) == 1 else 'go'} with --suite (a suite evaluation)")


def build_run(args: argparse.Namespace) -> Any:
    """The :class:`~awesomedog_gym.train.suite_eval.SuiteRun` the options describe (checked)."""
    from awesomedog_gym.train.policies import check_policy_spec, expert_config
    from awesomedog_gym.train.suite_eval import SuiteRun

    if getattr(args, "video", None) or getattr(args, "plot", None):
        raise UsageError("--video and --plot go without --suite (they draw one lap)")
    if args.env not in PARKOUR_ENV_IDS:
        raise UsageError(f"--env {args.env}: a suite evaluation runs laps on {' or '.join(PARKOUR_ENV_IDS)}")
    try:
        policy = check_policy_spec(args.policy)
    except ValueError as exc:
        raise UsageError(f"--policy: {exc}") from None
    if policy.kind != "expert" and (args.gait is not None or args.expert_config is not None or args.gait_fallback):
        raise UsageError("--gait, --gait-fallback and --expert-config go with --policy expert")
    overrides: dict[str, Any] = {}
    if args.expert_config is not None:
        overrides = parse_json_object(args.expert_config, "--expert-config", UsageError)
    if policy.kind == "expert":
        expert_config(overrides)  # a bad field is refused here, not in every worker
    if args.gait is not None:
        from awesomedog_gym.train.gaits import check_fallback
        from awesomedog_gym.train.metadata import read_metadata

        read_metadata(args.gait)
        check_fallback(args.gait_fallback)
    suites = tuple(s.strip() for s in args.suite.split(",") if s.strip())
    env_kwargs = {"odometry_noise": args.odometry_noise, "start_jitter": [args.start_jitter, math.radians(args.start_jitter_deg)]}
    if args.odometry_z_noise:  # only when on: the records of before stay as they were
        env_kwargs["odometry_z_noise"] = args.odometry_z_noise
    return SuiteRun(
        suites=suites,
        courses=args.courses,
        course_index=args.course_index,
        episodes_per_course=args.episodes_per_course,
        seed=args.seed,
        policy=args.policy,
        env_id=args.env,
        env_kwargs=env_kwargs,
        expert_config=overrides,
        gait=args.gait,
        gait_fallback=args.gait_fallback,
        max_steps=args.max_steps,
    )


def _options(args: argparse.Namespace) -> list[str]:
    """The options (beyond suite, courses and seed) that decide the episodes, as typed."""
    opts: list[str] = []
    if args.policy != "expert":
        opts += ["--policy", args.policy]
    if args.env != DEFAULT_ENV_ID:
        opts += ["--env", args.env]
    for flag, value in (
        ("--expert-config", args.expert_config),
        ("--gait", args.gait),
        ("--gait-fallback", args.gait_fallback or None),
    ):
        if value is not None:
            opts += [flag, value]
    for flag, value in (
        ("--odometry-noise", args.odometry_noise),
        ("--odometry-z-noise", args.odometry_z_noise),
        ("--start-jitter", args.start_jitter),
        ("--start-jitter-deg", args.start_jitter_deg),
    ):
        if value:
            opts += [flag, repr(value)]
    if args.episodes_per_course != 1:
        opts += ["--episodes-per-course", str(args.episodes_per_course)]
    if args.max_steps is not None:
        opts += ["--max-steps", str(args.max_steps)]
    return opts


def replay_command(args: argparse.Namespace, record: dict[str, Any]) -> str:
    """The command that runs ``record``'s course again, with the same seeds and options."""
    course = record["course"]
    return shlex.join(
        [
            "awesomedog",
            "evaluate",
            "--suite",
            str(course["suite"]),
            "--course-index",
            str(course["index"]),
            "--seed",
            str(args.seed),
            *_options(args),
        ]
    )


def resume_command(args: argparse.Namespace, path: str) -> str:
    where = (
        ["--course-index", str(args.course_index)]
        if args.course_index is not None
        else (["--courses", str(args.courses)] if args.courses is not None else [])
    )
    return shlex.join(
        ["awesomedog", "evaluate", "--suite", args.suite, *where, "--seed", str(args.seed), *_options(args), "--resume", path]
    )


def _record_replay(args: argparse.Namespace, run: Any, jobs: list[Any]) -> int:
    """``--rerun FILE`` / ``--rerun-serve`` with ``--suite``: re-run one course's episode here (not in a
    worker pool) into a Rerun recording (:mod:`awesomedog_gym.experts.rerun_log`); ``--json`` gets its record."""
    from awesomedog_gym.experts.rerun_log import LapRecording
    from awesomedog_gym.train.suite_eval import run_job
    from awesomedog_gym.train.suite_results import ResultFile, failure, format_summary, summarise_records

    if run.course_index is None or len(jobs) != 1:
        raise UsageError("--rerun with --suite records one episode: give --course-index I, one suite and one episode per course")
    if args.ray or args.ray_address or args.resume:
        raise UsageError("--rerun runs its one course in this process: not with --ray, --ray-address or --resume")
    recording = LapRecording(args.rerun, serve=args.rerun_serve, web_port=args.rerun_port)
    job = jobs[0]
    record = run_job(job, observe=lambda env, policy: recording.observe(env, policy, echo=print))
    recording.stop()
    print(f"{job.label} seed {job.seed}: {failure(record) or 'finished'}")
    print(format_summary(summarise_records([record])))
    if args.json:
        results = ResultFile(args.json, run.to_dict(), 1, [record])
        results.write()
        print(f"wrote {args.json}")
    recording.finish(echo=print)
    return 0


def evaluate_suite_main(args: argparse.Namespace) -> int:
    """The suite evaluation. Bad input raises a ``ValueError`` naming it (``awesomedog_gym.cli.main``
    prints it as one line, exit code 2); Ctrl-C: what is kept and how to resume, exit code 130."""
    return _evaluate(args)


def _evaluate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from awesomedog_gym.train.suite_eval import run_local, run_ray
    from awesomedog_gym.train.suite_results import ResultFile, failure, format_summary, load_for_resume

    run = build_run(args)
    jobs = run.jobs()
    if getattr(args, "rerun", None) or getattr(args, "rerun_serve", False):
        return _record_replay(args, run, jobs)
    done = load_for_resume(args.resume, run.to_dict(), jobs) if args.resume else []
    out = args.json or args.resume
    ray_started = False
    if args.ray or args.ray_address:
        try:
            import ray
        except ImportError:
            raise UsageError("--ray needs Ray: pip install 'awesomedog-gym[distributed]'") from None
        if not ray.is_initialized():
            try:
                ray.init(address=args.ray_address, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
            except Exception as exc:  # Ray raises several kinds for an address it cannot reach
                raise UsageError(
                    f"--ray-address {args.ray_address}: cannot start or reach Ray ({type(exc).__name__}: {exc})"
                ) from None
            ray_started = True
    results = ResultFile(out, run.to_dict(), len(jobs), done) if out else None
    kept: dict[int, dict[str, Any]] = {int(r["job"]): r for r in done}
    todo = [j for j in jobs if j.index not in kept]
    bar = tqdm(
        total=len(jobs),
        initial=len(kept),
        desc="courses",
        unit="ep",
        disable=args.quiet,
        file=sys.stderr,
        dynamic_ncols=True,
        leave=False,
    )

    def on_record(record: dict[str, Any]) -> None:
        kept[int(record["job"])] = record
        if results is not None:
            results.add(record)
        bar.update(1)
        bar.set_postfix(finished=sum(1 for r in kept.values() if failure(r) is None), refresh=False)

    def report(message: str) -> None:
        bar.write(f"awesomedog evaluate: {message}", file=sys.stderr)

    try:
        if results is not None:
            results.write()
        if args.ray or args.ray_address:
            run_ray(todo, address=args.ray_address, on_record=on_record, report=report)
        else:
            run_local(todo, workers=args.workers, on_record=on_record, report=report)
    except KeyboardInterrupt:
        bar.close()
        where = f"kept in {out}; resume: {resume_command(args, out)}" if out else "not kept (no --json)"
        print(f"awesomedog evaluate: interrupted; {len(kept)} of {len(jobs)} records {where}", file=sys.stderr)
        return EXIT_INTERRUPTED
    finally:
        bar.close()
        if ray_started:
            import ray

            ray.shutdown()
    from awesomedog_gym.train.suite_results import summarise_records

    records = [kept[k] for k in sorted(kept)]
    seeds = f"{run.seed} + course index" + (" + episode x 100000" if run.episodes_per_course > 1 else "")
    print(f"{run.policy} on {', '.join(run.suites)}: {len(records)} episodes, seeds {seeds}")
    print(format_summary(summarise_records(records)))
    failed = [(r, failure(r)) for r in records if failure(r) is not None]
    if failed:
        print(f"not finished: {len(failed)} of {len(records)} (replay each with the command after it)")
        for r, why in failed:
            label = f"{r['course'].get('suite')}/{r['course'].get('index')}" + (
                f" episode {r['episode']}" if r["episode"] else ""
            )
            print(f"  {label} seed {r['seed']}: {why}\n    {replay_command(args, r)}")
    if out:
        print(f"wrote {out}")
    return 0
