"""Where the expert's lap time goes: commanded vs achieved speed, per driving mode.

Drives one expert lap per seed on Parkour-v0 with the scripted gait (or ``--gait PATH``, a
learned/residual gait) and splits the lap's control steps by the command's mode:
``walk`` (amplitude ~1), ``slope`` (~1.2), ``climb`` (>= 1.3) and ``turn/stop`` (|speed|
< 0.05). For each it prints the time spent, the mean forward speed the gait aims for
(:meth:`awesomedog_gym.gait.ScriptedGait.desired_speed`: the command's speed after the
gait's climb scaling, m/s), the mean forward speed achieved (true pose, along the
trunk's heading, m/s) and their ratio.

A second table is the turning response in the walk mode: the yaw rate asked for
(``-turn * yaw_rate_per_turn``, the scripted gait's reading of the command, rad/s) against
the yaw rate achieved (true pose), their least-squares slope (1 = the turns asked for are
the turns made; below 1 the gait under-turns and the expert's heading law has to ask for
more, slowing down for the heading error), the mean |turn| command and the mean lateral
speed (m/s, trunk frame).

``perfect tracking`` is a first-order bound on what a better gait alone can give this
expert: each moving step takes ``dt * achieved / desired`` instead of ``dt`` (the same
path driven at exactly the aimed speed), turn/stop steps unchanged. A lap time far above
it means the gait loses time; close to it means the expert's commands set the pace.

    .venv/bin/python benchmarks/lap_tracking.py [--seeds 0] [--gait runs/x/model.zip] [--expert-config JSON] [--gait-fallback amplitude]
"""

from __future__ import annotations

import argparse
import math

import gymnasium as gym
import numpy as np

import awesomedog_gym  # noqa: F401  (registers the envs)
from awesomedog_gym.angles import wrap_angle
from awesomedog_gym.experts.expert_policy import ExpertConfig, ExpertPolicy
from awesomedog_gym.gait import ScriptedGait
from awesomedog_gym.json_object import parse_json_object
from awesomedog_gym.train.policies import expert_config

MODES = ("walk", "slope", "climb", "turn/stop")


def mode_of(command: np.ndarray) -> str:
    if abs(float(command[0])) < 0.05:
        return "turn/stop"
    amp = float(command[2])
    return "climb" if amp >= 1.3 else ("slope" if amp >= 1.1 else "walk")


def lap(seed: int, gait_path: str | None, expert_overrides: dict | None = None, fallback: str = "") -> dict:
    """One expert lap; per step: mode, desired and achieved forward speed (m/s), turn command,
    achieved yaw rate (rad/s, counter-clockwise positive) and lateral speed (m/s); the lap's outcome."""
    gait = None
    if gait_path is not None:
        from awesomedog_gym.train.gaits import load_gait

        gait = load_gait(gait_path, fallback=fallback)
    config = ExpertConfig().with_overrides(expert_overrides or {})
    env = gym.make("AwesomeDog/Parkour-v0", **ExpertPolicy.env_kwargs(config), **({"gait": gait} if gait is not None else {}))
    policy = ExpertPolicy.for_env(env.unwrapped, config=config)
    aim = ScriptedGait()  # only for desired_speed(): the same scaling every gait here is built on
    dt = env.unwrapped.dt
    obs, info = env.reset(seed=seed)
    policy.reset()
    prev = info["true_pose"]
    modes, desired, achieved, turns, yaw_rates, lateral = [], [], [], [], [], []
    done = False
    while not done:
        action, _ = policy.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        pose = info["true_pose"]
        yaw_before = float(prev[3])
        d = pose[:2] - prev[:2]
        prev = pose
        modes.append(mode_of(action))
        desired.append(aim.desired_speed(action))
        achieved.append((d[0] * math.cos(pose[3]) + d[1] * math.sin(pose[3])) / dt)
        lateral.append((-d[0] * math.sin(pose[3]) + d[1] * math.cos(pose[3])) / dt)
        turns.append(float(action[1]))
        yaw_rates.append(wrap_angle(float(pose[3] - yaw_before)) / dt)
        done = terminated or truncated
    env.close()
    return {
        "modes": np.array(modes),
        "desired": np.array(desired),
        "achieved": np.array(achieved),
        "dt": dt,
        "turns": np.array(turns),
        "yaw_rates": np.array(yaw_rates),
        "lateral": np.array(lateral),
        "finished": bool(info["finished"]),
        "lap_time": float(info["lap_time"]),
        "cones": int(info["cones_hit"]),
    }


