"""Suite evaluation at scale: jobs and seeds, the local pool and Ray, faults, interrupt and resume, the CLI.

Cheap by construction: the ``scripted`` policy (a constant command, no planner), no camera where the
library allows it, and episodes capped at 60 control steps (1.2 s of sim time), so a job costs its
env build; the pools cost their worker start-up.
"""

from __future__ import annotations

import json
import math

import pytest

from awesomedog_gym.metrics import wilson_interval
from awesomedog_gym.train import suite_eval
from awesomedog_gym.train.suite_eval import (
    EPISODE_SEED_STRIDE,
    REPORT_JITTER,
    FaultInjection,
    SuiteRun,
    report_lap_job,
    run_job,
    run_local,
    run_ray,
)
from awesomedog_gym.train.suite_results import ResultFile, load_for_resume, summarise_records, without_wall_clock

STEPS = 60
WALL = ("wall_time", "real_time_factor")


def tiny_run(**kw) -> SuiteRun:
    base = dict(
        suites=("test-easy",),
        courses=4,
        seed=7,
        policy="scripted",
        env_kwargs={"depth": False, "start_jitter": [0.05, 0.1]},
        max_steps=STEPS,
    )
    return SuiteRun(**{**base, **kw})


def no_wall(record: dict) -> dict:
    return {k: v for k, v in record.items() if k not in WALL}


def faults(marker_dir, plan: dict[int, tuple[str, int]]):
    """Job index -> FaultInjection(kind, attempts) for the jobs in ``plan``."""
    return lambda i: FaultInjection(str(marker_dir), kind=plan[i][0], attempts=plan[i][1], after_steps=20) if i in plan else None


# ----------------------------------------------------------------------------- jobs and records
def test_jobs_carry_the_documented_seeds_in_suite_course_episode_order():
    run = SuiteRun(suites=("test-easy", "test-medium"), courses=2, episodes_per_course=2, seed=5, policy="scripted")
    jobs = run.jobs()
    assert [j.index for j in jobs] == list(range(8))
    assert [(j.course["suite"], j.course["index"], j.episode, j.seed) for j in jobs] == [
        (s, i, e, 5 + i + e * EPISODE_SEED_STRIDE) for s in ("test-easy", "test-medium") for i in range(2) for e in range(2)
    ]
    assert EPISODE_SEED_STRIDE == 100_000  # the seed formula the CLI's help documents
    replay = SuiteRun(suites=("test-medium",), course_index=1, episodes_per_course=2, seed=5, policy="scripted").jobs()
    assert [(j.course, j.episode, j.seed) for j in replay] == [(j.course, j.episode, j.seed) for j in jobs[6:8]]


def test_a_job_record_is_the_episode_result_plus_its_course_and_repeats_exactly():
    job = tiny_run().jobs()[2]
    first, again = run_job(job), run_job(job)
    assert (first["job"], first["course"], first["episode"], first["seed"]) == (
        2,
        {**job.course, "generator_seed": 1_000_000_002, "difficulty": "easy"},
        0,
        9,
    )
    assert first["steps"] == STEPS and not first["finished"] and first["progress"] > 0.3
    assert no_wall(first) == no_wall(again)
    other_seed = run_job(tiny_run(seed=8).jobs()[2])
    assert other_seed["path_length"] != first["path_length"]  # the seed moves the spawn (start jitter)


def test_summary_counts_an_error_as_an_episode_that_did_not_finish():
    ok = {
        "finished": True,
        "lap_time": 40.0,
        "cones_hit": 0,
        "fell": False,
        "sim_time": 40.0,
        "wall_time": 4.0,
        "path_length": 30.0,
        "progress": 29.0,
        "steps": 2000,
        "physics_error": False,
        "extra": {},
        "seed": 0,
    }
    records = [
        {"job": 0, "course": {"suite": "test-easy", "index": 0}, "episode": 0, **ok},
        {"job": 1, "course": {"suite": "test-easy", "index": 1}, "episode": 0, **ok, "finished": False, "fell": True},
        {
            "job": 2,
            "course": {"suite": "test-hard", "index": 0},
            "episode": 0,
            "seed": 0,
            "error": "RuntimeError: x",
            "attempts": 2,
        },
    ]
    s = summarise_records(records)
    assert (s["episodes"], s["finished"], s["errors"], s["falls"]) == (3, 1, 1, 1)
    assert s["success_rate"] == pytest.approx(1 / 3) and s["mean_lap_time"] == 40.0
    assert s["by_suite"]["test-easy"]["success_rate"] == 0.5 and s["by_suite"]["test-hard"]["success_rate"] == 0.0
    assert s["by_suite"]["test-hard"]["errors"] == 1
    assert s["success_rate_ci95"] == pytest.approx(wilson_interval(1, 3)) and s["by_suite"]["test-easy"][
        "success_rate_ci95"
    ] == pytest.approx(wilson_interval(1, 2))
    assert summarise_records([])["success_rate_ci95"] is None  # the file written before the first record


