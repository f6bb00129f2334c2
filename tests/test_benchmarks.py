"""benchmarks/: scripts that run from any directory on the installed package alone (no sys.path patches)."""

import ast
import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"
SCRIPTS = sorted(BENCHMARKS.glob("*.py"))


def imported_modules(path: Path) -> set[str]:
    """Top-level module names a script imports (absolute imports, anywhere in the file)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module.split(".")[0])
    return names


def test_there_are_benchmarks():
    assert len(SCRIPTS) >= 5


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_a_benchmark_imports_only_installed_modules(script):
    """Every import resolves without benchmarks/ on sys.path: no script imports a sibling script."""
    assert "sys.path" not in script.read_text(), f"{script.name} patches sys.path"
    siblings = {p.stem for p in SCRIPTS}
    assert not imported_modules(script) & siblings, f"{script.name} imports a sibling script"
    missing = [m for m in imported_modules(script) if importlib.util.find_spec(m) is None]
    assert not missing, f"{script.name} imports {missing}, not installed"


def test_a_lap_benchmark_runs_as_a_script_from_another_directory(tmp_path):
    (tmp_path / "laps.json").write_text(
        '{"meta": {"seed": 100}, "episodes": [{"seed": 100, "finished": true, "lap_time": 48.0, "fell": false, "cones_hit": 1}]}'
    )
    out = subprocess.run(
        [sys.executable, str(BENCHMARKS / "lap_sets.py"), "--column", "ref", "laps.json"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert "| 100-100 | 48.0 / 0 / 1 |" in out.stdout


def _load_script(name: str):
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # as an import does: dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


def test_the_approach_climb_table_tells_a_low_step_from_a_wall():
    """climb_approach's harness: the trot climbs a 3 cm step, and no start gets over a 0.3 m wall."""
    climb_run = _load_script("climb_approach").climb_run
    low = climb_run(({}, (1.0, 0.0, 1.4), 2.0, 0.03, 0.0, 2))
    wall = climb_run(({}, (1.0, 0.0, 1.4), 2.0, 0.3, 0.0, 1))
    assert low["over"] == 2 and low["falls"] == 0
    assert wall["over"] == 0


