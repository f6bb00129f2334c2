"""benchmarks/bench_table.py: one table of issue 24's figures from the benchmarks' measure(), a row
saying why where a benchmark is missing, lacks measure() or fails, and the JSON with provenance."""

import importlib.util
import json
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def load_script(path: Path):
    """A benchmark script as a module, loaded from its file (benchmarks/ is not a package)."""
    spec = importlib.util.spec_from_file_location(f"benchmark_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


bench_table = load_script(BENCHMARKS / "bench_table.py")


def test_missing_modules_and_missing_measure_give_a_row_each(tmp_path):
    (tmp_path / "no_measure.py").write_text("X = 1\n")
    (tmp_path / "broken.py").write_text("def measure():\n    raise RuntimeError('no camera')\n")
    (tmp_path / "good.py").write_text(
        "def measure(quick=False):\n"
        "    return [{'figure': 'f', 'value': 2.0, 'unit': 'ms', 'anchor': 'a', 'anchor_value': 6.0,"
        " 'ratio': 3.0, 'target': '>= 3.0x', 'meets': True, 'note': 'quick' if quick else 'full'}]\n"
    )
    missing = bench_table.collect("raycast_nowhere", "1", "ray casting", False, tmp_path)
    assert len(missing) == 1 and "does not exist" in missing[0]["note"] and missing[0]["meets"] is None
    assert "has no measure()" in bench_table.collect("no_measure", "4", "mapping", False, tmp_path)[0]["note"]
    assert "RuntimeError: no camera" in bench_table.collect("broken", "5", "lap", False, tmp_path)[0]["note"]
    (good,) = bench_table.collect("good", "1", "ray casting", True, tmp_path)
    assert (good["item"], good["ratio"], good["note"], good["source"]) == ("1", 3.0, "quick", "benchmarks/good.py")
    table = bench_table.markdown(missing + [good])
    assert table.count("\n") == 3 and "| 1 | f (quick) | 2.00 ms | a | 6.00 ms | 3.00x | >= 3.0x | yes |" in table


def test_an_unknown_item_is_refused_in_one_line(capsys):
    assert bench_table.main(["--only", "2,9"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--only" in err and "'2,9'" in err


@pytest.mark.filterwarnings("ignore")
def test_the_env_step_rows_are_measured_and_written_with_provenance(tmp_path):
    out = tmp_path / "bench.json"
    assert bench_table.main(["--quick", "--only", "2", "--json", str(out)]) == 0
    result = json.loads(out.read_text())
    rows = result["rows"]
    assert [r["item"] for r in rows] == ["2", "2"]
    vs_ant, overhead = rows
    assert vs_ant["anchor"].startswith("Gymnasium Ant-v5") and 0.2 < vs_ant["ratio"] < 5
    assert overhead["ratio"] > 1.0  # an env step costs more than its physics alone
    assert vs_ant["meets"] == (vs_ant["ratio"] >= 1.0) and overhead["meets"] == (overhead["ratio"] <= 1.3)
    assert set(result["meta"]["provenance"]) >= {"versions", "commit", "command", "date", "machine"}
    assert result["markdown"].startswith("| item | figure |")


def test_the_raycast_and_mapping_json_become_rows_with_their_targets():
    """The stored results of benchmarks/raycast.py and mapping.py (docs/experiments/speed-raycast)."""
    stored = Path(__file__).resolve().parents[1] / "docs/experiments/speed-raycast"
    raycast = json.loads((stored / "raycast_320x240.json").read_text())
    (cast,) = bench_table._raycast_rows(raycast)
    default = next(r for r in raycast["rows"] if "default" in r["lever"])
    today = next(r for r in raycast["rows"] if r["lever"] == "today")
    assert (cast["item"], cast["value"], cast["anchor_value"], cast["ratio"]) == (
        "1",
        default["ms"],
        today["ms"],
        default["speedup"],
    )
    assert cast["meets"] == (default["speedup"] >= 3.0 and default["max_diff_m"] <= 0.001)
    mapping = json.loads((stored / "mapping_320x240.json").read_text())
    insert, total = bench_table._mapping_rows(mapping)
    numpy_row = next(r for r in mapping["rows"] if r["backend"] == "numpy")
    assert insert["ratio"] == numpy_row["speedup_insert"] and insert["meets"] == (numpy_row["speedup_insert"] >= 30)
    assert total["value"] == numpy_row["median"] and total["meets"] == (numpy_row["median"] <= 10.0)
    assert all(line.count("|") == 9 for line in bench_table.markdown([cast, insert, total]).splitlines())  # 8 cells a row
