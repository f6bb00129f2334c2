"""Every result JSON records where it came from (meta.provenance): versions, commit, command, date, machine."""

import json
import subprocess
import sys
from pathlib import Path

import mujoco
import pytest

from awesomedog_gym.metrics import EpisodeResult, write_json
from awesomedog_gym.provenance import write_result_json


def _lap(seed: int) -> EpisodeResult:
    return EpisodeResult(
        seed=seed,
        finished=True,
        lap_time=50.0,
        cones_hit=0,
        fell=False,
        sim_time=50.0,
        wall_time=10.0,
        path_length=19.0,
        progress=19.6,
        steps=2500,
    )


def test_write_result_json_adds_provenance_keeps_meta_and_leaves_no_temporary(tmp_path):
    payload = {"rows": [1, 2], "meta": {"seed": 7}}
    path = write_result_json(tmp_path / "sub" / "r.json", payload, command=["/usr/bin/awesomedog", "compare", "scripted"])
    data = json.loads(path.read_text())
    assert data["rows"] == [1, 2] and data["meta"]["seed"] == 7
    prov = data["meta"]["provenance"]
    assert prov["versions"]["mujoco"] == mujoco.__version__
    assert prov["command"] == "awesomedog compare scripted"  # the program's name, not its install path
    assert {"commit", "date", "machine"} <= set(prov)
    assert payload == {"rows": [1, 2], "meta": {"seed": 7}}  # the caller's dict is not changed
    assert [p.name for p in path.parent.iterdir()] == ["r.json"]
    with pytest.raises(ValueError, match="'meta' must be an object"):
        write_result_json(tmp_path / "bad.json", {"meta": [1]})
    assert not (tmp_path / "bad.json").exists()


def test_lap_json_as_evaluate_writes_it_records_the_command_line(tmp_path, monkeypatch):
    """``awesomedog evaluate --json`` writes through :func:`write_json`."""
    argv = ["/somewhere/bin/awesomedog", "evaluate", "--policy", "expert", "--json", str(tmp_path / "lap.json")]
    monkeypatch.setattr(sys, "argv", argv)
    data = json.loads(write_json(tmp_path / "lap.json", [_lap(0), _lap(1)], meta={"policy": "expert"}).read_text())
    assert data["meta"]["policy"] == "expert" and data["summary"]["episodes"] == 2
    prov = data["meta"]["provenance"]
    assert prov["command"] == "awesomedog " + " ".join(argv[1:])
    assert prov["versions"]["mujoco"] == mujoco.__version__ and prov["versions"]["numpy"]


def test_compare_json_from_the_command_line_records_versions_and_command(tmp_path):
    cli = Path(sys.executable).with_name("awesomedog")
    if not cli.is_file():
        pytest.fail(f"the awesomedog console script is not installed beside {sys.executable} (pip install -e .)")
    out = tmp_path / "cmp.json"
    args = [
        "compare",
        "scripted",
        "--env",
        "AwesomeDog/Walk-v0",
        "--terrain",
        "flat",
        "--episodes",
        "1",
        "--max-steps",
        "5",
        "--quiet",
        "--json",
        str(out),
    ]
    done = subprocess.run([str(cli), *args], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    data = json.loads(out.read_text())
    assert data["rows"][0]["policy"] == "scripted"
    prov = data["meta"]["provenance"]
    assert prov["command"] == "awesomedog " + " ".join(args)
    assert prov["versions"]["mujoco"] == mujoco.__version__
