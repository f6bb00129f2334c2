"""`awesomedog course`: a suite's course to PNG and JSON; bad input is one line, no traceback."""

import subprocess
import sys

import pytest

from awesomedog_gym.cli import main
from awesomedog_gym.suites import get_suite
from awesomedog_gym.track import Track


def test_course_writes_json_that_reloads_to_the_suite_course_and_a_png(tmp_path):
    png, out = tmp_path / "c.png", tmp_path / "c.json"
    assert main(["course", "--suite", "test-medium", "--index", "3", "--png", str(png), "--out", str(out)]) == 0
    assert Track.load(str(out)).to_json() == get_suite("test-medium").track(3).to_json()
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


@pytest.mark.parametrize(
    "args, word",
    [
        (["--suite", "test-nope", "--png", "x.png"], "unknown suite 'test-nope'"),
        (["--suite", "test-medium", "--index", "300", "--png", "x.png"], "out of range"),
        (["--generator-seed", "5", "--difficulty", "extreme", "--png", "x.png"], "unknown difficulty"),
        (["--suite", "test-easy"], "nothing to write"),
        (["--png", "x.png"], "give one of"),
    ],
)
def test_course_bad_input_is_one_line(tmp_path, args, word):
    run = subprocess.run(
        [sys.executable, "-m", "awesomedog_gym.cli", "course", *args], cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert run.returncode == 2
    assert word in run.stderr and "Traceback" not in run.stderr and len(run.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.png").exists()
