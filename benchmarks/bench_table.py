"""Issue 24's figures in one table, each against its anchor, all measured in this one run (``make bench``).

Each row comes from the ``measure()`` of a benchmark module in ``benchmarks/`` (:data:`SOURCES`):

- item 1, depth ray casting: ``raycast.py`` (today's cast);
- item 2, env step: ``env_throughput.py`` (Ant-v5, raw physics);
- item 3, native vector env: ``vector_throughput.py`` (SyncVectorEnv of the same N);
- item 4, mapping: ``mapping.py`` (OctoMap);
- item 5, the expert's lap: ``expert_lap.py`` (real time).

The contract: ``measure(quick: bool = False)`` (``quick`` optional) returns a list of rows, each a
dict with ``item`` (the issue's item, "1".."5"), ``figure``, ``value``, ``unit``, ``anchor``,
``anchor_value``, ``ratio`` (the figure against its anchor, as the target states it), ``target``
(text such as ``">= 3.0x"``), ``meets`` (bool, or None where there is no target) and ``note``.
A module without ``measure()`` but with a JSON adapter here (:data:`JSON_ADAPTERS`: ``raycast.py``
and ``mapping.py``, which write their tables with ``--json``) is run as a script and its JSON turned
into rows. A module that is missing, has neither or fails gives one row saying so, and the table
goes on. Prints a markdown table and writes it, with provenance, to
``docs/experiments/throughput/bench.json`` (``--json`` elsewhere).

    python benchmarks/bench_table.py [--quick] [--only 2,3] [--json PATH]
"""

from __future__ import annotations

import argparse
import importlib.util
import inspect
import json
import os
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path
from types import ModuleType
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_JSON = ROOT / "docs/experiments/throughput/bench.json"
#: (issue 24's item, what it measures, the benchmark module in benchmarks/).
SOURCES = (
    ("1", "depth ray casting at 320x240", "raycast"),
    ("2", "env step, depth off", "env_throughput"),
    ("3", "native vector env", "vector_throughput"),
    ("4", "mapping, 320x240 frames", "mapping"),
    ("5", "the expert's lap", "expert_lap"),
)
#: The keyword ``measure`` takes for a short run, and the budgets ``--quick`` passes to ours.
QUICK_KWARGS = {
    "env_throughput": {"steps": 100, "rounds": 3},
    "vector_throughput": {"num_envs": (8,), "steps": 15, "rounds": 3},
}
#: Issue 24's targets for the figures read from the scripts' JSON.
RAYCAST_TARGET, RAYCAST_TOLERANCE_M = 3.0, 0.001  # item 1: >= 3x today's cast, within 1 mm pixel for pixel
MAPPING_INSERT_TARGET, MAPPING_FRAME_MS = 30.0, 10.0  # item 4: insert >= 30x OctoMap's, <= 10 ms a frame


def _raycast_rows(result: dict[str, Any]) -> list[dict[str, Any]]:
    rows = {r["lever"]: r for r in result["rows"]}
    today = rows["today"]
    default = next(r for lever, r in rows.items() if "default" in lever)
    exact = default["max_diff_m"] <= RAYCAST_TOLERANCE_M
    w, h = result["size"]
    return [
        {
            "item": "1",
            "figure": f"depth cast {w}x{h}, the default caster ({default['lever']}), ms per frame",
            "value": default["ms"],
            "unit": "ms",
            "anchor": "today's cast (one mj_multiRay)",
            "anchor_value": today["ms"],
            "ratio": default["speedup"],
            "target": f">= {RAYCAST_TARGET:.1f}x, within 1 mm",
            "meets": default["speedup"] >= RAYCAST_TARGET and exact,
            "note": f"max abs diff {default['max_diff_m']:.4f} m; {result['frames']} frames, wall time",
        }
    ]


def _mapping_rows(result: dict[str, Any]) -> list[dict[str, Any]]:
    numpy_row = next(r for r in result["rows"] if r["backend"] == "numpy")
    octomap = next(r for r in result["rows"] if r["backend"] == "octomap")
    frame = numpy_row["frame"]
    agreement = f"agreement with OctoMap, map 1 {numpy_row['a1'][0]:.4f}, map 2 {numpy_row['a2'][0]:.4f} of known cells"
    return [
        {
            "item": "4",
            "figure": f"numpy map insert, {frame} frame, ms",
            "value": numpy_row["insert"],
            "unit": "ms",
            "anchor": "OctoMap's insert",
            "anchor_value": octomap["insert"],
            "ratio": numpy_row["speedup_insert"],
            "target": f">= {MAPPING_INSERT_TARGET:.0f}x",
            "meets": numpy_row["speedup_insert"] >= MAPPING_INSERT_TARGET,
            "note": agreement,
        },
        {
            "item": "4",
            "figure": f"numpy mapping total, {frame} frame, ms",
            "value": numpy_row["median"],
            "unit": "ms",
            "anchor": "OctoMap's total",
            "anchor_value": octomap["median"],
            "ratio": numpy_row["speedup"],
            "target": f"<= {MAPPING_FRAME_MS:.0f} ms",
            "meets": numpy_row["median"] <= MAPPING_FRAME_MS,
            "note": f"{result['frames']} frames, median",
        },
    ]


#: For a benchmark without measure(): (its arguments, its --quick arguments, JSON -> rows).
JSON_ADAPTERS = {
    "raycast": (["--size", "320x240"], ["--size", "320x240", "--frames", "3", "--repeats", "1"], _raycast_rows),
    "mapping": (["--sizes", "320x240"], ["--sizes", "320x240", "--frames", "4", "--repeats", "1"], _mapping_rows),
}