def test_the_approach_climb_table_refuses_a_bad_command_in_one_line(tmp_path):
    out = subprocess.run(
        [sys.executable, str(BENCHMARKS / "climb_approach.py"), "--climb-command", "1.0:0"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2
    assert "speed:turn:amplitude" in out.stderr and "Traceback" not in out.stderr


@pytest.mark.parametrize("script", ["failure_census", "climb_tilt", "lap_tracking"])
@pytest.mark.parametrize(
    ("config", "named"),
    [("{control: 1", "--expert-config: not valid JSON"), ('{"control": {"no_such_field": 1}}', "no_such_field")],
)
def test_a_bad_expert_config_is_refused_in_one_line_before_any_lap(tmp_path, script, config, named):
    suite = ["--suite", "train-hard"] if script != "lap_tracking" else []
    out = subprocess.run(
        [sys.executable, str(BENCHMARKS / f"{script}.py"), *suite, "--expert-config", config],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2, out.stderr
    assert named in out.stderr and "Traceback" not in out.stderr


def test_the_lap_stage_clock_takes_the_inner_stages_out_and_restores_the_methods():
    """expert_lap's stage table: an outer stage's time excludes the inner stage it calls; after the
    block every timed method is the original again."""
    import time

    lap = _load_script("expert_lap")
    clock = lap.StageClock()

    def busy(seconds: float) -> None:
        end = time.process_time() + seconds
        while time.process_time() < end:
            pass

    inner = clock.wrap("inner", lambda: busy(0.05))
    outer = clock.wrap("outer", lambda: (busy(0.02), inner()))
    outer()
    assert clock.calls == {"inner": 1, "outer": 1}
    assert clock.seconds["inner"] >= 0.05 and 0.02 <= clock.seconds["outer"] < 0.04
    split = clock.split(1.0)  # names not in STAGES are kept in the total only: the rest is what they leave
    assert split == {"episode loop (rest)": pytest.approx(1.0 - clock.seconds["inner"] - clock.seconds["outer"])}
    before = [owner.__dict__[attr] if isinstance(owner, type) else getattr(owner, attr) for _, owner, attr in lap.STAGES]
    with lap.timed_stages(lap.StageClock()):
        assert lap.DogPhysics.__dict__["step"] is not before[0]
    after = [owner.__dict__[attr] if isinstance(owner, type) else getattr(owner, attr) for _, owner, attr in lap.STAGES]
    assert all(a is b for a, b in zip(after, before))


def test_climb_outcomes_passes_the_obstacles_before_a_fall_and_not_those_after():
    """train-hard course 20's census lap fell at its third obstacle: the two before it are passed, the
    one after is not reached; a finished lap passes them all."""
    from awesomedog_gym.suites import CourseSpec

    climbs = _load_script("climb_outcomes")
    track = CourseSpec(suite="train-hard", index=20).track()
    obstacles = climbs.obstacles(track)
    assert [o.tag for o in obstacles] == sorted((o.tag for o in obstacles), key=lambda t: int(t[2:]))
    assert all(o.start < o.end for o in obstacles) and all(0.0 < o.rise <= 0.2 for o in obstacles)
    fall = {"block": {"name": f"{obstacles[2].tag}_step"}}
    lap = {"finished": False, "fell": True, "progress": obstacles[2].start + 0.1, "fall": fall}
    assert [out for _, out in climbs.outcomes(lap, track)] == ["passed", "passed", "fell at"] + ["not reached"] * (
        len(obstacles) - 3
    )
    finished = {"finished": True, "fell": False, "progress": 30.0}
    assert {out for _, out in climbs.outcomes(finished, track)} == {"passed"}
    stopped = {"finished": False, "fell": False, "progress": obstacles[1].start - 0.2}
    assert [out for _, out in climbs.outcomes(stopped, track)][:3] == ["passed", "stopped at", "not reached"]


def _row(t, state, x, y, yaw=90.0, pitch=0.0, roll=0.0, turn=0.0):
    return {"t": t, "state": state, "x": x, "y": y, "yaw": yaw, "pitch": pitch, "roll": roll, "turn": turn}


def test_climb_tilt_cuts_a_lap_into_climbs_with_their_approach_tilt_and_fall():
    """A walk north onto a block yawed 10 degrees: one climb, approached 10 degrees off its face normal,
    its largest tilt and turn; a second climb at the trace's end carries the lap's fall, the first not."""
    import math

    from awesomedog_gym.track import Box

    tilt = _load_script("climb_tilt")
    block = Box("ob0_step", -1.0, 1.0, 1.0, 2.0, 0.09, yaw=math.radians(10.0))
    rows = [_row(0.04 * k, 3, 0.0, 0.02 * k) for k in range(40)]  # FOLLOW_PATH up to y = 0.78
    rows += [_row(0.04 * k, 4, 0.0, 0.02 * k, pitch=-5.0 * (k - 39), turn=0.5) for k in range(40, 80)]  # onto it
    rows += [_row(0.04 * k, 3, 0.0, 0.02 * k) for k in range(80, 100)]
    rows += [_row(0.04 * k, 6, 0.0, 1.0 + 0.02 * k, roll=-70.0) for k in range(100, 110)]  # a ramp-like climb, off the block
    climbs = tilt.climbs_of_lap(rows, [block], fell=True)
    assert len(climbs) == 2
    first, last = climbs
    assert first["block"] == "ob0_step" and first["height"] == 0.09
    assert first["approach_deg"] == pytest.approx(10.0, abs=0.2) and first["yaw_off_deg"] == pytest.approx(10.0, abs=0.2)
    assert first["entry_speed"] == pytest.approx(0.5) and first["max_pitch"] == 200.0 and first["max_turn"] == 0.5
    assert not first["fell"] and last["fell"] and last["block"] is None and last["max_roll"] == 70.0
    assert not any(c["fell"] for c in tilt.climbs_of_lap(rows, [block], fell=False))
    table = tilt.tables([{"finished": False, "fell": True, "climbs": climbs}])
    assert "1 climbs over a block, 0 of the falls in one" in table and "| 5-10 |" not in table and "| 10-15 | 1 | 0 |" in table


def test_a_course_selection_is_parsed_or_named():
    from awesomedog_gym.suites import parse_course_selection

    assert parse_course_selection("3") == [0, 1, 2]
    assert parse_course_selection("20-23") == [20, 21, 22, 23]
    assert parse_course_selection("0-2,7,9") == [0, 1, 2, 7, 9]
    for bad in ("5-x", "9-3", "", "-2"):
        with pytest.raises(ValueError, match="course selection"):
            parse_course_selection(bad)
