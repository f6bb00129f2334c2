"""The leaderboard (train/leaderboard.py): agents on the same courses and seeds, one table, JSON and plot."""

import json

import gymnasium as gym
import pytest

import awesomedog_gym  # noqa: F401  (registers the envs)
from awesomedog_gym.errors import UsageError
from awesomedog_gym.train.leaderboard import agent_row, paired_lap_difference, parse_agent, relative_lap_time


def _record(index, finished, lap, fell=False, cones=0):
    return {
        "job": index,
        "course": {"suite": "test-easy", "index": index, "generator_seed": 1_000_000_000 + index, "difficulty": "easy"},
        "episode": 0,
        "seed": index,
        "finished": finished,
        "lap_time": lap,
        "cones_hit": cones,
        "fell": fell,
        "sim_time": lap,
        "wall_time": 1.0,
        "path_length": 10.0,
        "progress": 10.0,
        "steps": 100,
        "physics_error": False,
        "extra": {},
    }


def test_lap_time_is_compared_on_the_courses_both_finished():
    agent = [_record(0, True, 11.0), _record(1, True, 12.0), _record(2, True, 13.0), _record(3, False, 30.0)]
    expert = [_record(0, True, 10.0), _record(1, True, 10.0), _record(2, False, 40.0), _record(3, True, 20.0)]
    ratio, both = relative_lap_time(agent, expert)
    assert both == 2 and ratio == pytest.approx(11.5 / 10.0)
    assert relative_lap_time(agent, [_record(9, True, 5.0)]) == (None, 0)


def test_the_paired_lap_difference_has_an_interval_that_excludes_zero_only_for_a_consistent_gain():
    expert = [_record(i, True, 40.0 + 5 * i) for i in range(6)]  # courses of very different lengths
    faster = [_record(i, True, 40.0 + 5 * i - 2.0 + (0.2 if i % 2 else -0.2)) for i in range(6)]
    mean, (lo, hi) = paired_lap_difference(faster, expert)
    assert mean == pytest.approx(-2.0) and lo < -2.0 < hi < 0.0  # 2 s faster on each course: significant
    noisy = [_record(i, True, 40.0 + 5 * i + (3.0 if i % 2 else -3.0)) for i in range(6)]
    mean, (lo, hi) = paired_lap_difference(noisy, expert)
    assert mean == pytest.approx(0.0) and lo < 0.0 < hi
    assert paired_lap_difference([_record(0, False, 9.0)], expert) is None
    assert paired_lap_difference([_record(0, True, 41.0)], expert) == (pytest.approx(1.0), None)  # one course: no spread


def test_an_agents_row_counts_success_clean_laps_and_falls():
    records = [_record(0, True, 11.0), _record(1, True, 12.0, cones=2), _record(2, False, 5.0, fell=True), _record(3, False, 9.0)]
    records.append({"job": 4, "course": _record(4, False, 0)["course"], "episode": 0, "seed": 4, "error": "boom", "attempts": 2})
    row = agent_row(parse_agent("expert"), records, records)
    assert row["episodes"] == 5 and row["errors"] == 1
    assert row["success_rate"] == pytest.approx(2 / 5) and row["clean_rate"] == pytest.approx(1 / 5)
    assert row["fall_rate"] == pytest.approx(1 / 5)
    assert row["mean_lap_time"] == pytest.approx(11.5)
    assert row["mean_lap_time_ci95"] == pytest.approx([11.5 - 1.96 * 0.5, 11.5 + 1.96 * 0.5])  # sd 0.71 / sqrt(2)
    lo, hi = row["fall_rate_ci95"]
    assert lo < 1 / 5 < hi
    assert row["lap_time_vs_expert"] == pytest.approx(1.0) and row["both_finished"] == 2
    assert row["lap_time_diff_vs_expert"] == pytest.approx(0.0)


def _untrained_student(path, depth=(32, 24)):
    """A parkour model as the trainer saves it (a PPO student and its metadata), untrained."""
    from awesomedog_gym.train.imitation import make_student
    from awesomedog_gym.train.metadata import write_metadata
    from awesomedog_gym.train.student_view import student_env_kwargs

    env = gym.make("AwesomeDog/Parkour-v0", **student_env_kwargs(depth))
    make_student(env.observation_space, env.action_space).save(path)
    write_metadata(
        path,
        {
            "task": "parkour",
            "algo": "ppo",
            "trained_by": "bc",
            "env_id": "AwesomeDog/Parkour-v0",
            "observation_kwargs": {**student_env_kwargs(depth), "observe_scan": False},
        },
    )
    env.close()
    return path


def test_shipped_agents_are_found_by_name(tmp_path, monkeypatch):
    import awesomedog_gym.train.shipped as shipped

    _untrained_student(tmp_path / "tiny-student.zip")
    monkeypatch.setattr(shipped, "agents_dir", lambda: tmp_path)
    agent = parse_agent("tiny-student")
    assert agent.policy == str(tmp_path / "tiny-student.zip") and agent.settings["trained_by"] == "bc"
    with pytest.raises(UsageError, match="shipped agents: tiny-student"):
        parse_agent("ppo-scan")


