"""Where a gait's speed-tracking error on Walk-v0 comes from: transients, speed, turning.

Two measurements, for the scripted gait (residual mode, zero action) or a saved
residual gait (``--model PATH``, from ``awesomedog train residual``):

1. random commands (Walk-v0's default distribution, ``--terrain``, terrain seed 2, reset seeds
   10000...): the mean ``|v_x - v_cmd|`` (m/s) binned by the time since the command last
   changed, and, once settled (> 1 s), by commanded speed and by |turn|;
2. steady commands held 10 s on flat ground: mean error, bias (mean v_x - v_cmd) and the
   standard deviation of v_x over the last 7 s (the surge within each stride), and the
   yaw rate asked (``-turn * yaw_rate_per_turn``, rad/s) against the mean achieved: a
   residual that keeps its speed error low by hardly turning shows here (the lap's expert
   steers by heading, the integral of the mean yaw rate).

A saved model runs on the Walk-v0 it was trained for (its residual scale, clock and base
gait from the model's metadata, as ``awesomedog compare`` does).

    .venv/bin/python benchmarks/gait_tracking.py [--model runs/x/model.zip] [--terrain flat] [--episodes 6]
    .venv/bin/python benchmarks/gait_tracking.py --steady-only --steady "0.2,-4 0.2,-6 0.35,-4 0.35,-6"

``--steady`` replaces the steady commands (space-separated ``speed,turn`` pairs; a negative turn
is a left turn, as in the lap's corners) and ``--steady-only`` leaves out the random commands.
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import awesomedog_gym  # noqa: F401  (registers the envs)
from awesomedog_gym.train.evaluate import Predict, run_walk_episode, sb3_predictor, zero_policy

STEADY = ((0.3, 0.0), (0.6, 0.0), (0.9, 0.0), (0.6, 3.0), (0.3, 4.0), (0.3, -4.0), (0.6, -3.0), (-0.4, 0.0), (0.0, 3.0))


def _policy(model_path: str | None) -> tuple[Predict, dict]:
    """(predict, Walk-v0 keywords) for a saved residual gait, or the scripted gait's zero residual."""
    if model_path is None:
        return zero_policy, {"residual": True}
    from awesomedog_gym.train.compare import model_walk_kwargs
    from awesomedog_gym.train.metadata import load_sb3_model

    model, meta, path = load_sb3_model(model_path)
    if not meta or meta.get("task") != "residual":
        raise SystemExit(f"{path}: not a residual gait made by 'awesomedog train residual'")
    return sb3_predictor(model), {**model_walk_kwargs(meta, path), "residual": True}


def seconds_since_change(commands: np.ndarray, dt: float) -> np.ndarray:
    """(N,) seconds since the command (rows of ``commands``) last changed, counting the step itself.

    A clock that adds ``dt`` per step (a cumulative sum, so a step lands in the same bin as
    a running timer would put it)."""
    n = len(commands)
    changed = np.ones(n, dtype=bool)
    changed[1:] = np.any(commands[1:] != commands[:-1], axis=1)
    start = np.maximum.accumulate(np.where(changed, np.arange(n), 0))
    clock = np.cumsum(np.full(n, dt))
    return clock[np.arange(n) - start]


def random_commands(predict: Predict, env_kwargs: dict, terrain: str, episodes: int) -> np.ndarray:
    """Rows (speed, turn, seconds since the command changed, |v_x - v_cmd|) over all steps."""
    env = gym.make("AwesomeDog/Walk-v0", **env_kwargs, terrain=terrain, terrain_seed=2, n_terrains=6)
    parts = []
    for ep in range(episodes):
        commands, errors = [], []
        run_walk_episode(
            env,
            predict,
            10000 + ep,
            on_step=lambda obs, info, c=commands, e=errors: (c.append(info["command"]), e.append(info["speed_error"])),
        )
        c = np.array(commands)
        parts.append(np.column_stack([c[:, 0], c[:, 1], seconds_since_change(c, env.unwrapped.dt), errors]))
    env.close()
    return np.vstack(parts)


def parse_steady(text: str) -> tuple[tuple[float, float], ...]:
    """``"0.2,-4 0.35,-6"`` -> ((0.2, -4.0), (0.35, -6.0)); a clear error for anything else."""
    pairs = []
    for item in text.split():
        parts = item.split(",")
        try:
            speed, turn = (float(v) for v in parts)
        except ValueError:
            raise SystemExit(f"--steady: {item!r} is not a speed,turn pair of numbers") from None
        if not (np.isfinite(speed) and np.isfinite(turn)):
            raise SystemExit(f"--steady: {item!r} is not finite")
        pairs.append((speed, turn))
    if not pairs:
        raise SystemExit("--steady: no speed,turn pairs given")
    return tuple(pairs)


