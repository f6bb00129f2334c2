"""Training throughput of the parkour baselines (issue 22): env steps per second of ``awesomedog train parkour``.

Rows: the bare Parkour-v0 on generated easy courses without a camera, with the privileged scan
(``observe_scan``), with the expert's camera; the expert alone (its camera and stack, what labels
BC/DAgger data); then each packaged config (``ppo`` = ppo-scan, ``bc`` = bc-depth, ``dagger`` =
dagger-depth) trained for ``--steps`` env steps by :func:`awesomedog_gym.train.parkour_trainer.train_parkour`
(PPO: its config's envs and rollouts, evaluation off, a warm start of ``--steps`` expert-labelled
steps first where the config has one, its own row; imitation: rounds of ``--steps / 2``, the fit
included). Torch on one thread. Prints a markdown table.

    .venv/bin/python benchmarks/parkour_train_throughput.py [--steps 4096] [--only ppo,bc,dagger]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np


def bare_env(steps: int, **kwargs) -> float:
    import gymnasium as gym

    import awesomedog_gym  # noqa: F401  (registers the envs)

    env = gym.make("AwesomeDog/Parkour-v0", track="generated", difficulty="easy", **kwargs)
    env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(np.array([0.6, 0.0, 1.0], dtype=np.float32))
        if term or trunc:
            env.reset()
    return steps / (time.perf_counter() - t0)


def expert_alone(steps: int) -> float:
    import gymnasium as gym

    import awesomedog_gym  # noqa: F401
    from awesomedog_gym.experts.expert_policy import ExpertPolicy

    env = gym.make("AwesomeDog/Parkour-v0", track="generated", difficulty="easy", **ExpertPolicy.env_kwargs())
    expert = ExpertPolicy.for_env(env)
    obs, _ = env.reset(seed=0)
    t0 = time.perf_counter()
    for _ in range(steps):
        obs, _, term, trunc, _ = env.step(expert.predict(obs)[0])
        if term or trunc:
            expert.reset()
            obs, _ = env.reset()
    return steps / (time.perf_counter() - t0)


def trained(algo: str, steps: int, folder: Path) -> dict:
    from awesomedog_gym.train.parkour_trainer import load_parkour_config, train_parkour

    cfg = {k: v for k, v in load_parkour_config(algo).items() if k not in ("source", "task", "algo")}
    if algo == "ppo":
        cfg["eval"] = {**cfg["eval"], "freq": 10**9}
        if cfg.get("warm_start"):
            imitation = {**cfg["warm_start"].get("imitation", {}), "steps_per_round": max(1, steps // 2)}
            cfg["warm_start"] = {**cfg["warm_start"], "timesteps": steps, "imitation": imitation}
    else:
        cfg["imitation"] = {**cfg["imitation"], "steps_per_round": max(1, steps // 2)}
    path = folder / f"{algo}.json"
    path.write_text(json.dumps(cfg))
    result = train_parkour(algo, timesteps=steps, out=folder / algo, config=path, progress_bar=False)
    n_envs = cfg.get("n_envs", 1) if algo == "ppo" else 1
    row = {"steps_per_s": result["steps_per_s"], "timesteps": result["timesteps"], "n_envs": n_envs}
    if "warm_start" in result:
        row["warm_start_steps_per_s"] = result["warm_start"]["timesteps"] / result["warm_start"]["wall_s"]
        row["warm_start_steps"] = result["warm_start"]["timesteps"]
    return row


def main() -> None:
    import torch

    from awesomedog_gym.provenance import machine

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=4096, help="env steps per training row")
    p.add_argument("--only", default="ppo,bc,dagger", help="which baselines to train")
    args = p.parse_args()
    torch.set_num_threads(1)
    rows = [
        ("Parkour-v0, no camera", f"{bare_env(2000, depth=False):.0f}"),
        ("Parkour-v0 + scan (observe_scan)", f"{bare_env(2000, depth=False, observe_scan=True):.0f}"),
        ("Parkour-v0 + expert camera (120x90 every 10 steps)", f"{bare_env(2000, depth=(120, 90), depth_every=10):.0f}"),
        ("expert driving (its camera + stack)", f"{expert_alone(1000):.0f}"),
    ]
    with tempfile.TemporaryDirectory() as tmp:
        for algo in [a for a in args.only.split(",") if a]:
            r = trained(algo, args.steps, Path(tmp))
            name = {"ppo": "ppo-scan", "bc": "bc-depth", "dagger": "dagger-depth"}[algo]
            if "warm_start_steps" in r:
                rows.append(
                    (
                        f"train {name}: warm start ({r['warm_start_steps']} expert-labelled steps)",
                        f"{r['warm_start_steps_per_s']:.0f}",
                    )
                )
            rows.append((f"train {name} ({r['timesteps']} steps, {r['n_envs']} env(s))", f"{r['steps_per_s']:.0f}"))
    print(f"machine: {machine()}; torch threads 1\n")
    print("| what | env steps/s |\n|---|---:|")
    for what, rate in rows:
        print(f"| {what} | {rate} |")


if __name__ == "__main__":
    main()
