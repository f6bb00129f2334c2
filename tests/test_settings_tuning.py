"""Expert settings tuned for a gait (train/settings_tuning.py): the clean-lap cost, the choice, bad input."""

import json

import pytest

from awesomedog_gym.errors import UsageError
from awesomedog_gym.train.settings_tuning import (
    DEFAULT_CANDIDATES,
    LAP_LIMIT_S,
    check_training_suites,
    clean_lap_cost,
    fall_guard,
    format_tuning,
    lap_cost,
    load_candidates,
    pick_best,
)


def _lap(finished=True, lap=40.0, cones=0, fell=False, error=None):
    record = {"finished": finished, "lap_time": lap, "cones_hit": cones, "fell": fell}
    if error:
        record["error"] = error
    return record


def test_a_lap_that_is_not_finished_clean_costs_the_lap_limit():
    assert lap_cost(_lap(lap=42.5)) == 42.5
    assert lap_cost(_lap(cones=1)) == LAP_LIMIT_S == 180.0
    assert lap_cost(_lap(finished=False, lap=12.0, fell=True)) == LAP_LIMIT_S
    assert lap_cost(_lap(error="worker died")) == LAP_LIMIT_S
    assert clean_lap_cost([_lap(lap=40.0), _lap(lap=50.0), _lap(finished=False)]) == pytest.approx((40 + 50 + 180) / 3)
    with pytest.raises(ValueError):
        clean_lap_cost([])


def test_a_faster_setting_that_fails_more_laps_loses():
    safe = {"clean_lap_cost": clean_lap_cost([_lap(lap=50.0)] * 10)}  # 50 s, every lap clean
    fast = {"clean_lap_cost": clean_lap_cost([_lap(lap=40.0)] * 9 + [_lap(finished=False)])}  # 36 + 18 = 54 s
    faster = {"clean_lap_cost": clean_lap_cost([_lap(lap=40.0)] * 10)}
    assert pick_best([safe, fast]) == 0
    assert pick_best([safe, fast, faster]) == 2
    assert pick_best([safe, dict(safe)]) == 0  # a tie: the earlier candidate (the defaults come first)


def test_the_shipped_candidates_start_with_the_defaults_and_are_valid_settings():
    candidates = load_candidates(DEFAULT_CANDIDATES)
    assert candidates[0].name == "defaults" and candidates[0].overrides == {}
    assert len({c.name for c in candidates}) == len(candidates) >= 4


def test_a_bad_candidate_file_is_named(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"candidates": {"fast": {"control": {"controller": {"max_sped": 1.0}}}}}))
    with pytest.raises(UsageError, match="candidate 'fast'.*max_sped"):
        load_candidates(bad)
    bad.write_text(json.dumps({"candidates": {}}))
    with pytest.raises(UsageError, match="at least one"):
        load_candidates(bad)
    with pytest.raises(UsageError, match="no such file"):
        load_candidates(tmp_path / "missing.json")


def test_tuning_refuses_the_held_out_suites():
    check_training_suites(("train-easy", "train-medium"))
    with pytest.raises(UsageError, match="test-medium"):
        check_training_suites(("train-medium", "test-medium"))


def test_tune_picks_the_setting_with_the_cheaper_clean_laps_and_writes_it(run_cli, tmp_path):
    crawl = {"control": {"controller": {"max_speed": 0.3}, "speed_limits": {"corner_speed": [0.2, 0.3]}}}
    candidates = tmp_path / "candidates.json"
    candidates.write_text(json.dumps({"candidates": {"crawl": crawl, "defaults": {}}}))
    out, chosen, png = tmp_path / "tune.json", tmp_path / "chosen.json", tmp_path / "tune.png"
    code, stdout, err = run_cli(
        ["tune", "scripted", "--suite", "train-easy", "--courses", "1", "--workers", "2", "--candidates", candidates]
        + ["--json", out, "--write-config", chosen, "--plot", png, "--max-extra-falls", "0", "--quiet"]
    )
    assert code == 0, err
    result = json.loads(out.read_text())
    crawl_row, default_row = result["candidates"]
    assert crawl_row["records"][0]["seed"] == default_row["records"][0]["seed"]  # the same course and seed
    assert crawl_row["records"][0]["finished"] and default_row["records"][0]["finished"]
    assert crawl_row["clean_lap_cost"] > default_row["clean_lap_cost"]  # 0.3 m/s laps are slower
    assert result["chosen"] == {"name": "defaults", "overrides": {}}
    assert result["fall_guard"] == {"max_extra_falls": 0, "reference": "crawl", "eligible": ["crawl", "defaults"]}
    assert json.loads(chosen.read_text()) == {}
    assert result["meta"]["provenance"]["versions"]["mujoco"]
    assert "chosen: defaults" in stdout
    assert png.stat().st_size > 10_000


def _row(name, falls_by_suite, cost):
    """A tune row: ``falls_by_suite`` suite -> list of fell flags, one lap each."""
    records = [
        {"course": {"suite": suite, "index": k}, "fell": fell, "finished": not fell, "lap_time": 40.0, "cones_hit": 0}
        for suite, flags in falls_by_suite.items()
        for k, fell in enumerate(flags)
    ]
    falls = sum(r["fell"] for r in records)
    rates = {"success_rate": 1 - falls / len(records), "clean_rate": 1 - falls / len(records), "mean_lap_time": 40.0}
    by_suite = {suite: {"falls": sum(flags)} for suite, flags in falls_by_suite.items()}
    return {"agent": name, "records": records, "by_suite": by_suite, "clean_lap_cost": cost, "falls": falls, **rates}


def test_the_fall_guard_keeps_a_cheaper_setting_that_falls_more_on_one_suite_from_being_chosen():
    defaults = _row("defaults", {"train-medium": [False] * 4, "train-hard": [True, False, False, False]}, 80.0)
    # cheaper, with the same total falls, but one more on train-hard: a per-suite guard must see it
    faster = _row("faster", {"train-medium": [False] * 4, "train-hard": [True, True, False, False]}, 70.0)
    cautious = _row("cautious", {"train-medium": [False] * 4, "train-hard": [False] * 4}, 75.0)
    rows = [defaults, faster, cautious]
    assert pick_best(rows) == 1  # no guard: the lowest cost
    assert fall_guard(rows, 0) == [True, False, True]
    assert pick_best(rows, fall_guard(rows, 0)) == 2
    assert fall_guard(rows, 1) == [True, True, True]
    assert pick_best(rows, fall_guard(rows, 1)) == 1
    assert pick_best([faster], fall_guard([faster], 0)) == 0  # the reference itself is always eligible
    table = format_tuning(rows, 2, fall_guard(rows, 0), 0)
    assert "x faster" in table and "* cautious" in table and "(train-medium / train-hard)" in table
    assert "1 (0 / 1)" in table.splitlines()[2] and "2 (0 / 2)" in table.splitlines()[3]
    with pytest.raises(ValueError, match="whole number"):
        fall_guard(rows, -1)
    with pytest.raises(ValueError, match="other suites"):
        fall_guard([defaults, _row("easy", {"train-easy": [False]}, 1.0)], 0)


def test_tune_refuses_a_negative_fall_allowance(run_cli):
    code, _, err = run_cli(["tune", "scripted", "--suite", "train-easy", "--max-extra-falls", "-1"])
    assert code != 0 and "--max-extra-falls" in err and "Traceback" not in err
