"""The README's result tables are the generator's (awesomedog_gym.report, benchmarks/report.py)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from awesomedog_gym import report
from awesomedog_gym.report import LapRow, ReportError, blocks, lap_table, rewrite, stale_tables

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
HEADLINE = ("expert", "leaderboard", "map1-rules", "bench")


def test_the_readme_tables_are_what_the_generator_makes_from_the_jsons():
    text = README.read_text()
    assert set(HEADLINE) <= set(blocks(text, "README.md"))
    assert stale_tables(text, ROOT, "README.md") == []


def test_the_agents_page_tables_are_the_generators_too():
    text = (ROOT / "docs" / "agents.md").read_text()
    assert "gaits" in blocks(text, "docs/agents.md")
    assert stale_tables(text, ROOT, "docs/agents.md") == []


def test_an_edited_readme_table_is_named_and_rewritten(tmp_path):
    text = README.read_text()
    a, b = blocks(text)["expert"]
    body = text[a:b]
    assert "| 20 |" in body
    edited = text[:a] + body.replace("| 20 |", "| 21 |", 1) + text[b:]
    assert stale_tables(edited, ROOT) == ["expert"]
    fixed, changed = rewrite(edited, ROOT)
    assert changed == ["expert"] and fixed == text
    path = tmp_path / "README.md"
    path.write_text(edited)
    cli = [sys.executable, str(ROOT / "benchmarks" / "report.py"), "--root", str(ROOT)]
    done = subprocess.run([*cli, "--check", str(path)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 1 and "table 'expert' differs" in done.stderr and "map1-rules" not in done.stderr
    assert subprocess.run([*cli, "--write", str(path)], capture_output=True, text=True, timeout=120).returncode == 0
    assert path.read_text() == text
    assert subprocess.run([*cli, "--check", str(path)], capture_output=True, text=True, timeout=120).returncode == 0


def _laps(path: Path, seed: int, laps: list[tuple[bool, bool, int, float]]) -> None:
    """A lap JSON as ``awesomedog evaluate --json`` writes it: (finished, fell, cones, lap time s) per lap."""
    episodes = [
        {
            "seed": seed + k,
            "finished": fin,
            "lap_time": t,
            "cones_hit": c,
            "fell": fell,
            "sim_time": t,
            "wall_time": 1.0,
            "path_length": 19.0,
            "progress": 19.6 if fin else 9.0,
            "steps": 100,
        }
        for k, (fin, fell, c, t) in enumerate(laps)
    ]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps({"episodes": episodes, "summary": {}, "meta": {"seed": seed}}))


def test_lap_table_counts_rates_intervals_and_names_missing_files(tmp_path):
    study = tmp_path / "docs" / "experiments" / "study"
    _laps(study / "a.json", 100, [(True, False, 0, 40.0)] * 4 + [(True, False, 2, 50.0)] + [(False, True, 0, 9.0)] * 5)
    _laps(study / "one.json", 0, [(True, False, 1, 44.0)])
    table = lap_table(tmp_path, [LapRow("ten", "cmd A", ("study/a.json",)), LapRow("one", "cmd B", ("study/one.json",))])
    rows = table.splitlines()
    # 5 of 10 finished: Wilson 95% 24-76%; 4 clean: 17-69%; the fallen laps' times are not averaged
    assert rows[2] == "| ten | 100-109 | 10 | 5/10 = 50% (24-76%) | 4/10 = 40% (17-69%) | 5 | 0.20 | 42.0 |"
    assert rows[3] == "| one | 0 | 1 | 1/1 | 0/1 | 0 | 1.00 | 44.0 |"  # one lap: no interval
    assert "- ten: `cmd A` (`docs/experiments/study/a.json`)" in rows
    assert rows[-1] == "These 2 JSON files predate `meta.provenance` (versions, commit, date, machine unrecorded)."
    with pytest.raises(ReportError, match="no result file matches docs/experiments/study/missing"):
        lap_table(tmp_path, [LapRow("gone", "cmd", ("study/missing_*.json",))])


def test_lap_table_reports_the_recorded_provenance(tmp_path):
    from awesomedog_gym.metrics import EpisodeResult, write_json

    lap = EpisodeResult(
        seed=3,
        finished=True,
        lap_time=50.0,
        cones_hit=0,
        fell=False,
        sim_time=50.0,
        wall_time=5.0,
        path_length=19.0,
        progress=19.6,
        steps=2500,
    )
    write_json(tmp_path / "docs" / "experiments" / "s" / "lap.json", [lap])
    import mujoco

    last = lap_table(tmp_path, [LapRow("x", "cmd", ("s/lap.json",))]).splitlines()[-1]
    assert last.startswith("Recorded in all 1 JSON files:") and f"MuJoCo {mujoco.__version__}" in last


@pytest.mark.parametrize(
    "text, message",
    [
        ("<!-- table:expert -->\n| a |\n", "table 'expert' has no closing"),
        (
            "<!-- table:expert -->\n<!-- table:walk-tracking -->\n<!-- /table:walk-tracking -->\n<!-- /table:expert -->\n",
            "table 'expert' has no closing",
        ),
        ("x\n<!-- /table:expert -->\n", "closes no open table"),
        ("<!-- table:expert -->\n<!-- /table:expert -->\n<!-- table:expert -->\n<!-- /table:expert -->\n", "appears twice"),
    ],
)
def test_malformed_markers_are_refused_with_the_line(text, message):
    with pytest.raises(ReportError, match=message):
        blocks(text, "R.md")


def test_an_unregistered_table_is_refused():
    with pytest.raises(ReportError, match="table 'nope' is not registered"):
        stale_tables("<!-- table:nope -->\n<!-- /table:nope -->\n", ROOT)


def test_register_table_adds_a_table_that_rewrite_fills(monkeypatch):
    monkeypatch.setattr(report, "TABLES", dict(report.TABLES))
    report.register_table("tiny")(lambda root: "| a |\n|---|\n| 1 |")
    with pytest.raises(ValueError, match="registered twice"):
        report.register_table("tiny")(lambda root: "")
    text, changed = rewrite("before\n<!-- table:tiny -->\nold\n<!-- /table:tiny -->\nafter\n", ROOT)
    assert changed == ["tiny"] and text == "before\n<!-- table:tiny -->\n| a |\n|---|\n| 1 |\n<!-- /table:tiny -->\nafter\n"


def test_docs_tables_are_the_generators_too():
    """docs/courses.md's difficulty table is generated from course_gen.DIFFICULTIES: an edited range fails here."""
    path = ROOT / "docs" / "courses.md"
    text = path.read_text()
    assert "difficulties" in blocks(text, str(path))
    assert stale_tables(text, ROOT, str(path)) == []


