"""Where the dog falls on Walk-v0's steps: the command and the terrain around it at each fall.
Prints a markdown table per policy and a summary line.

    .venv/bin/python benchmarks/walk_falls.py [--model runs/residual_ppo_s0/model.zip] [--episodes 30] [--seed 10000]

Same episodes as the README's 30-seed tracking table (terrain seed 2, 6 step variants, reset
seeds 10000-10029). Walk-v0's terrain runs along y, so the terrain around the dog is the
ground height at its y and 0.3 m to either side along y; "riser ahead" means the ground
0.3 m ahead along the dog's heading (its y component) is at least 2 cm higher than under it.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

RISER = 0.02  # m, the smallest step Walk-v0 builds
LOOK = 0.3  # m, how far ahead/behind along y the terrain is read


def _policy(spec: str, kw: dict):
    import gymnasium as gym

    from awesomedog_gym import WALK_ENV_ID  # importing the package registers the envs

    if spec == "scripted":
        env = gym.make(WALK_ENV_ID, residual=True, **kw)
        return env, lambda obs: np.zeros(8, dtype=np.float32)
    from awesomedog_gym.train.compare import model_walk_kwargs
    from awesomedog_gym.train.metadata import load_sb3_model

    model, meta, path = load_sb3_model(spec)
    env = gym.make(WALK_ENV_ID, residual=meta["task"] == "residual", **model_walk_kwargs(meta, path), **kw)
    return env, lambda obs: model.predict(obs, deterministic=True)[0]


def falls(spec: str, episodes: int, seed: int) -> list[dict]:
    env, predict = _policy(spec, {"terrain": "steps", "terrain_seed": 2, "n_terrains": 6})
    u = env.unwrapped
    out = []
    for s in range(seed, seed + episodes):
        obs, info = env.reset(seed=s)
        steps = 0
        while True:
            obs, _, terminated, truncated, info = env.step(predict(obs))
            steps += 1
            if terminated or truncated:
                break
        if not info["fallen"]:
            continue
        _, y, _, yaw = info["true_pose"]
        moving_north = math.sin(yaw) * (1.0 if info["v_x"] >= 0 else -1.0) >= 0  # the y component of the motion
        ahead = LOOK if moving_north else -LOOK
        g_here, g_ahead, g_behind = (u.ground_height(y + d) for d in (0.0, ahead, -ahead))
        out.append(
            {
                "seed": s,
                "step": steps,
                "speed": float(info["command"][0]),
                "turn": float(info["command"][1]),
                "v_x": float(info["v_x"]),
                "ahead": g_ahead - g_here,
                "behind": g_behind - g_here,
            }
        )
    env.close()
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument(
        "--model", action="append", default=[], help="a saved residual/gait model (repeatable); the scripted gait always runs"
    )
    p.add_argument("--episodes", type=int, default=30)
    p.add_argument("--seed", type=int, default=10000)
    args = p.parse_args()
    for spec in ["scripted", *args.model]:
        rows = falls(spec, args.episodes, args.seed)
        print(f"\n{spec}: {len(rows)}/{args.episodes} falls on steps\n")
        print("| seed | step | cmd speed | cmd turn | v_x (m/s) | ground 0.3 m ahead (m) | behind (m) |")
        print("|---:|---:|---:|---:|---:|---:|---:|")
        for r in rows:
            print(
                f"| {r['seed']} | {r['step']} | {r['speed']:+.2f} | {r['turn']:+.2f} | {r['v_x']:+.2f} | {r['ahead']:+.3f} | {r['behind']:+.3f} |"
            )
        up = sum(r["ahead"] >= RISER for r in rows)
        down = sum(r["behind"] >= RISER and r["ahead"] < RISER for r in rows)
        print(
            f"\nriser up ahead: {up}, step down just passed (higher behind): {down}, neither within {LOOK} m: {len(rows) - up - down}"
        )


if __name__ == "__main__":
    main()
