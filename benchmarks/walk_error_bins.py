"""Where a gait's speed-tracking error comes from on Walk-v0: the per-step error |v_x - v_cmd| (m/s)
binned by the command's |turn| and speed, for the scripted gait and each model. Prints a markdown table.

    .venv/bin/python benchmarks/walk_error_bins.py [--model runs/res_T1/model.zip ...] [--terrain flat] [--episodes 15] [--seed 10000]

The episodes are the README's evaluation set (terrain seed 2, 6 variants, reset seeds from
``--seed``); each model runs at its own clock, residual scale and observation (as ``awesomedog compare``).
A column's share is the fraction of all steps that fall in its bin (the same for every gait: the
commands depend on the seed only, but a fall ends an episode early).
"""

from __future__ import annotations

import argparse

import numpy as np

TURN_BINS = ((0.0, 0.01), (0.01, 2.0), (2.0, 6.01))  # |turn| command, [lo, hi)
SPEED_BINS = ((-1.01, -0.01), (-0.01, 0.01), (0.01, 0.5), (0.5, 1.01))  # speed command, [lo, hi)


def step_errors(spec: str, terrain: str, episodes: int, seed: int) -> np.ndarray:
    """(steps, 3): speed command, turn command, |v_x - v_cmd| of every step of ``episodes`` episodes."""
    import gymnasium as gym

    from awesomedog_gym import WALK_ENV_ID  # importing the package registers the envs
    from awesomedog_gym.train.evaluate import run_walk_episode, sb3_predictor, zero_policy

    kw = {"terrain": terrain, "terrain_seed": 2, "n_terrains": 6}
    if spec == "scripted":
        env, predict = gym.make(WALK_ENV_ID, residual=True, **kw), zero_policy
    else:
        from awesomedog_gym.train.compare import model_walk_kwargs
        from awesomedog_gym.train.metadata import load_sb3_model

        model, meta, path = load_sb3_model(spec)
        env = gym.make(WALK_ENV_ID, residual=meta["task"] == "residual", **model_walk_kwargs(meta, path), **kw)
        predict = sb3_predictor(model)
    rows: list[tuple[float, float, float]] = []

    def on_step(obs, info) -> None:
        rows.append((float(info["command"][0]), float(info["command"][1]), abs(float(info["v_x"]) - float(info["command"][0]))))

    for s in range(seed, seed + episodes):
        run_walk_episode(env, predict, s, on_step)
    env.close()
    return np.array(rows)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument(
        "--model", action="append", default=[], help="a saved residual/gait model (repeatable); the scripted gait always runs"
    )
    p.add_argument("--terrain", default="flat", choices=("flat", "steps", "slopes", "mix"))
    p.add_argument("--episodes", type=int, default=15)
    p.add_argument("--seed", type=int, default=10000)
    args = p.parse_args()
    if args.episodes < 1:
        raise SystemExit(f"--episodes must be >= 1, got {args.episodes}")
    bins = [("abs(turn)", lo, hi, 1) for lo, hi in TURN_BINS] + [("speed", lo, hi, 0) for lo, hi in SPEED_BINS]
    print(
        f"Walk-v0 {args.terrain}, seeds {args.seed}..{args.seed + args.episodes - 1}: mean |v_x - v_cmd| (m/s) per command bin (share of steps)\n"
    )
    print("| gait | all | " + " | ".join(f"{name} {lo:g}..{hi:g}" for name, lo, hi, _ in bins) + " |")
    print("|---|---:|" + "---:|" * len(bins))
    for spec in ["scripted", *args.model]:
        a = step_errors(spec, args.terrain, args.episodes, args.seed)
        cells = []
        for _, lo, hi, col in bins:
            x = np.abs(a[:, col]) if col == 1 else a[:, col]
            m = (x >= lo) & (x < hi)
            cells.append(f"{a[m, 2].mean():.3f} ({m.mean():.2f})" if m.any() else "-")
        print(f"| {spec} | {a[:, 2].mean():.3f} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