# ----------------------------------------------------------------------------- local pool, faults
def test_local_pool_survives_killed_workers_and_records_a_course_that_fails_twice(tmp_path):
    """Job 1's worker is killed (SIGKILL) mid-course once: it is reported and re-run, its record that of
    an undisturbed run. Jobs 2 (raises twice) and 3 (killed twice) become error records."""
    run = tiny_run()
    plan = {1: ("kill", 1), 2: ("raise", 2), 3: ("kill", 2)}
    reports: list[str] = []
    arrived: list[int] = []
    records = run_local(
        run.jobs(fault=faults(tmp_path, plan)), workers=2, report=reports.append, on_record=lambda r: arrived.append(r["job"])
    )
    assert [r["job"] for r in records] == [0, 1, 2, 3] and sorted(arrived) == [0, 1, 2, 3]
    clean = run.jobs()
    assert no_wall(records[0]) == no_wall(run_job(clean[0]))  # the pool changes nothing
    assert no_wall(records[1]) == no_wall(run_job(clean[1]))  # nor does a re-run after the kill
    assert records[2]["error"] == "RuntimeError: injected fault" and records[2]["attempts"] == 2
    assert "died (killed by SIGKILL)" in records[3]["error"] and records[3]["attempts"] == 2
    assert records[2]["course"] == clean[2].course and records[3]["seed"] == clean[3].seed
    attempts = {i: len(list(tmp_path.glob(f"job{i}-attempt*"))) for i in plan}
    assert attempts == {1: 2, 2: 2, 3: 2}
    assert sum("test-easy/1" in m and "killed by SIGKILL" in m and "running it again" in m for m in reports) == 1
    assert sum("test-easy/3" in m and "recorded as an error" in m for m in reports) == 1


def test_local_pool_refuses_zero_workers():
    with pytest.raises(ValueError, match="--workers must be >= 1, got 0"):
        run_local(tiny_run().jobs(), workers=0)


# ----------------------------------------------------------------------------- Ray
def test_ray_gives_the_records_of_the_local_pool(ray_cluster, tmp_path):
    """One task per job on a local 2-CPU Ray; a worker killed mid-course is re-run by Ray's task retry,
    a job that raises twice becomes the same error record as in the pool."""
    run = tiny_run(courses=3)
    plan = {1: ("kill", 1), 2: ("raise", 2)}
    local = run_local(run.jobs(fault=faults(tmp_path / "local", plan)), workers=2, report=lambda m: None)
    arrived: list[int] = []
    remote = run_ray(
        run.jobs(fault=faults(tmp_path / "ray", plan)), on_record=lambda r: arrived.append(r["job"]), report=lambda m: None
    )
    assert ray_cluster.is_initialized()  # run_ray leaves a Ray it did not start running
    assert sorted(arrived) == [0, 1, 2]
    assert [no_wall(r) for r in remote] == [no_wall(r) for r in local]
    assert remote[2]["error"] == "RuntimeError: injected fault"
    assert len(list((tmp_path / "ray").glob("job1-attempt*"))) == 2  # killed once, run again


# ----------------------------------------------------------------------------- result file, resume
def test_the_result_file_holds_every_record_so_far_and_resume_checks_its_run(tmp_path):
    run = tiny_run()
    jobs = run.jobs()
    path = tmp_path / "out.json"
    f = ResultFile(path, run.to_dict(), len(jobs))
    f.write()
    f.add(run_job(jobs[1]))
    payload = json.loads(path.read_text())
    assert [r["job"] for r in payload["episodes"]] == [1] and payload["meta"]["complete"] is False
    assert payload["meta"]["provenance"]["versions"]["mujoco"]
    assert [r["job"] for r in load_for_resume(path, run.to_dict(), jobs)] == [1]
    with pytest.raises(ValueError, match="another run configuration: seed 7 there, 8 here"):
        load_for_resume(path, tiny_run(seed=8).to_dict(), jobs)


