"""Seed sweeps on Ray (train/sweep.py): each trial the single-run trainer, gathered in one table."""

import json

import numpy as np
import pytest

from awesomedog_gym.errors import UsageError
from awesomedog_gym.train.sweep import format_sweep, parse_seeds, run_sweep


def test_seeds_are_parsed_and_bad_ones_named():
    assert parse_seeds("0, 1,2") == [0, 1, 2]
    for text, word in (("0,x", "'x'"), ("1,1", "seed 1 twice"), ("-1", "'-1'"), ("", "''")):
        with pytest.raises(UsageError, match=word):
            parse_seeds(text)


def test_a_sweep_runs_each_seed_as_the_single_run_would(ray_cluster, tmp_path):
    from stable_baselines3 import PPO

    from awesomedog_gym.train.parkour_trainer import load_parkour_config

    cfg = {k: v for k, v in load_parkour_config("bc").items() if k not in ("source", "task", "algo")}
    cfg.update(imitation={**cfg["imitation"], "steps_per_round": 60, "epochs": 1}, max_episode_steps=60)
    config = tmp_path / "bc.json"
    config.write_text(json.dumps(cfg))
    rows = run_sweep("parkour", "bc", [0, 1], tmp_path / "sweep", {"timesteps": 60, "config": str(config)}, quiet=True)
    assert [r["seed"] for r in rows] == [0, 1] and all(r["timesteps"] == 60 for r in rows)
    assert all("action_error" in r for r in rows)
    weights = [PPO.load(r["model"], device="cpu").policy.state_dict()["action_net.weight"].numpy() for r in rows]
    assert not np.allclose(weights[0], weights[1])  # the seeds differ
    stored = json.loads((tmp_path / "sweep" / "sweep.json").read_text())
    assert [t["seed"] for t in stored["trials"]] == [0, 1] and "provenance" in stored["meta"]
    table = format_sweep(rows)
    assert "action_error" in table and table.count("model.zip") == 2
    # one Tune experiment, its state under out/tune (Tune's own records: one trial per seed)
    assert list((tmp_path / "sweep" / "tune").glob("experiment_state-*.json"))
    assert len([p for p in (tmp_path / "sweep" / "tune").iterdir() if p.is_dir()]) == 2


def test_a_failed_trial_is_a_row_naming_its_error(ray_cluster, tmp_path):
    rows = run_sweep(
        "parkour", "bc", [3], tmp_path / "sweep", {"timesteps": 10, "config": str(tmp_path / "none.json")}, quiet=True
    )
    assert rows[0]["seed"] == 3 and "does not exist" in rows[0]["error"], rows
    assert "failed" in format_sweep(rows)