def test_the_leaderboard_table_reads_compare_json_and_names_a_broken_one(tmp_path):
    folder = tmp_path / "docs" / "experiments" / Path(report.LEADERBOARD[0]).parent
    folder.mkdir(parents=True)
    agents = [
        {
            "agent": "expert",
            "episodes": 20,
            "success_rate": 1.0,
            "clean_rate": 0.9,
            "falls": 0,
            "mean_lap_time": 24.0,
            "lap_time_vs_expert": 1.0,
            "both_finished": 20,
        },
        {
            "agent": "dagger-depth",
            "episodes": 20,
            "success_rate": 0.5,
            "clean_rate": 0.25,
            "falls": 3,
            "mean_lap_time": 30.0,
            "lap_time_vs_expert": 1.2,
            "both_finished": 10,
        },
    ]
    (folder / "leaderboard_test-easy.json").write_text(json.dumps({"suite": "test-easy", "agents": agents}))
    table = report.render("leaderboard", tmp_path)
    assert (
        "| `test-easy` | dagger-depth | 20 | 10/20 = 50% (30-70%) | 5/20 = 25% (11-47%) | 3 | 30.0 | 1.20 (10 courses) |" in table
    )
    assert "test-medium" not in table.split("\n\n")[0]
    (folder / "leaderboard_test-easy.json").write_text(json.dumps({"suite": "test-easy", "agents": [{"agent": "x"}]}))
    with pytest.raises(ReportError, match="agent entry without"):
        report.render("leaderboard", tmp_path)


def test_the_bench_table_joins_a_figures_vector_sizes_and_names_a_broken_file(tmp_path):
    folder = tmp_path / "docs" / "experiments" / Path(report.BENCH).parent
    folder.mkdir(parents=True)

    def row(item, figure, value, unit, anchor, anchor_value, ratio, target, meets):
        keys = ("item", "figure", "value", "unit", "anchor", "anchor_value", "ratio", "target", "meets")
        return dict(zip(keys, (item, figure, value, unit, anchor, anchor_value, ratio, target, meets)))

    rows = [
        row("1", "depth cast, ms per frame", 20.4, "ms", "one mj_multiRay", 66.0, 3.24, ">= 3.0x", True),
        row(
            "3",
            "Walk-v0 native vector env, N=8, env steps/s",
            2020.0,
            "steps/s",
            "SyncVectorEnv, N=8",
            1467.0,
            1.36,
            ">= 1.7x",
            False,
        ),
        row(
            "3",
            "Walk-v0 native vector env, N=16, env steps/s",
            1851.0,
            "steps/s",
            "SyncVectorEnv, N=16",
            1429.0,
            1.72,
            ">= 1.7x",
            True,
        ),
        row("5", "expert lap, sim s per CPU s", 3.3, "x", "real time", 1.0, 3.28, ">= 20x", False),
    ]
    rows[-1]["stages"] = {"env: physics": 1.0, "expert: registration": 3.0, "expert: planning": 1.0}
    (folder / "bench.json").write_text(json.dumps({"rows": rows, "load_average_1min": {"before": 0.6, "after": 1.1}}))
    table = report.render("bench", tmp_path)
    assert "| 1 | depth cast, ms per frame | 20.4 ms | one mj_multiRay (66.0 ms) | 3.24x | >= 3.0x | yes |" in table
    walk = (
        "| 3 | Walk-v0 native vector env, N = 8 / 16, env steps/s | 2,020 steps/s / 1,851 steps/s "
        "| SyncVectorEnv (1,467 steps/s / 1,429 steps/s) | 1.36x / 1.72x | >= 1.7x | no / yes |"
    )
    assert walk in table
    assert "| 5 | expert lap, sim s per CPU s |  | real time | 3.28x | >= 20x | no |" in table
    assert "load average 0.6 before, 1.1 after" in table
    assert "by stage (CPU time; `python benchmarks/expert_lap.py --stages`): expert: registration 60%, env: physics 20%," in table
    (folder / "bench.json").write_text(json.dumps({"rows": [{"item": "1", "figure": "x"}]}))
    with pytest.raises(ReportError, match="bench.json: a row without"):
        report.render("bench", tmp_path)