# ----------------------------------------------------------------------------- CLI
CLI_RUN = [
    "evaluate",
    "--suite",
    "test-easy",
    "--courses",
    "3",
    "--policy",
    "scripted",
    "--max-steps",
    str(STEPS),
    "--seed",
    "7",
    "--start-jitter",
    "0.05",
    "--workers",
    "2",
    "--quiet",
]


def test_cli_interrupted_run_resumes_to_the_json_of_an_uninterrupted_one(tmp_path, monkeypatch, capsys):
    from awesomedog_gym.cli import main

    full, cut = tmp_path / "full.json", tmp_path / "cut.json"
    assert main(CLI_RUN + ["--json", str(full)]) == 0
    out = capsys.readouterr().out
    assert "test-easy" in out and "not finished: 3 of 3" in out

    real = suite_eval.run_local

    def interrupted(jobs, workers=None, on_record=None, report=None):
        kept = []

        def stop_after_two(record):
            on_record(record)
            kept.append(record)
            if len(kept) == 2:
                raise KeyboardInterrupt  # as Ctrl-C after two records

        return real(jobs, workers, stop_after_two, report)

    monkeypatch.setattr(suite_eval, "run_local", interrupted)
    assert main(CLI_RUN + ["--json", str(cut)]) == 130
    err = capsys.readouterr().err
    assert "interrupted; 2 of 3 records kept" in err and f"--resume {cut}" in err
    partial = json.loads(cut.read_text())
    assert len(partial["episodes"]) == 2 and partial["meta"]["complete"] is False
    monkeypatch.setattr(suite_eval, "run_local", real)

    ran: list[int] = []
    monkeypatch.setattr(suite_eval, "run_local", lambda jobs, **kw: ran.extend(j.index for j in jobs) or real(jobs, **kw))
    assert main(CLI_RUN + ["--resume", str(cut)]) == 0
    assert len(ran) == 1  # only the missing job
    a, b = json.loads(full.read_text()), json.loads(cut.read_text())
    assert b["meta"]["complete"] is True
    assert without_wall_clock(a) == without_wall_clock(b)

    # The replay command printed for a failed record runs that record again.
    replay = next(line.split() for line in out.splitlines() if "--course-index 2" in line)
    assert replay[:2] == ["awesomedog", "evaluate"]
    one = tmp_path / "one.json"
    assert main(replay[1:] + ["--quiet", "--json", str(one)]) == 0
    again = json.loads(one.read_text())["episodes"]
    assert len(again) == 1
    assert {**no_wall(again[0]), "job": 2} == no_wall(a["episodes"][2])


STORED_RUN = ["--suite", "test-easy", "--courses", "4", "--policy", "scripted", "--max-steps", "60", "--seed", "7"]


def _result_file_of(tmp_path, name: str) -> str:
    """The (empty) result JSON of the run ``STORED_RUN`` describes, as the CLI would start it."""
    from awesomedog_gym.cli import build_parser
    from awesomedog_gym.train.suite_cli import build_run

    run = build_run(build_parser().parse_args(["evaluate", *STORED_RUN]))
    path = tmp_path / name
    ResultFile(path, run.to_dict(), len(run.jobs())).write()
    return str(path)