def run_json_adapter(path: Path, quick: bool) -> list[dict[str, Any]]:
    """Run the benchmark script ``path`` with ``--json`` into a scratch file and turn its JSON into rows."""
    args, quick_args, to_rows = JSON_ADAPTERS[path.stem]
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "result.json"
        command = [sys.executable, str(path), *(quick_args if quick else args), "--json", str(out)]
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:
            last = (done.stderr.strip().splitlines() or ["no output"])[-1]
            raise RuntimeError(f"{path.name} exited {done.returncode}: {last}")
        return to_rows(json.loads(out.read_text()))


ROW_KEYS = ("item", "figure", "value", "unit", "anchor", "anchor_value", "ratio", "target", "meets", "note")
#: Keys a row may add and the JSON keeps: ``stages`` (expert_lap.py: the lap's CPU seconds by stage).
EXTRA_KEYS = ("stages",)


def _missing(item: str, what: str, why: str) -> dict[str, Any]:
    return {
        "item": item,
        "figure": what,
        "value": None,
        "unit": "",
        "anchor": "",
        "anchor_value": None,
        "ratio": None,
        "target": "",
        "meets": None,
        "note": why,
    }


def load_benchmark(path: Path) -> ModuleType:
    """The benchmark script at ``path`` as a module (loaded from its file: the scripts are not a package)."""
    name = f"_bench_{path.stem}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot load {path}")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up there
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def collect(module_name: str, item: str, what: str, quick: bool, directory: Path = ROOT / "benchmarks") -> list[dict[str, Any]]:
    """The rows of the benchmark module ``directory/<module_name>.py`` (or one row saying why there are none)."""
    path = directory / f"{module_name}.py"
    if not path.exists():
        return [_missing(item, what, f"not measured: benchmarks/{module_name}.py does not exist on this checkout")]
    try:
        module = load_benchmark(path)
    except Exception as e:  # noqa: BLE001 - a broken benchmark is reported in the table, the others still run
        return [_missing(item, what, f"not measured: importing benchmarks/{module_name}.py failed ({type(e).__name__}: {e})")]
    measure = getattr(module, "measure", None)
    if not callable(measure) and module_name in JSON_ADAPTERS:
        measure = lambda quick=False: run_json_adapter(path, quick)  # noqa: E731
    if not callable(measure):
        return [_missing(item, what, f"not measured: benchmarks/{module_name}.py has no measure() yet")]
    kwargs: dict[str, Any] = {}
    if quick:
        if module_name in QUICK_KWARGS:
            kwargs = dict(QUICK_KWARGS[module_name])
        elif "quick" in inspect.signature(measure).parameters:
            kwargs = {"quick": True}
    try:
        rows = measure(**kwargs)
    except Exception as e:  # noqa: BLE001
        traceback.print_exc()
        return [_missing(item, what, f"not measured: benchmarks/{module_name}.py measure() failed ({type(e).__name__}: {e})")]
    out = []
    for row in rows:
        full = {key: row.get(key) for key in ROW_KEYS}
        full.update({key: value for key, value in row.items() if key in EXTRA_KEYS})
        full["item"] = str(full["item"] or item)
        full["source"] = f"benchmarks/{module_name}.py"
        out.append(full)
    return out


def _fmt(value: Any, unit: str = "") -> str:
    if value is None:
        return "-"
    if isinstance(value, float):
        text = f"{value:,.0f}" if abs(value) >= 100 else f"{value:.2f}"
    else:
        text = str(value)
    return f"{text} {unit}".strip() if unit and unit != "x" else (text + "x" if unit == "x" else text)


def markdown(rows: list[dict[str, Any]]) -> str:
    lines = [
        "| item | figure | value | anchor | anchor value | ratio | target | met |",
        "|---|---|---:|---|---:|---:|---|---|",
    ]
    for r in rows:
        met = {True: "yes", False: "**no**", None: "-"}[r["meets"]]
        ratio = "-" if r["ratio"] is None else f"{r['ratio']:.2f}x"
        figure = r["figure"] + (f" ({r['note']})" if r.get("note") else "")
        unit = r.get("unit") or ""
        lines.append(
            f"| {r['item']} | {figure} | {_fmt(r['value'], unit)} | {r['anchor'] or '-'} | "
            f"{_fmt(r['anchor_value'], unit)} | {ratio} | {r['target'] or '-'} | {met} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--quick", action="store_true", help="short budgets (a smoke run; the figures are noisier)")
    p.add_argument("--only", default=None, help="comma-separated items to measure (default: all of 1-5)")
    p.add_argument(
        "--json", type=Path, default=DEFAULT_JSON, help=f"where to write the table (default {DEFAULT_JSON.relative_to(ROOT)})"
    )
    args = p.parse_args(argv)
    items = {s[0] for s in SOURCES}
    only = items if args.only is None else {v.strip() for v in args.only.split(",")}
    if not only <= items:
        print(f"bench_table.py: --only takes items among {', '.join(sorted(items))}, got {args.only!r}", file=sys.stderr)
        return 2
    from awesomedog_gym.provenance import write_result_json

    load_before = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    t0 = time.perf_counter()
    rows: list[dict[str, Any]] = []
    for item, what, module_name in SOURCES:
        if item in only:
            print(f"measuring item {item} ({what}) with benchmarks/{module_name}.py ...", file=sys.stderr, flush=True)
            rows.extend(collect(module_name, item, what, args.quick))
    load_after = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    table = markdown(rows)
    print(table)
    print(f"\nload average (1 min) {load_before:.1f} before, {load_after:.1f} after; {time.perf_counter() - t0:.0f} s")
    write_result_json(
        args.json,
        {
            "issue": 24,
            "quick": args.quick,
            "rows": rows,
            "load_average_1min": {"before": load_before, "after": load_after},
            "wall_s": time.perf_counter() - t0,
            "markdown": table,
        },
    )
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