def test_the_leaderboard_runs_every_agent_on_the_same_courses_and_seeds(run_cli, tmp_path):
    model = _untrained_student(tmp_path / "student.zip")
    (tmp_path / "fast.json").write_text(json.dumps({"control": {"controller": {"max_speed": 0.8}}}))
    out, png = tmp_path / "board.json", tmp_path / "board.png"
    argv = ["compare", "--suite", "test-easy", "--courses", "2", "--workers", "2", "--max-steps", "40", "--seed", "5"]
    code, stdout, err = run_cli(
        [*argv, "expert", f"expert:config={tmp_path / 'fast.json'}", model, "--json", out, "--plot", png, "--quiet"]
    )
    assert code == 0, err
    board = json.loads(out.read_text())
    assert board["suite"] == "test-easy" and board["courses"] == 2 and board["reference"] == "expert"
    assert [a["agent"] for a in board["agents"]] == ["expert", f"expert:config={tmp_path / 'fast.json'}", str(model)]
    runs = [[(r["course"]["index"], r["seed"], r["steps"]) for r in a["records"]] for a in board["agents"]]
    assert runs[0] == runs[1] == runs[2] == [(0, 5, 40), (1, 6, 40)]
    assert board["agents"][1]["settings"]["expert_config"] == {"control": {"controller": {"max_speed": 0.8}}}
    assert board["agents"][2]["settings"]["observation_kwargs"]["depth"] == [32, 24]
    for key in ("success_rate", "clean_rate", "fall_rate", "mean_lap_time", "episodes"):
        assert key in board["agents"][0]
    assert board["meta"]["provenance"]["versions"]["mujoco"]
    assert png.stat().st_size > 10_000
    assert "lap vs expert" in stdout and "settings:" in stdout


def test_a_model_is_shipped_with_its_leaderboard_results_inside(tmp_path):
    from awesomedog_gym.train.loading import load_sb3_policy
    from awesomedog_gym.train.metadata import read_metadata
    from awesomedog_gym.train.shipped import ship

    model = _untrained_student(tmp_path / "student.zip")
    entry = {
        "agent": "student",
        "policy": str(model),
        "episodes": 4,
        "success_rate": 0.5,
        "clean_rate": 0.25,
        "mean_lap_time": 30.0,
    }
    board = tmp_path / "board.json"
    board.write_text(
        json.dumps({"suite": "test-easy", "courses": 4, "seed": 0, "agents": [{"agent": "expert", "policy": "expert"}, entry]})
    )
    shipped = ship(model, "tiny-student", [board], folder=tmp_path / "agents")
    meta = read_metadata(shipped)
    assert meta["shipped_as"] == "tiny-student" and meta["trained_by"] == "bc"
    (evaluation,) = meta["evaluation"]
    assert (evaluation["suite"], evaluation["courses"], evaluation["agent"]) == ("test-easy", 4, "student")
    assert (evaluation["success_rate"], evaluation["clean_rate"], evaluation["mean_lap_time"]) == (0.5, 0.25, 30.0)
    env = gym.make("AwesomeDog/Parkour-v0", **meta["observation_kwargs"])
    assert load_sb3_policy(str(shipped), env) is not None  # SB3 loads the shipped copy
    other = tmp_path / "other.json"
    other.write_text(json.dumps({"suite": "test-easy", "agents": [{"agent": "expert", "policy": "expert"}]}))
    with pytest.raises(ValueError, match="has no agent run from"):
        ship(model, "tiny-student", [other], folder=tmp_path / "agents")
    with pytest.raises(ValueError, match="lower-case words"):
        ship(model, "Tiny_Student", [board], folder=tmp_path / "agents")


def test_the_leaderboard_plot_takes_a_perfect_rate_whose_interval_rounds_below_it(tmp_path):
    """A 100% success rate's Wilson upper end can come out a hair under 1.0; the error bar is clipped, not refused."""
    from awesomedog_gym.train.leaderboard import plot_leaderboard

    rows = [
        {
            "agent": "expert",
            "success_rate": 1.0,
            "success_rate_ci95": [0.963, 0.9999999999999999],
            "fall_rate": 0.0,
            "lap_time_vs_expert": 1.0,
        },
        {
            "agent": "student",
            "success_rate": 0.04,
            "success_rate_ci95": [0.016, 0.098],
            "fall_rate": 0.55,
            "lap_time_vs_expert": 2.4,
        },
    ]
    path = plot_leaderboard(rows, tmp_path / "board.png", "test")
    assert path.stat().st_size > 10_000


def test_every_shipped_agent_loads_by_name_and_drives_its_env():
    from awesomedog_gym.metrics import run_episode
    from awesomedog_gym.train.metadata import read_metadata
    from awesomedog_gym.train.policies import make_env_and_policy
    from awesomedog_gym.train.shipped import shipped_agents

    agents = shipped_agents()
    assert {"ppo-scan", "bc-depth", "dagger-depth", "residual-ab2"} <= set(agents) and list(agents) == sorted(agents)
    for name, path in agents.items():
        meta = read_metadata(path)
        assert meta["shipped_as"] == name and path.stat().st_size < 5_000_000
        if meta["task"] == "residual":  # a gait: the expert drives it, measured on test-medium
            assert {e["suite"] for e in meta["evaluation"]} == {"test-medium"}
            spec = f"expert:gait={name},fallback=amplitude"
        else:
            assert {e["suite"] for e in meta["evaluation"]} == {"test-easy", "test-medium"}
            spec = name
        env, policy = make_env_and_policy(spec, max_steps=5)
        assert run_episode(env, policy, seed=0).steps == 5
        env.close()


def test_a_shipped_gait_is_refused_as_an_agent_with_one_line(run_cli):
    code, _, err = run_cli(["compare", "--suite", "test-easy", "--courses", "1", "residual-ab2"])
    assert code == 2 and len(err.strip().splitlines()) == 1 and "residual-ab2" in err
