"""benchmarks/lap_sets.py: the per-set lap-target table the README prints from lap JSONs."""

import importlib.util
import json
import sys
from pathlib import Path

import pytest


def load_script(path: Path):
    """A benchmark script as a module, loaded from its file (benchmarks/ is not a package)."""
    spec = importlib.util.spec_from_file_location(f"benchmark_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


lap_sets = load_script(Path(__file__).resolve().parents[1] / "benchmarks" / "lap_sets.py")


def write_laps(path: Path, seed: int, laps: list[tuple[float, bool, int]]) -> str:
    """A lap JSON as ``awesomedog evaluate --json`` writes it: (lap time s, fell, cones) per lap."""
    episodes = [
        {"seed": seed + k, "finished": not fell, "lap_time": t, "fell": fell, "cones_hit": c}
        for k, (t, fell, c) in enumerate(laps)
    ]
    path.write_text(json.dumps({"summary": {}, "meta": {"seed": seed}, "episodes": episodes}))
    return str(path)


def test_meets_needs_the_cut_no_fall_and_no_more_cones(tmp_path, capsys):
    ref = [
        write_laps(tmp_path / "r1.json", 100, [(50.0, False, 1), (50.0, False, 0)]),
        write_laps(tmp_path / "r2.json", 300, [(50.0, False, 0), (50.0, False, 0)]),
    ]
    fast = [
        write_laps(tmp_path / "c1.json", 100, [(44.0, False, 1), (46.0, False, 0)]),  # -10%, 1 cone: meets
        write_laps(tmp_path / "c2.json", 300, [(44.0, False, 0), (20.0, True, 0)]),
    ]  # a fall: does not
    assert lap_sets.main(["--column", "ref", *ref, "--column", "cand", *fast]) == 0
    rows = capsys.readouterr().out.splitlines()
    assert "| 100-101 | 50.0 / 0 / 1 | 45.0 / 0 / 1 (-10.0%, meets) |" in rows
    assert "| 300-301 | 50.0 / 0 / 0 | 44.0 / 1 / 0 (-12.0%) |" in rows  # the fallen lap's time is not averaged
    assert rows[-1].endswith("1 of 2 sets meet |")


def test_a_file_without_laps_or_a_second_file_for_a_set_is_refused(tmp_path):
    (tmp_path / "eval.json").write_text(json.dumps({"ratio": 0.5}))
    with pytest.raises(SystemExit, match="holds no laps"):
        lap_sets.main(["--column", "ref", str(tmp_path / "eval.json")])
    a = write_laps(tmp_path / "a.json", 100, [(50.0, False, 0)])
    with pytest.raises(SystemExit, match="two files for seeds 100"):
        lap_sets.main(["--column", "ref", a, a])


def test_an_unreadable_file_is_named_in_one_line(tmp_path):
    (tmp_path / "broken.json").write_text('{"episodes": [')
    with pytest.raises(SystemExit, match=r"^lap_sets: cannot read .*broken\.json: "):
        lap_sets.main(["--column", "ref", str(tmp_path / "broken.json")])
