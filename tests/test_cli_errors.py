"""Bad input on the command line: one line on stderr naming the problem, exit code 2, no traceback.

Each row runs ``awesomedog ARGS`` in this process (``main``); the rows fail before a lap is driven
(most before any MuJoCo model is built). ``{tmp}`` in a row is a folder holding ``notzip.zip``
(text, not a zip archive), ``file.txt``, ``bad.json`` (not JSON), ``badtrack.json`` (a track
file without its fields) and training configs with a misspelt env keyword and hyperparameter.
"""

import json
import subprocess
import sys

import numpy as np
import pytest

ROWS = [
    # (argv, a word the message must contain)
    ([], "verb"),
    (["fly"], "invalid choice"),
    # drive
    (["drive", "--track", "no_such_track"], "no_such_track"),
    (["drive", "--seed", "-1"], "--seed"),
    (["drive", "--seed", "abc"], "whole number"),
    # evaluate: suite-only options without --suite
    (["evaluate", "--courses", "5"], "--courses goes with --suite"),
    (["evaluate", "--workers", "2", "--ray"], "--workers, --ray go with --suite"),
    # render
    (["render", "--width", "-5"], "--width"),
    (["render", "--height", "0"], "--height"),
    (["render", "--seconds", "-1"], "--seconds"),
    (["render", "--seconds", "nan"], "--seconds"),
    (["render", "--out", "{tmp}"], "is a directory"),
    (["render", "--out", "{tmp}/file.txt/dog.png"], "not a directory"),
    (["render", "--camera", "nope", "--out", "{tmp}/dog.png"], "camera_name 'nope'"),
    (["render", "--width", "5000", "--out", "{tmp}/dog.png"], "width"),
    # map
    (["map", "--seconds", "-1"], "--seconds"),
    (["map", "--out", "{tmp}/file.txt"], "not a directory"),
    (["map", "--backend", "voxels"], "invalid choice"),
    (["map", "--track", "no_such_track", "--out", "{tmp}/maps"], "no_such_track"),
    # course
    (["course", "--png", "{tmp}/c.png"], "give one of"),
    (["course", "--suite", "test-easy"], "nothing to write"),
    (["course", "--suite", "test-nope", "--png", "{tmp}/c.png"], "unknown suite 'test-nope'"),
    (["course", "--suite", "test-easy", "--index", "-1", "--png", "{tmp}/c.png"], "--index"),
    (["course", "--track", "{tmp}/badtrack.json", "--png", "{tmp}/c.png"], "badtrack.json"),
    (["course", "--suite", "test-easy", "--out", "{tmp}"], "is a directory"),
    # evaluate
    (["evaluate", "--track", "no_such_track"], "no_such_track"),
    (["evaluate", "--track", "{tmp}/badtrack.json"], "badtrack.json"),
    (["evaluate", "--policy", "{tmp}/notzip.zip"], "not a readable zip"),
    (["evaluate", "--policy", "{tmp}/missing.zip"], "--policy"),
    (["evaluate", "--odometry-noise", "-1"], "--odometry-noise"),
    (["evaluate", "--odometry-noise", "nan"], "--odometry-noise"),
    (["evaluate", "--odometry-z-noise", "-0.1"], "--odometry-z-noise"),
    (["evaluate", "--start-jitter", "nan"], "--start-jitter"),
    (["evaluate", "--start-jitter-deg", "-5"], "--start-jitter-deg"),
    (["evaluate", "--episodes", "0"], "--episodes"),
    (["evaluate", "--episodes", "-1"], "--episodes"),
    (["evaluate", "--seed", "-3"], "--seed"),
    (["evaluate", "--video-every", "0"], "--video-every"),
    (["evaluate", "--json", "{tmp}/file.txt/out.json"], "not a directory"),
    (["evaluate", "--expert-config", "{bad"], "not valid JSON"),
    (["evaluate", "--expert-config", "[0.3, 1.0]"], "must be an object"),
    (["evaluate", "--expert-config", '{"speed": 2}'], "unknown ExpertConfig field"),
    (["evaluate", "--env", "Nope-v0"], "unknown env 'Nope-v0'"),
    (["evaluate", "--env", "AwesomeDog/Walk-v0"], "has no track"),
    (["evaluate", "--gait", "{tmp}/missing.zip"], "does not exist"),
    (["evaluate", "--gait-fallback", "amplitude"], "--gait-fallback goes with --gait"),
    (["evaluate", "--bogus"], "unrecognized arguments"),
    # train
    (["train", "walk"], "invalid choice"),
    (["train", "gait", "--algo", "dqn"], "invalid choice"),
    (["train", "gait", "--timesteps", "-5"], "--timesteps"),
    (["train", "gait", "--n-envs", "0"], "--n-envs"),
    (["train", "gait", "--max-minutes", "0"], "--max-minutes"),
    (["train", "gait", "--torch-threads", "0"], "--torch-threads"),
    (["train", "gait", "--out", "{tmp}/file.txt"], "not a directory"),
    (["train", "gait", "--config", "{tmp}/missing.json"], "does not exist"),
    (["train", "gait", "--config", "{tmp}/bad.json"], "not valid JSON"),
    (["train", "gait", "--config", "{tmp}/bad_env.json", "--out", "{tmp}/run"], "'terrian'"),
    (["train", "residual", "--config", "{tmp}/bad_hyperparams.json", "--out", "{tmp}/run"], "'n_stepz'"),
    (["train", "gait", "--timesteps", "100", "--stop-at-steps", "5000", "--out", "{tmp}/run"], "stop_at_steps"),
    # compare
    (["compare"], "POLICY"),
    (["compare", "nope"], "'nope'"),
    (["compare", "expert", "--episodes", "0"], "--episodes"),
    (["compare", "expert", "--max-steps", "0"], "--max-steps"),
    (["compare", "expert", "--env", "Nope-v0"], "unknown env"),
    (["compare", "expert", "--env", "AwesomeDog/Walk-v0"], "the expert drives the parkour envs"),
    (["compare", "expert", "--env-kwargs", "{bad"], "--env-kwargs"),
    (["compare", "expert", "--env-kwargs", '{"depht": 1}'], "'depht'"),
    (["compare", "expert", "--env-kwargs", '{"odometry_noise": -1}'], "odometry_noise"),
    (["compare", "expert", "--expert-config", '{"speed": 2}'], "unknown ExpertConfig field"),
    (["compare", "scripted", "--runs", "{tmp}/no_run"], "does not exist"),
    (["compare", "{tmp}/notzip.zip"], "not a readable zip"),
    (["compare", "expert:gait={tmp}/missing.zip"], "does not exist"),
    (["compare", "expert:gate=m.zip"], "expected expert:gait=PATH"),
    (["compare", "--courses", "3", "expert"], "--courses and --workers go with --suite"),
    # compare --suite: the leaderboard
    (["compare", "--suite", "test-easy", "nope"], "'nope'"),
    (["compare", "--suite", "test-easy", "ppo-nope"], "shipped agents"),
    (["compare", "--suite", "", "expert"], "--suite: no suite named"),
    (["compare", "--suite", ",", "expert"], "--suite: no suite named"),
    (["compare", "--suite", "test-nope", "expert"], "unknown suite 'test-nope'"),
    (["compare", "--suite", "test-easy", "--courses", "5000", "expert"], "--courses 5000"),
    (["compare", "--suite", "test-easy", "--workers", "0", "expert"], "--workers"),
    (["compare", "--suite", "test-easy", "expert:config={tmp}/missing.json"], "does not exist"),
    (["compare", "--suite", "test-easy", "expert:config={tmp}/bad.json"], "not valid JSON"),
    (["compare", "--suite", "test-easy", "expert:fallback=amplitude"], "a fallback goes with a gait"),
    (["compare", "--suite", "test-easy", "--env", "AwesomeDog/Walk-v0", "expert"], "runs laps on"),
    (["compare", "--suite", "test-easy", "{tmp}/walk_gait.zip"], "as a gait"),
    (["compare", "--suite", "test-easy", "{tmp}/wrong_layout.zip"], "was trained for observations"),
    # train parkour
    (["train", "parkour", "--algo", "sac"], "--algo sac"),
    (["train", "gait", "--algo", "dagger"], "bc and dagger"),
    (["train", "parkour", "--algo", "dagger", "--n-envs", "2", "--out", "{tmp}/run"], "--n-envs"),
    (["train", "parkour", "--algo", "bc", "--config", "{tmp}/bad_imitation.json", "--out", "{tmp}/run"], "'nope'"),
    (["train", "parkour", "--algo", "ppo", "--config", "{tmp}/bad_env.json", "--out", "{tmp}/run"], "'terrian'"),
    (["train", "parkour", "--algo", "bc", "--seeds", "0,x"], "--seeds"),
    (["train", "parkour", "--algo", "bc", "--seeds", "0,1", "--config", "{tmp}/bad_imitation.json"], "'nope'"),
    (["train", "gait", "--ray-address", "ray://nowhere:1"], "--ray-address goes with --seeds"),
]


