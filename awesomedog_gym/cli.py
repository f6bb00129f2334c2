"""The ``awesomedog`` command line.

Verbs: ``evaluate`` (laps of a policy: the expert or a saved SB3 model), ``drive`` (a fixed
command script over the course, no autonomy), ``map`` (drive and build the two maps as PNG),
``render`` (a picture of the dog on the course), ``train`` and ``compare`` (RL agents).
The verbs that need the expert or the training tools import them when they run, so the core
package imports neither.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np

from awesomedog_gym.cli_args import COUNT, NON_NEGATIVE, SEED, OneLineParser, output_dir, output_file, report_usage_error
from awesomedog_gym.env_keywords import env_keywords
from awesomedog_gym.errors import UsageError
from awesomedog_gym.json_object import parse_json_object

# A fixed command script (seconds, speed, turn, amplitude) for the start of the course:
# up the start corridor, a right turn into the eastward corridor, along it.
DRIVE_SCRIPT: tuple[tuple[float, float, float, float], ...] = (
    (3.5, 1.0, 0.0, 1.0),
    (2.0, 0.3, 4.0, 1.0),
    (4.0, 1.0, 0.0, 1.0),
)


def _progress(iterable, total: int, desc: str, enabled: bool = True):
    from tqdm import tqdm

    return tqdm(iterable, total=total, desc=desc, disable=not enabled, leave=False, file=sys.stderr)


def cmd_drive(args: argparse.Namespace) -> int:
    import gymnasium as gym

    import awesomedog_gym  # noqa: F401

    env = gym.make("AwesomeDog/Parkour-v0", track=args.track, depth=False)
    obs, info = env.reset(seed=args.seed)
    dt = env.unwrapped.dt
    print(f"{'t[s]':>6} {'command (speed, turn, amp)':>28} {'x':>6} {'y':>6} {'yaw[deg]':>8} {'progress':>8} {'cones':>5}")
    steps_total = sum(int(round(d / dt)) for d, *_ in DRIVE_SCRIPT)
    done = False
    for duration, speed, turn, amp in DRIVE_SCRIPT:
        for _ in range(int(round(duration / dt))):
            obs, _, terminated, truncated, info = env.step(np.array([speed, turn, amp], dtype=np.float32))
            if terminated or truncated:
                done = True
                break
        x, y, _, yaw = info["true_pose"]
        print(
            f"{info['sim_time']:6.2f} {f'({speed:+.1f}, {turn:+.1f}, {amp:.1f})':>28} {x:6.2f} {y:6.2f} {math.degrees(yaw):8.1f} {info['progress']:8.2f} {info['cones_hit']:5d}"
        )
        if done:
            break
    print(
        f"drove {steps_total * dt:.1f} s of sim time: progress {info['progress']:.2f} m of {info['progress'] + info['distance_to_finish']:.2f} m, "
        f"cones hit {info['cones_hit']}, fell {info['fallen']}"
    )
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    import gymnasium as gym
    import matplotlib.image

    import awesomedog_gym  # noqa: F401

    env = gym.make(
        "AwesomeDog/Parkour-v0",
        track=args.track,
        depth=False,
        render_mode="rgb_array",
        width=args.width,
        height=args.height,
        camera_name=args.camera,
    )
    env.reset(seed=args.seed)
    for _ in range(int(args.seconds / env.unwrapped.dt)):
        env.step(np.array([1.0, 0.0, 1.0], dtype=np.float32))
    frame = env.render()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    matplotlib.image.imsave(out, frame)
    print(f"wrote {out} ({frame.shape[1]}x{frame.shape[0]})")
    return 0


def evaluation_meta(args: argparse.Namespace) -> dict[str, Any]:
    """What ``evaluate --json`` records beside the episodes: enough to rerun the command."""
    meta: dict[str, Any] = {
        "policy": args.policy,
        "track": args.track,
        "env": args.env,
        "seed": args.seed,
        "episodes": args.episodes,
        "start_jitter": [args.start_jitter, args.start_jitter_deg],
        "odometry_noise": args.odometry_noise,
        "max_steps": args.max_steps,
    }
    if args.odometry_z_noise:  # recorded only when on: the records of before stay as they were
        meta["odometry_z_noise"] = args.odometry_z_noise
    if args.policy == "expert":
        meta.update(
            gait=args.gait,
            gait_fallback=args.gait_fallback,
            expert_config=parse_json_object(args.expert_config, "--expert-config") if args.expert_config else {},
        )
    return meta


def cmd_evaluate(args: argparse.Namespace) -> int:
    import gymnasium as gym

    import awesomedog_gym  # noqa: F401
    from awesomedog_gym.metrics import format_table, run_episode, summarise, write_json
    from awesomedog_gym.train.policies import build_policy, check_policy_spec, expert_config, model_env_kwargs

    recording = None
    if args.rerun or args.rerun_serve:  # a Rerun recording of the first lap (a UsageError if Rerun is missing)
        from awesomedog_gym.experts.rerun_log import LapRecording

        recording = LapRecording(args.rerun, serve=args.rerun_serve, web_port=args.rerun_port)
    if args.suite is not None:  # courses of suites, in parallel: awesomedog_gym.train.suite_cli
        from awesomedog_gym.train.suite_cli import evaluate_suite_main

        return evaluate_suite_main(args)
    from awesomedog_gym.train.suite_cli import check_no_suite_options

    check_no_suite_options(args)
    if "track" not in env_keywords(args.env):
        raise UsageError(
            f"--env: {args.env} has no track; evaluate runs laps on the parkour envs "
            "(AwesomeDog/Parkour-v0, AwesomeDog/ParkourJoint-v0)"
        )
    try:
        check_policy_spec(args.policy)  # before any env is built
    except ValueError as exc:
        raise UsageError(f"--policy: {exc}") from None
    env_kwargs: dict[str, Any] = {
        "track": args.track,
        "odometry_noise": args.odometry_noise,
        "start_jitter": (args.start_jitter, math.radians(args.start_jitter_deg)),
    }
    if args.odometry_z_noise:
        env_kwargs["odometry_z_noise"] = args.odometry_z_noise
    policy_gait = args.gait
    config = None
    if args.policy == "expert":
        from awesomedog_gym.experts.expert_policy import ExpertPolicy

        config = expert_config(args.expert_config)
        env_kwargs.update(ExpertPolicy.env_kwargs(config))  # the camera resolution and rate the expert is tuned for
        if args.gait is not None:
            from awesomedog_gym.train.gaits import load_gait

            policy_gait = load_gait(args.gait, fallback=args.gait_fallback)
            if args.env.endswith("/Parkour-v0"):
                env_kwargs["gait"] = policy_gait  # in Parkour-v0 the env's gait walks the dog
                policy_gait = None
        elif args.gait_fallback:
            raise UsageError("--gait-fallback goes with --gait")
    elif args.gait is not None or args.expert_config is not None or args.gait_fallback:
        raise UsageError("--gait, --gait-fallback and --expert-config go with --policy expert")
    else:
        env_kwargs.update(model_env_kwargs(args.policy))  # a parkour model's camera and scan, as it was trained
    if args.max_steps is not None:  # a lap cut short: the env's TimeLimit truncates it
        env_kwargs["max_episode_steps"] = args.max_steps
    env = gym.make(args.env, **env_kwargs)
    policy = build_policy(args.policy, env, policy_gait, config)
    results = []
    recorder = None
    for i in _progress(range(args.episodes), args.episodes, "episodes", not args.quiet):
        on_step = None
        if args.video and i == 0:
            from awesomedog_gym.experts.visualise import LapRecorder

            recorder = LapRecorder(env, policy, every=args.video_every)  # its own renderer: the env renders nothing
            on_step = recorder.on_step
        if recording is not None and i == 0:
            on_step = recording.observe(env, policy, also=on_step, echo=print)
        results.append(run_episode(env, policy, seed=args.seed + i, on_step=on_step))
        if recording is not None and i == 0:
            recording.stop()
        if args.plot and i == 0 and hasattr(policy, "plot_lap"):
            policy.plot_lap(args.plot)
            print(f"wrote {args.plot}")
    print(format_table(results))
    if recorder is not None:
        recorder.save(args.video)
        print(f"wrote {args.video}")
    if args.json:
        write_json(args.json, results, meta=evaluation_meta(args))
        print(f"wrote {args.json}")
    if recording is not None:
        recording.finish(echo=print)  # with --rerun-serve: serves until Ctrl-C
    s = summarise(results)
    return 0 if s["episodes"] else 1


def cmd_map(args: argparse.Namespace) -> int:
    """Drive a lap with the expert and write its two maps as PNG, with the true course drawn over them."""
    import gymnasium as gym

    import awesomedog_gym  # noqa: F401
    from awesomedog_gym.experts.expert_policy import ExpertConfig, ExpertPolicy
    from awesomedog_gym.experts.map_plot import plot_maps
    from awesomedog_gym.experts.perception import PerceptionConfig
    from awesomedog_gym.metrics import run_episode

    config = ExpertConfig(perception=PerceptionConfig(backend=args.backend))
    env = gym.make("AwesomeDog/Parkour-v0", track=args.track, **ExpertPolicy.env_kwargs(config))
    expert = ExpertPolicy.for_env(env, config=config)
    max_steps = int(args.seconds / env.unwrapped.dt)
    limited = gym.wrappers.TimeLimit(env.unwrapped, max_episode_steps=max_steps) if max_steps > 0 else env
    result = run_episode(limited, expert, seed=args.seed)
    out = Path(args.out)
    expert.map1.save_png(out / "map1.png")
    expert.map2.save_png(out / "map2.png")
    c = config.perception
    plot_maps(
        expert.map1,
        expert.map2,
        expert.track,
        out / "maps.png",
        trajectory=np.asarray(expert.telemetry.positions),
        paths=expert.telemetry.plans[-1:] or None,
        titles=(
            (
                f"map 1: z {c.map1_min_z}-{c.max_z} m (planning: cones)"
                if c.map1_rule == "original"
                else f"map 1: over {c.obstacle_rise} m above local ground (planning: cones)"
            ),
            f"map 2: z {c.map2_min_z}-{c.max_z} m, ground filtered (step, slope, stair)",
        ),
    )
    print(
        f"drove {result.sim_time:.1f} s (finished {result.finished}, cones hit {result.cones_hit}); "
        f"wrote {out / 'map1.png'}, {out / 'map2.png'} and {out / 'maps.png'} (maps with the true course drawn over them)"
    )
    return 0


def cmd_course(args: argparse.Namespace) -> int:
    """Write a course as a top-down PNG and/or a track JSON: a suite's course, a generated one, or a track."""
    from awesomedog_gym.suites import CourseSpec
    from awesomedog_gym.track import Track

    given = [args.suite is not None, args.generator_seed is not None, args.track is not None]
    if sum(given) != 1:
        raise UsageError("give one of --suite (with --index), --generator-seed (with --difficulty) or --track")
    if not (args.png or args.out):
        raise UsageError("nothing to write: give --png FILE and/or --out FILE")
    if args.track is not None:  # a SuiteError or TrackError names the problem (main prints it as one line)
        track, label = Track.load(args.track), args.track
    elif args.suite is not None:
        spec = CourseSpec(suite=args.suite, index=args.index)
        track, label = spec.track(), spec.label
    else:
        spec = CourseSpec(generator_seed=args.generator_seed, difficulty=args.difficulty)
        track, label = spec.track(), spec.label
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        tmp = out.with_name(out.name + ".tmp")
        tmp.write_text(track.to_json())
        tmp.replace(out)
        print(f"wrote {out}")
    if args.png:
        from awesomedog_gym.course_plot import plot_course

        plot_course(track, args.png, title=f"{label}: {track.description or track.name}")
        print(f"wrote {args.png}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="awesomedog", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="verb", required=True)

    d = sub.add_parser("drive", help="drive the start of the course with a fixed command script and print what happened")
    d.add_argument("--track", default="course")
    d.add_argument("--seed", type=SEED, default=0)
    d.set_defaults(func=cmd_drive)

    r = sub.add_parser("render", help="write a PNG of the dog on the course")
    r.add_argument("--track", default="course")
    r.add_argument("--out", type=output_file, default="docs/dog.png")
    r.add_argument("--seconds", type=NON_NEGATIVE, default=1.0, help="walk this long before the picture")
    r.add_argument("--camera", default="follow")
    r.add_argument("--width", type=COUNT, default=800)
    r.add_argument("--height", type=COUNT, default=500)
    r.add_argument("--seed", type=SEED, default=0)
    r.set_defaults(func=cmd_render)

    m = sub.add_parser("map", help="drive a lap with the expert and write map 1 and map 2 as PNG")
    m.add_argument("--track", default="course")
    m.add_argument("--out", type=output_dir, default="maps")
    m.add_argument("--seconds", type=NON_NEGATIVE, default=0.0, help="stop after this much sim time (0: the whole lap)")
    m.add_argument("--backend", choices=("numpy", "octomap"), default="numpy")
    m.add_argument("--seed", type=SEED, default=0)
    m.set_defaults(func=cmd_map)

    c = sub.add_parser("course", help="write a course (a suite's, a generated one or a track) as a top-down PNG and/or JSON")
    c.add_argument("--suite", default=None, help="a suite name, e.g. test-medium (with --index)")
    c.add_argument("--index", type=SEED, default=0, help="the course's index in --suite")
    c.add_argument("--generator-seed", type=SEED, default=None, help="a generated course's seed (with --difficulty)")
    c.add_argument("--difficulty", default="medium", help="easy, medium or hard (with --generator-seed)")
    c.add_argument("--track", default=None, help="a packaged track name or a track file")
    c.add_argument("--png", type=output_file, default=None, help="write the top-down picture here")
    c.add_argument("--out", type=output_file, default=None, help="write the track JSON (format version 2) here")
    c.set_defaults(func=cmd_course)

    e = sub.add_parser("evaluate", help="run laps with a policy and report lap time, cones hit, falls")
    e.add_argument("--policy", default="expert", help="'expert' or the path of a saved stable-baselines3 model")
    e.add_argument("--gait", default=None, help="with --policy expert: a saved learned/residual gait to drive with")
    e.add_argument(
        "--gait-fallback",
        default="",
        metavar="FIELDS",
        help="with --gait (a residual): command fields, comma-separated (speed, turn, amplitude), outside "
        "whose training range the scripted gait walks alone, e.g. 'amplitude' (the stair's 1.4)",
    )
    e.add_argument(
        "--expert-config",
        default=None,
        metavar="JSON",
        help="with --policy expert: ExpertConfig overrides by stage, merged key by key, e.g. "
        '\'{"control": {"speed_limits": {"corner_speed": [0.3, 1.0]}, "controller": {"max_speed": 1.0}}}\' '
        "(the older flat form still loads, with a warning)",
    )
    e.add_argument("--env", default="AwesomeDog/Parkour-v0")
    e.add_argument("--track", default="course")
    e.add_argument("--episodes", type=COUNT, default=1)
    e.add_argument("--seed", type=SEED, default=0)
    e.add_argument("--odometry-noise", type=NON_NEGATIVE, default=0.0, help="pose drift, metres per metre travelled")
    e.add_argument(
        "--odometry-z-noise", type=NON_NEGATIVE, default=0.0, help="pose height drift, metres per metre travelled (off: 0)"
    )
    e.add_argument("--start-jitter", type=NON_NEGATIVE, default=0.0, help="uniform spawn jitter, metres")
    e.add_argument("--start-jitter-deg", type=NON_NEGATIVE, default=0.0, help="uniform spawn yaw jitter, degrees")
    e.add_argument("--json", type=output_file, default=None, help="write the results as JSON")
    e.add_argument(
        "--video", type=output_file, default=None, help="write an MP4 of the first lap with the plan and trajectory drawn in"
    )
    e.add_argument("--video-every", type=COUNT, default=2, help="render every N-th control step into the video")
    e.add_argument(
        "--plot", type=output_file, default=None, help="write a top-down PNG of the first lap (maps, plans, trajectory by state)"
    )
    e.add_argument(
        "--rerun",
        type=output_file,
        default=None,
        metavar="FILE",
        help="record the first lap for the Rerun viewer (.rrd): what the expert saw and decided, on a sim-time "
        "timeline (docs/rerun.md; needs the 'viz' extra); with --suite: one course (--course-index), in-process",
    )
    e.add_argument(
        "--rerun-serve",
        action="store_true",
        help="stream the first lap to the Rerun web viewer on localhost (the URL is printed), serving it until Ctrl-C",
    )
    e.add_argument("--rerun-port", type=SEED, default=9090, metavar="PORT", help="the web viewer's HTTP port (--rerun-serve)")
    e.add_argument("--quiet", action="store_true", help="no progress bar")
    e.set_defaults(func=cmd_evaluate)

    # evaluate --suite, train, compare, tune: plumbing in awesomedog_gym.train (torch and SB3 load only when they run).
    from awesomedog_gym.train.cli import add_compare_parser, add_train_parser, add_tune_parser
    from awesomedog_gym.train.suite_cli import add_suite_arguments

    add_suite_arguments(e)

    add_train_parser(sub)
    add_compare_parser(sub)
    add_tune_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    """Run one verb; bad input (argparse's, or raised while the verb runs) is one line on stderr and exit code 2."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except Exception as exc:
        code = report_usage_error(f"awesomedog {args.verb}", exc)
        if code is None:
            raise  # not bad input but a bug: its traceback
        return code


if __name__ == "__main__":
    raise SystemExit(main())