BAD_INPUT = [
    (["--suite", "no-such-suite"], "unknown suite 'no-such-suite'"),
    (["--suite", "test-extreme"], "unknown difficulty 'extreme'"),
    (["--suite", "test-medium", "--courses", "0"], "argument --courses: must be a whole number >= 1, got '0'"),
    (["--suite", "test-medium", "--courses", "201"], "suite 'test-medium' has 200 course(s)"),
    (["--suite", "test-medium", "--course-index", "200"], "course index 200 out of range for suite 'test-medium' (0..199)"),
    (["--suite", "course", "--course-index", "1"], "course index 1 out of range for suite 'course' (0..0)"),
    (["--suite", "course", "--course-index", "-1"], "argument --course-index: must be a whole number >= 0"),
    (["--suite", "test-medium", "--courses", "3", "--course-index", "1"], "--courses and --course-index: give one"),
    (["--suite", "test-medium", "--workers", "0"], "argument --workers: must be a whole number >= 1, got '0'"),
    (["--suite", "test-medium", "--episodes-per-course", "0"], "argument --episodes-per-course: must be a whole number >= 1"),
    (["--suite", "test-medium", "--max-steps", "0"], "argument --max-steps: must be a whole number >= 1"),
    (["--suite", "test-medium", "--env", "AwesomeDog/Walk-v0"], "a suite evaluation runs laps on AwesomeDog/Parkour-v0"),
    (["--suite", "test-medium", "--policy", "scripted", "--expert-config", "{}"], "go with --policy expert"),
    (["--suite", "test-medium", "--video", "lap.mp4"], "--video and --plot go without --suite"),
    (["--suite", "test-medium", "--policy", "nonsense"], "--policy: policy 'nonsense' is not 'expert'"),
    (["--suite", "test-medium", "--policy", "runs/none/model.zip"], "model file runs/none/model.zip does not exist"),
    (["--suite", "test-medium", "--policy", "@not_a_zip"], "not_a_zip.zip is not a stable-baselines3 model"),
    (["--suite", "test-medium", "--expert-config", '{"speed": 2}'], "unknown ExpertConfig field(s) speed"),
    (["--suite", "test-medium", "--odometry-noise", "-1"], "argument --odometry-noise: must be a finite number >= 0"),
    (["--suite", "test-medium", "--expert-config", "{bad"], "--expert-config: not valid JSON"),
    (["--suite", "test-medium", "--resume", "@missing"], "no such file"),
    (["--suite", "test-medium", "--resume", "@not_json"], "not a readable result JSON"),
    (["--suite", "test-medium", "--resume", "@not_a_zip"], "not the JSON of a suite evaluation"),
    ([*STORED_RUN[:-1], "8", "--resume", "@run"], "was written by another run configuration: seed 7 there, 8 here"),
    (
        [*STORED_RUN[:4], "--policy", "expert", *STORED_RUN[6:], "--resume", "@run"],
        "was written by another run configuration: policy 'scripted' there, 'expert' here",
    ),
    (
        ["--suite", "test-hard", *STORED_RUN[2:], "--resume", "@run"],
        "was written by another run configuration: suites ['test-easy'] there, ['test-hard'] here",
    ),
]


@pytest.mark.parametrize("argv, message", BAD_INPUT, ids=[" ".join(a) for a, _ in BAD_INPUT])
def test_cli_bad_input_is_one_line_exit_2(argv, message, tmp_path, run_cli):
    not_a_zip = tmp_path / "not_a_zip.zip"
    not_a_zip.write_text("{}")
    not_json = tmp_path / "not_json.json"
    not_json.write_text("{truncated")
    files = {
        "@not_a_zip": str(not_a_zip),
        "@not_json": str(not_json),
        "@missing": str(tmp_path / "missing.json"),
        "@run": _result_file_of(tmp_path, "run.json"),
    }
    code, out, err = run_cli(["evaluate", *[files.get(a, a) for a in argv], "--quiet"])
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("awesomedog evaluate: ") and "Traceback" not in err, err
    assert message in lines[0]
    assert out == ""


def test_a_report_lap_job_is_the_suite_runs_replay_of_that_course():
    """The job that failure_census.py and lap_trace.py replay is the one `evaluate --suite S
    --course-index I --seed K --start-jitter 0.1 --start-jitter-deg 10` runs."""
    job = report_lap_job("train-medium", 7, seed=3, odometry_noise=0.03, expert_config={"control": {}})
    replay = SuiteRun(
        ("train-medium",),
        course_index=7,
        seed=3,
        env_kwargs={"start_jitter": [0.1, math.radians(10.0)], "odometry_noise": 0.03},
        expert_config={"control": {}},
    ).jobs()[0]
    assert job == replay and job.seed == 10 and job.course["index"] == 7
    assert REPORT_JITTER == (0.1, math.radians(10.0))
    assert "odometry_noise" not in report_lap_job("train-medium", 7).env_kwargs  # exact odometry by default