@pytest.fixture(scope="module")
def bad_files(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bad_input")
    (tmp / "notzip.zip").write_text("not a zip archive")
    (tmp / "file.txt").write_text("a file, not a folder")
    (tmp / "bad.json").write_text("{not json")
    (tmp / "badtrack.json").write_text(json.dumps({"name": "bad"}))
    (tmp / "bad_env.json").write_text(json.dumps({"env": {"terrian": "flat"}}))
    (tmp / "bad_hyperparams.json").write_text(json.dumps({"hyperparams": {"n_stepz": 64}}))
    (tmp / "bad_imitation.json").write_text(json.dumps({"imitation": {"nope": 1}}))
    _models(tmp)
    return tmp


def _models(tmp):
    """``walk_gait.zip``: a Walk-v0 gait model; ``wrong_layout.zip``: a parkour model whose depth image is
    not the one its metadata names (both untrained: only their spaces and metadata matter)."""
    import gymnasium as gym

    import awesomedog_gym  # noqa: F401
    from awesomedog_gym.train.imitation import make_student
    from awesomedog_gym.train.metadata import write_metadata

    walk = gym.make("AwesomeDog/Walk-v0")
    make_student(walk.observation_space, walk.action_space).save(tmp / "walk_gait.zip")
    write_metadata(tmp / "walk_gait.zip", {"task": "gait", "algo": "ppo", "env_id": "AwesomeDog/Walk-v0"})
    small = gym.make("AwesomeDog/Parkour-v0", depth=(16, 12))
    make_student(small.observation_space, small.action_space).save(tmp / "wrong_layout.zip")
    write_metadata(
        tmp / "wrong_layout.zip",
        {"task": "parkour", "algo": "ppo", "env_id": "AwesomeDog/Parkour-v0", "observation_kwargs": {"depth": [32, 24]}},
    )


@pytest.mark.parametrize("argv, word", ROWS, ids=[" ".join(a) or "(none)" for a, _ in ROWS])
def test_bad_input_is_one_line_and_exit_code_2(run_cli, bad_files, argv, word):
    code, out, err = run_cli([a.replace("{tmp}", str(bad_files)) for a in argv])
    lines = err.strip().splitlines()
    assert code == 2, (code, err)
    assert len(lines) == 1, err
    assert word in lines[0]
    assert "Traceback" not in err and out == ""
    assert lines[0].startswith("awesomedog")


def test_nothing_is_written_by_a_refused_command(run_cli, bad_files, tmp_path):
    """A refused run leaves no half-made output behind (the refusal comes before the run)."""
    out = tmp_path / "out"
    code, _, _ = run_cli(["evaluate", "--track", "no_such_track", "--json", out / "laps.json"])
    code2, _, _ = run_cli(["train", "gait", "--config", bad_files / "bad_env.json", "--out", out / "run"])
    assert code == code2 == 2
    assert not out.exists()


def test_the_installed_command_exits_2_without_a_traceback():
    """Through the interpreter, as a shell runs it: exit status 2, one line."""
    proc = subprocess.run(
        [sys.executable, "-m", "awesomedog_gym.cli", "evaluate", "--track", "no_such_track"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        "awesomedog evaluate: unknown track 'no_such_track'; known tracks: course (or pass a path to a .json file)"
    ]


@pytest.mark.parametrize("error", [KeyError("x"), TypeError("bad operand"), "numpy"])
def test_a_bug_keeps_its_traceback(monkeypatch, error):
    """Only bad input becomes one line: an exception that is not (here raised by the verb itself, or a
    ValueError from inside numpy) propagates out of main with its traceback."""
    import awesomedog_gym.cli as cli

    def broken(args):
        if error == "numpy":
            np.zeros(-1)  # ValueError: negative dimensions are not allowed (raised by numpy, not by a check of ours)
        raise error

    monkeypatch.setattr(cli, "cmd_drive", broken)
    expected = ValueError if error == "numpy" else type(error)
    with pytest.raises(expected):
        cli.main(["drive"])


def test_usage_message_tells_checks_from_bugs():
    from awesomedog_gym.errors import UsageError, check_number, usage_message
    from awesomedog_gym.track import Track

    def raised(fn):
        try:
            fn()
        except Exception as exc:  # noqa: BLE001  (the exception under test)
            return exc
        raise AssertionError("nothing raised")

    assert usage_message(UsageError("bad\n  thing")) == "bad thing"  # one line
    assert "no_such_track" in usage_message(raised(lambda: Track.load("no_such_track")))
    assert "start_jitter" in usage_message(raised(lambda: check_number("start_jitter", float("nan"))))
    assert usage_message(raised(lambda: np.zeros(-1))) is None
    assert usage_message(raised(lambda: int("x"))) is None  # a ValueError not raised by this package's code
    assert usage_message(raised(lambda: open("/no/such/file"))) == "/no/such/file: No such file or directory"
    assert usage_message(KeyError("x")) is None
