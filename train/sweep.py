"""Several seeds of one training run as a Ray Tune experiment (``awesomedog train TASK --seeds 0,1,2 [--ray-address ADDR]``).

Each trial (1 CPU) runs the same trainer as a single run
(:func:`awesomedog_gym.train.parkour_trainer.train_parkour` for ``parkour``,
:func:`awesomedog_gym.train.trainer.train` for the gaits) with its own seed into ``out/seed<S>``;
the seeds are Tune's grid (``tune.grid_search``), Tune's own records of the experiment go to
``out/tune/``, and the driver gathers one row per trial into one table and ``out/sweep.json`` (with
provenance). Local Ray by default (one trial per usable core at a time), a cluster at
``--ray-address``; a Ray already initialised in the process is used as it is. The nodes need this
package installed (``pip install 'awesomedog-gym[distributed]'``: Ray with Tune).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from awesomedog_gym.errors import UsageError

#: One thread per trial for OpenMP, OpenBLAS and MKL: the trials are the parallelism.
THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def parse_seeds(text: str) -> list[int]:
    """``"0,1,2"`` -> ``[0, 1, 2]``: distinct whole numbers >= 0; a :class:`UsageError` names a bad one."""
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        if not part.isdigit():
            raise UsageError(f"--seeds {text!r}: {part!r} is not a whole number >= 0 (e.g. --seeds 0,1,2)")
        if int(part) in seeds:
            raise UsageError(f"--seeds {text!r}: seed {part} twice")
        seeds.append(int(part))
    return seeds


def trial_summary(task: str, result: dict[str, Any], out: Path) -> dict[str, Any]:
    """What the table shows of one finished run: steps, time, throughput and its last measure of skill."""
    import numpy as np

    row: dict[str, Any] = {
        "out": str(out),
        "model": result["model_path"],
        "timesteps": result["timesteps"],
        "wall_s": result["wall_s"],
        "steps_per_s": result["steps_per_s"],
    }
    if result.get("rounds"):
        last = result["rounds"][-1]
        row.update(loss=last["loss"], action_error=last["action_error"])
    npz = out / "eval" / "evaluations.npz"
    if npz.is_file():
        with np.load(npz) as d:
            row["eval_return"] = float(d["results"][-1].mean())
    if "evaluation" in result:
        row["speed_error_ratio"] = result["evaluation"]["overall"]["speed_error_ratio"]
    return row


def run_trial(task: str, algo: str, seed: int, out: str, train_kwargs: dict[str, Any]) -> dict[str, Any]:
    """One trial, in a Ray worker: the single-run trainer with this seed (torch on one thread)."""
    import torch

    torch.set_num_threads(1)
    out_dir = Path(out)
    if task == "parkour":
        from awesomedog_gym.train.parkour_trainer import train_parkour

        result = train_parkour(algo, seed=seed, out=out_dir, progress_bar=False, **train_kwargs)
    else:
        from awesomedog_gym.train.trainer import train

        result = train(task, algo=algo, seed=seed, out=out_dir, progress_bar=False, **train_kwargs)
    return {"seed": seed, **trial_summary(task, result, out_dir)}


def _tune_trial(config: dict[str, Any]) -> None:
    """Tune's trainable: :func:`run_trial` with the trial's seed into ``out/seed<S>``; its row is the trial's one report."""
    from ray import tune

    os.environ.update(THREAD_ENV)  # Tune sets no env vars per trial: the trial does, whoever started Ray
    seed = config["seed"]
    tune.report(
        {"row": run_trial(config["task"], config["algo"], seed, str(Path(config["out"]) / f"seed{seed}"), config["train"])}
    )


def run_sweep(
    task: str,
    algo: str,
    seeds: list[int],
    out: str | Path,
    train_kwargs: dict[str, Any],
    address: str | None = None,
    quiet: bool = False,
) -> list[dict[str, Any]]:
    """Every seed as a trial of one Tune experiment (see the module docstring); rows sorted by seed,
    also in ``out/sweep.json``; a trial that failed is a row with its ``error``."""
    try:
        import ray
        from ray import tune
    except ImportError:
        raise UsageError("--seeds runs its trials on Ray Tune: pip install 'awesomedog-gym[distributed]'") from None

    from awesomedog_gym.provenance import write_result_json

    out = Path(out).resolve()  # trials run in their own working directories
    kwargs = {k: (str(Path(v).resolve()) if k == "config" and v is not None else v) for k, v in train_kwargs.items()}
    started = not ray.is_initialized()
    if started:
        try:
            ray.init(address=address, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
        except Exception as exc:  # Ray raises several kinds for an address it cannot reach
            raise UsageError(f"--ray-address {address}: cannot start or reach Ray ({type(exc).__name__}: {exc})") from None
    space = {"task": task, "algo": algo, "seed": tune.grid_search(list(seeds)), "out": str(out), "train": kwargs}
    tuner = tune.Tuner(
        tune.with_resources(_tune_trial, {"cpu": 1}),
        param_space=space,
        run_config=tune.RunConfig(name="tune", storage_path=str(out), verbose=0 if quiet else 1),
    )
    try:
        results = tuner.fit()
    finally:
        if started:
            ray.shutdown()
    rows: list[dict[str, Any]] = []
    for result in results:
        seed = result.config["seed"]
        if result.error is not None:
            cause = getattr(result.error, "cause", None) or result.error
            rows.append({"seed": seed, "error": f"{type(cause).__name__}: {cause}"})
            continue
        rows.append(result.metrics["row"])
    rows.sort(key=lambda r: r["seed"])
    write_result_json(out / "sweep.json", {"task": task, "algo": algo, "seeds": seeds, "train": train_kwargs, "trials": rows})
    return rows


def format_sweep(rows: list[dict[str, Any]]) -> str:
    """One row per trial; the skill columns the runs have (eval return, imitation loss and action error, speed-error ratio)."""
    extra = [k for k in ("eval_return", "loss", "action_error", "speed_error_ratio") if any(k in r for r in rows)]
    head = f"{'seed':>5} {'steps':>9} {'min':>6} {'steps/s':>8} " + " ".join(f"{k:>17}" for k in extra) + "  model"
    lines = [head, "-" * len(head)]
    for r in rows:
        if "error" in r:
            lines.append(f"{r['seed']:>5} failed: {r['error']}")
            continue
        cells = " ".join(f"{r[k]:>17.4f}" if r.get(k) is not None else f"{'-':>17}" for k in extra)
        lines.append(
            f"{r['seed']:>5} {r['timesteps']:>9} {r['wall_s'] / 60:>6.1f} {r['steps_per_s']:>8.0f} {cells}  {r['model']}"
        )
    return "\n".join(lines)