def steady_commands(
    predict: Predict, env_kwargs: dict, commands: tuple[tuple[float, float], ...] = STEADY, amplitude: float = 1.0
) -> list[tuple[float, ...]]:
    """(speed, turn, mean error, bias, std of v_x, yaw rate asked, mean yaw rate) for each (speed, turn) of
    ``commands`` at ``amplitude`` (1 walking; 1.2 and 1.4 the expert's slope and climb amplitudes, at
    which the scripted gait aims for x0.75 and x0.5 the speed: the error is against the speed asked)."""
    out = []
    for speed, turn in commands:
        env = gym.make(
            "AwesomeDog/Walk-v0",
            **env_kwargs,
            speed_range=(speed, speed),
            turn_range=(turn, turn),
            amplitude_range=(amplitude, amplitude),
            p_zero_speed=0.0,
            p_zero_turn=0.0,
            command_interval=100.0,
        )
        obs, _ = env.reset(seed=1)
        vx, yaw_rate = [], []
        for k in range(500):
            obs, _, terminated, _, info = env.step(predict(obs))
            if k >= 150:
                vx.append(info["v_x"])
                yaw_rate.append(info["yaw_rate"])
            if terminated:
                break
        asked = -turn * env.unwrapped.yaw_rate_per_turn + 0.0  # + 0.0: no "-0.00" for turn 0
        env.close()
        v = np.array(vx)
        out.append(
            (
                speed,
                turn,
                float(np.mean(np.abs(v - speed))),
                float(np.mean(v) - speed),
                float(np.std(v)),
                asked,
                float(np.mean(yaw_rate)),
            )
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--model", default=None, help="a saved residual gait (default: the scripted gait)")
    ap.add_argument("--terrain", default="flat", choices=("flat", "steps", "slopes", "mix"))
    ap.add_argument("--episodes", type=int, default=6)
    ap.add_argument("--steady", default=None, help='steady commands instead of the default set, e.g. "0.2,-4 0.35,-6"')
    ap.add_argument("--steady-only", action="store_true", help="leave out the random commands")
    ap.add_argument("--amplitude", type=float, default=1.0, help="the steady commands' amplitude (1 to 1.6)")
    args = ap.parse_args()
    steady = parse_steady(args.steady) if args.steady is not None else STEADY
    if not (np.isfinite(args.amplitude) and 1.0 <= args.amplitude <= 1.6):
        ap.error(f"--amplitude must be within 1 and 1.6, got {args.amplitude}")
    predict, env_kwargs = _policy(args.model)
    name = args.model or "scripted gait"
    if not args.steady_only:
        random_table(predict, env_kwargs, name, args.terrain, args.episodes)
    print(
        f"\n## {name}, amplitude {args.amplitude:g}\n\n| steady command (speed, turn), 10 s on flat | mean error (m/s) | bias (m/s) | std of v_x (m/s) "
        "| yaw rate asked (rad/s) | achieved (mean) |\n|---|---:|---:|---:|---:|---:|"
    )
    for speed, turn, err, bias, std, asked, got in steady_commands(predict, env_kwargs, steady, args.amplitude):
        print(f"| {speed:+g}, {turn:+g} | {err:.3f} | {bias:+.3f} | {std:.3f} | {asked:+.2f} | {got:+.3f} |")


def random_table(predict: Predict, env_kwargs: dict, name: str, terrain: str, episodes: int) -> None:
    """Print the random-command tables: error by time since the command changed, by speed and turn."""
    r = random_commands(predict, env_kwargs, terrain, episodes)
    print(f"## {name}: random commands on {terrain}, {episodes} episodes: mean error {r[:, 3].mean():.3f} m/s\n")
    print("| since the command changed (s) | share of steps | mean error (m/s) |\n|---|---:|---:|")
    for lo, hi in ((0.0, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, np.inf)):
        sel = (r[:, 2] > lo) & (r[:, 2] <= hi)
        print(f"| {lo:g}-{hi:g} | {sel.mean():.2f} | {r[sel, 3].mean():.3f} |")
    settled = r[:, 2] > 1.0
    print("\n| settled (> 1 s), commanded | share of settled steps | mean error (m/s) |\n|---|---:|---:|")
    for label, sel in (
        ("speed < 0", r[:, 0] < -0.05),
        ("abs(speed) <= 0.05", np.abs(r[:, 0]) <= 0.05),
        ("speed 0.05-0.7", (r[:, 0] > 0.05) & (r[:, 0] <= 0.7)),
        ("speed > 0.7", r[:, 0] > 0.7),
        ("abs(turn) < 2", np.abs(r[:, 1]) < 2.0),
        ("abs(turn) >= 2", np.abs(r[:, 1]) >= 2.0),
    ):
        s = settled & sel
        if s.any():
            print(f"| {label} | {s.sum() / settled.sum():.2f} | {r[s, 3].mean():.3f} |")


if __name__ == "__main__":
    main()
