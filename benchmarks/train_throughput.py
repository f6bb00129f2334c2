"""Training throughput on AwesomeDog/Walk-v0: env steps per second for SB3 PPO (1, 2 and 8 envs,
DummyVecEnv; 2 in SubprocVecEnv; 8 and 32 in ChunkedSubprocVecEnv, a worker process per core) and SAC,
plus the bare env for reference, without and with the height scan in its observation
(``observe_height_scan``). The PPO envs trim their ``info`` to what training reads, as the
trainer's do (:mod:`awesomedog_gym.train.info_filter`); two rows keep the full ``info`` to
show what SB3's per-step copy of it costs. Prints a markdown table.

    .venv/bin/python benchmarks/train_throughput.py [--steps 8192] [--sac-steps 2000] [--residual]

Each PPO row learns ``--steps`` env steps (rollouts of 1024 steps in total, 5 epochs of
minibatches of 256, the packaged config's network); the SAC row learns ``--sac-steps``
after 500 random steps (one gradient step per env step). Torch runs on one thread.
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np


def _make(residual: bool, height_scan: bool = False, trim_info: bool = False):
    def _init():
        import gymnasium as gym

        from awesomedog_gym import WALK_ENV_ID  # importing the package registers the envs
        from awesomedog_gym.train.info_filter import KeepInfoKeys

        env = gym.make(WALK_ENV_ID, terrain="mix", n_terrains=3, residual=residual, observe_height_scan=height_scan)
        return KeepInfoKeys(env) if trim_info else env

    return _init


def bare_env(residual: bool, steps: int, height_scan: bool = False) -> float:
    env = _make(residual, height_scan)()
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(rng.uniform(-0.2, 0.2, 8).astype(np.float32))
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def ppo(n_envs: int, vec: str, residual: bool, steps: int, trim_info: bool = True) -> float:
    from stable_baselines3 import PPO

    from awesomedog_gym.train.trainer import make_vec_env

    env = make_vec_env([_make(residual, trim_info=trim_info) for _ in range(n_envs)], vec)
    model = PPO(
        "MlpPolicy",
        env,
        n_steps=1024 // n_envs,
        batch_size=256,
        n_epochs=5,
        device="cpu",
        seed=0,
        policy_kwargs={"net_arch": {"pi": [128, 128], "vf": [128, 128]}},
    )
    model.learn(1024)  # warm-up (process start, first rollout)
    t0 = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return rate


def sac(residual: bool, steps: int) -> float:
    from stable_baselines3 import SAC
    from stable_baselines3.common.vec_env import DummyVecEnv

    env = DummyVecEnv([_make(residual)])
    model = SAC(
        "MlpPolicy", env, learning_starts=500, batch_size=256, device="cpu", seed=0, policy_kwargs={"net_arch": [128, 128]}
    )
    model.learn(600)
    t0 = time.perf_counter()
    model.learn(steps, reset_num_timesteps=False)
    rate = steps / (time.perf_counter() - t0)
    env.close()
    return rate


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--steps", type=int, default=8192)
    p.add_argument("--sac-steps", type=int, default=2000)
    p.add_argument("--residual", action="store_true", help="residual mode (the scripted gait runs every step)")
    args = p.parse_args()
    import torch

    torch.set_num_threads(1)
    mode = "residual" if args.residual else "gait"
    rows = [
        ("bare env (no learning)", "-", 1, bare_env(args.residual, args.steps)),
        ("bare env, height scan observed", "-", 1, bare_env(args.residual, args.steps, height_scan=True)),
    ]
    names = {"dummy": "DummyVecEnv", "subproc": "SubprocVecEnv", "chunked": "ChunkedSubprocVecEnv"}
    for vec, n in (("dummy", 1), ("dummy", 2), ("dummy", 8), ("subproc", 2), ("chunked", 8), ("chunked", 32)):
        rows.append(("PPO", names[vec], n, ppo(n, vec, args.residual, args.steps)))
        if n == 8:
            rows.append(("PPO, full info", names[vec], n, ppo(n, vec, args.residual, args.steps, trim_info=False)))
    rows.append(("SAC", "DummyVecEnv", 1, sac(args.residual, args.sac_steps)))
    print(
        f"Walk-v0 ({mode} mode, terrain mix), {platform.processor() or platform.machine()}, {os.cpu_count()} cores, torch threads 1\n"
    )
    print("| algorithm | vec env | envs | env steps/s |")
    print("|---|---|---:|---:|")
    for algo, vec, n, rate in rows:
        print(f"| {algo} | {vec} | {n} | {rate:.0f} |")


if __name__ == "__main__":
    main()