def table(laps: list[dict]) -> str:
    modes = np.concatenate([r["modes"] for r in laps])
    desired = np.concatenate([r["desired"] for r in laps])
    achieved = np.concatenate([r["achieved"] for r in laps])
    dt = laps[0]["dt"]
    n = len(laps)
    rows = ["| mode | time per lap (s) | aimed speed (m/s) | achieved (m/s) | achieved / aimed |", "|---|---:|---:|---:|---:|"]
    for m in MODES:
        sel = modes == m
        if not sel.any():
            continue
        aimed, got = desired[sel].mean(), achieved[sel].mean()
        ratio = f"{got / aimed:.2f}" if abs(aimed) > 0.05 else "-"
        rows.append(f"| {m} | {sel.sum() * dt / n:.1f} | {aimed:.3f} | {got:.3f} | {ratio} |")
    moving = (modes != "turn/stop") & (desired > 0.05)
    perfect = (np.sum(~moving) + np.sum(np.clip(achieved[moving], 0.0, None) / desired[moving])) * dt / n
    total = len(modes) * dt / n
    rows.append(f"| **lap** | {total:.1f} | | | perfect tracking: {perfect:.1f} s ({100 * (1 - perfect / total):.0f}% faster) |")
    return "\n".join(rows)


def turning_table(laps: list[dict], yaw_rate_per_turn: float) -> str:
    """Walk-mode turning: yaw rate asked vs achieved, their slope, mean |turn| and lateral speed."""
    walk = np.concatenate([r["modes"] == "walk" for r in laps])
    asked = -yaw_rate_per_turn * np.concatenate([r["turns"] for r in laps])[walk]
    got = np.concatenate([r["yaw_rates"] for r in laps])[walk]
    lateral = np.concatenate([r["lateral"] for r in laps])[walk]
    slope = float(asked @ got / (asked @ asked)) if asked @ asked > 0 else float("nan")
    rows = [
        "| walk mode | turn command (mean abs) | yaw rate asked (rad/s, mean abs) | achieved (mean abs) | achieved / asked (slope) | lateral speed (m/s, mean abs) |",
        "|---|---:|---:|---:|---:|---:|",
        f"| turning | {np.abs(asked).mean() / yaw_rate_per_turn:.2f} | {np.abs(asked).mean():.3f} | {np.abs(got).mean():.3f} | {slope:.2f} | {np.abs(lateral).mean():.3f} |",
    ]
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="0", help="comma-separated reset seeds (one lap each)")
    ap.add_argument("--gait", default=None, help="a learned or residual gait model (default: the scripted gait)")
    ap.add_argument("--expert-config", default=None, metavar="JSON", help="ExpertConfig overrides, as for awesomedog evaluate")
    ap.add_argument("--gait-fallback", default="", metavar="FIELDS", help="as for awesomedog evaluate (e.g. amplitude)")
    args = ap.parse_args()
    try:
        overrides = parse_json_object(args.expert_config, "--expert-config") if args.expert_config else None
        expert_config(overrides)  # a bad field is refused here, in one line, before any lap
        seeds = [int(s) for s in args.seeds.split(",")]
    except ValueError as exc:
        ap.error(str(exc))
    laps = [lap(seed, args.gait, overrides, args.gait_fallback) for seed in seeds]
    for s, r in zip(seeds, laps):
        print(f"seed {s}: finished {r['finished']}, lap {r['lap_time']:.1f} s, cones hit {r['cones']}")
    print(table(laps))
    print()
    print(turning_table(laps, ScriptedGait().cfg.yaw_rate_per_turn))


if __name__ == "__main__":
    main()
