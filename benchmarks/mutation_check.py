"""Mutation check: small deliberate bugs, each of which some test must catch.

    .venv/bin/python benchmarks/mutation_check.py            # all mutations (make mutation)
    .venv/bin/python benchmarks/mutation_check.py --list     # names only
    .venv/bin/python benchmarks/mutation_check.py --only cone_reach_0.30 fall_height_0.05

Each :class:`Mutation` names a source file, a snippet of it (exactly once there), the bug to put
in its place and the tests that must then fail. One at a time, the file is rewritten with the bug,
the tests run (pytest in a subprocess, ``-x``, no bytecode written), and the file is put back byte
for byte with its old modification time (verified by SHA-256; a copy waits in
``.mutation_backup/`` until then; a run killed half-way restores it first thing next time, and
tests/conftest.py refuses to test while such a copy waits).
First the selected tests run once unmutated: they must pass, or every "catch" would mean nothing.

A mutation is *caught* when pytest reports failed tests (exit status 1). It *survived* when they
pass; a crash, a collection error or a time-out is an *error*, and tests that were all skipped
(e.g. no offscreen OpenGL) are *skipped*: none of these counts as caught. Prints one row per
mutation (caught, seconds) and exits 1 unless every mutation was caught.
"""

from __future__ import annotations

import argparse
import hashlib
import importlib.util
import json
import os
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BACKUP_DIR = ROOT / ".mutation_backup"
MUTATION_RUN_ENV = "AWESOMEDOG_MUTATION_RUN"
TIMEOUT_S = 300  # per pytest run; the slowest selection takes about 10 s


@dataclass(frozen=True)
class Mutation:
    """``original`` (found exactly once in ``path``, relative to the repository) replaced by ``mutated``
    must make at least one of ``tests`` (pytest node ids or files) fail."""

    name: str
    path: str
    original: str
    mutated: str
    tests: tuple[str, ...]
    why: str


ENV_CONES = (
    "tests/test_env.py::test_sliding_into_a_cone_counts_it_once",
    "tests/test_env.py::test_a_touch_by_a_rear_leg_counts_on_its_first_contact",
    "tests/test_env.py::test_episode_result_names_the_cones_hit",
)

MUTATIONS: tuple[Mutation, ...] = (
    Mutation(
        "planner_diagonal_1",
        "experts/planner.py",
        "[_SQRT2 if dr and dc else 1.0 for dr, dc in _OFFSETS]",
        "[1.0 if dr and dc else 1.0 for dr, dc in _OFFSETS]",
        ("tests/test_planner.py",),
        "a diagonal step weighs one cell, not sqrt(2)",
    ),
    Mutation(
        "planner_diagonal_2",
        "experts/planner.py",
        "[_SQRT2 if dr and dc else 1.0 for dr, dc in _OFFSETS]",
        "[2.0 if dr and dc else 1.0 for dr, dc in _OFFSETS]",
        ("tests/test_planner.py",),
        "a diagonal step weighs two cells",
    ),
    Mutation(
        "planner_next_cell_cost",
        "experts/planner.py",
        "np.add(centre, tp[1 + dr : hp - 1 + dr, 1 + dc : wp - 1 + dc], out=data[..., k])",
        "np.add(tp[1 + dr : hp - 1 + dr, 1 + dc : wp - 1 + dc], tp[1 + dr : hp - 1 + dr, 1 + dc : wp - 1 + dc], out=data[..., k])",
        ("tests/test_planner.py",),
        "an edge costs its next cell's traversal cost, not the two cells' mean",
    ),
    Mutation(
        "cone_penalty_every_contact",
        "envs/parkour.py",
        "new = cone[~self._cone_hit[cone]]",
        "new = cone",
        ENV_CONES,
        "an already-hit cone is penalised again on every contact step",
    ),
    Mutation(
        "cone_reach_0.30",
        "envs/parkour.py",
        "CONE_REACH = 0.55",
        "CONE_REACH = 0.30",
        ENV_CONES,
        "contacts are looked for only with a cone within 0.30 m of the trunk",
    ),
    Mutation(
        "fsm_slope_ends_the_lap",
        "experts/state_machine.py",
        "(S.SLOPE, C.PAST_OBSTACLE): Transition(S.FOLLOW_PATH),",
        "(S.SLOPE, C.PAST_OBSTACLE): Transition(S.END),",
        ("tests/test_state_machine.py",),
        "the transition table edited: past the slope the machine stops",
    ),
    Mutation(
        "fsm_turns_back_the_wrong_way",
        "experts/state_machine.py",
        "Transition(S.SET_YAW, then=S.FOLLOW_PATH, yaw=YawGoal.APPROACH)",
        "Transition(S.SET_YAW, then=S.FOLLOW_PATH, yaw=YawGoal.FACE_AWAY)",
        ("tests/test_state_machine.py",),
        "the transition table edited: after the step it keeps facing away",
    ),
    Mutation(
        "fsm_yaw_tolerance_0.5",
        "experts/state_machine.py",
        "yaw_tolerance: float = 0.05\n",
        "yaw_tolerance: float = 0.5\n",
        ("tests/test_state_machine.py",),
        "SET_YAW stops turning 0.5 rad short (the original: 0.05 rad)",
    ),
    Mutation(
        "planning_no_relaxed_retry",
        "experts/planning.py",
        "radii.append(c.relaxed_inscribed_radius)",
        "pass",
        ("tests/test_expert_stages.py",),
        "no retry at the relaxed inscribed radius: a gap that smeared cones narrowed has no path",
    ),
    Mutation(
        "slew_brake_after_any_mode",
        "experts/control_stage.py",
        "if self.config.climb_exit_brake and previous_mode in CLIMB_MODES else",
        "if self.config.climb_exit_brake else",
        ("tests/test_expert_stages.py",),
        "the climb exit brake lifts the speed slew after every mode, not only after a climb",
    ),
    Mutation(
        "config_unknown_key_ignored",
        "experts/typed_config.py",
        "bad = sorted(str(k) for k in overrides if k not in known)",
        "bad = []",
        ("tests/test_expert_config.py",),
        "an expert config key no stage knows is silently dropped",
    ),
    Mutation(
        "config_flat_field_misplaced",
        "experts/expert_config.py",
        '"corner_lookahead": ("control", "speed_limits", "lookahead"),',
        '"corner_lookahead": ("planning", "route", "lookahead"),',
        ("tests/test_expert_config.py",),
        "an old flat config's corner_lookahead lands on the route's lookahead",
    ),
    Mutation(
        "fall_height_0.05",
        "awesomedog_gym/physics.py",
        "FALL_HEIGHT = 0.12",
        "FALL_HEIGHT = 0.05",
        ("tests/test_env.py::test_fall_is_measured_against_the_local_ground",),
        "a collapsed dog (0.09 m over the stair) counts as standing",
    ),
    Mutation(
        "divergence_by_state_only",
        "awesomedog_gym/physics.py",
        "if counts[0] or counts[1] or counts[2] or not self.state_finite():",
        "if not self.state_finite():",
        ("tests/test_physics.py",),
        "MuJoCo's own resets (its bad-state warnings) go unseen: the episode walks on from the reset state",
    ),
    Mutation(
        "fall_tilt_90",
        "awesomedog_gym/physics.py",
        "MAX_TILT_DEG = 60.0",
        "MAX_TILT_DEG = 90.0",
        ("tests/test_physics.py::test_fall_rule",),
        "a dog lying tilted 67 degrees counts as standing",
    ),
    Mutation(
        "walk_joint_vel_scale",
        "envs/walk_observation.py",
        'ObsField("joint_vel", N_JOINTS, 0.1,',
        'ObsField("joint_vel", N_JOINTS, 0.2,',
        ("tests/test_walk_parts.py",),
        "Walk-v0 observes joint velocities at twice the scale its models were trained with",
    ),
    Mutation(
        "finish_without_progress",
        "envs/parkour.py",
        "if self.track.finish.crossed(self._prev_xy, xy) and self._progress >= self.finish_s - FINISH_PROGRESS_SLACK:",
        "if self.track.finish.crossed(self._prev_xy, xy):",
        (
            "tests/test_env.py::test_crossing_the_finish_line_off_the_course_does_not_finish",
            "tests/test_env.py::test_crossing_the_finish_line_finishes_and_stops_the_clock",
        ),
        "crossing the finish line counts without having walked the course",
    ),
    Mutation(
        "render_keeps_the_first_model",
        "awesomedog_gym/rendering.py",
        "if self._model is not model:",
        "if self._model is None:",
        ("tests/test_walk.py::test_rgb_render_switches_models",),
        "the renderer is not rebuilt when Walk-v0 swaps its terrain model",
    ),
    Mutation(
        "set_yaw_fixed_turn",
        "experts/controller.py",
        'if self.law == "tuned":\n            stop = self.fixed_commands[Mode.STOP]',
        "if False:\n            stop = self.fixed_commands[Mode.STOP]",
        ("tests/test_controller.py::test_tuned_set_yaw_turns_a_small_error_out_slowly",),
        "the tuned law's SET_YAW turns a small yaw error out at the fixed turn 6 (it spins on past the heading)",
    ),
    Mutation(
        "trot_at_the_standing_height",
        "awesomedog_gym/gait.py",
        "    height: float = TROT_HEIGHT  # trunk centre over the feet, m",
        "    height: float = 0.25  # trunk centre over the feet, m",
        ("tests/test_gait.py::test_interface_and_command_clipping",),
        "the scripted trot holds its trunk at the standing pose's 0.25 m, where a leg has no reach left for a step",
    ),
)


def sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _backup_path(rel: str) -> Path:
    return BACKUP_DIR / (rel.replace("/", "__") + ".json")


def restore_leftovers() -> list[str]:
    """Put back any file a killed run left mutated (from ``.mutation_backup``); the files restored."""
    restored = []
    for meta_file in sorted(BACKUP_DIR.glob("*.json")) if BACKUP_DIR.is_dir() else []:
        meta = json.loads(meta_file.read_text())
        original = bytes.fromhex(meta["content"])
        target = ROOT / meta["path"]
        target.write_bytes(original)
        os.utime(target, ns=(meta["atime_ns"], meta["mtime_ns"]))
        if sha256(target.read_bytes()) != meta["sha256"]:
            raise SystemExit(f"mutation_check: could not restore {target} from {meta_file}; restore it by hand (git checkout)")
        meta_file.unlink()
        restored.append(meta["path"])
    if BACKUP_DIR.is_dir() and not any(BACKUP_DIR.iterdir()):
        BACKUP_DIR.rmdir()
    return restored


class MutatedFile:
    """``with MutatedFile(m):`` the file holds the bug; on leaving (also on an exception or SIGTERM) it is
    restored byte for byte with its old times, and the restore is verified."""

    def __init__(self, m: Mutation) -> None:
        self.m = m
        self.path = ROOT / m.path
        self.original = self.path.read_bytes()
        text = self.original.decode("utf-8")
        count = text.count(m.original)
        if count != 1:
            raise ValueError(f"{m.name}: the snippet occurs {count} times in {m.path} (the code moved: update the mutation)")
        self.mutated = text.replace(m.original, m.mutated).encode("utf-8")
        st = self.path.stat()
        self.times = (st.st_atime_ns, st.st_mtime_ns)

    def __enter__(self) -> "MutatedFile":
        BACKUP_DIR.mkdir(exist_ok=True)
        _backup_path(self.m.path).write_text(
            json.dumps(
                {
                    "path": self.m.path,
                    "sha256": sha256(self.original),
                    "atime_ns": self.times[0],
                    "mtime_ns": self.times[1],
                    "content": self.original.hex(),
                }
            )
        )
        cached = Path(importlib.util.cache_from_source(str(self.path))) if self.path.suffix == ".py" else None
        if cached is not None and cached.exists():
            cached.unlink()  # no bytecode of the original may stand in for the bug (pytest runs with no bytecode written)
        self.path.write_bytes(self.mutated)
        return self

    def __exit__(self, *exc: object) -> None:
        self.path.write_bytes(self.original)
        os.utime(self.path, ns=self.times)  # the old time: bytecode cached for the original stays valid
        if sha256(self.path.read_bytes()) != sha256(self.original):
            raise RuntimeError(f"mutation_check: {self.path} was not restored; its backup is {_backup_path(self.m.path)}")
        _backup_path(self.m.path).unlink()
        if not any(BACKUP_DIR.iterdir()):
            BACKUP_DIR.rmdir()


def run_tests(tests: tuple[str, ...]) -> tuple[int, str]:
    """pytest on ``tests`` in a subprocess: (exit status, or 124 on a time-out; the last line of its output)."""
    env = {
        **os.environ,
        "PYTHONDONTWRITEBYTECODE": "1",
        "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
        MUTATION_RUN_ENV: "1",
    }  # tells tests/conftest.py that the mutated file is meant
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "-W", "ignore", *tests]
    try:
        proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return 124, f"timed out after {TIMEOUT_S} s"
    lines = [line for line in proc.stdout.strip().splitlines() if line.strip()]
    return proc.returncode, lines[-1] if lines else proc.stderr.strip()[-200:]


def verdict(code: int, summary: str) -> str:
    """caught / survived / skipped / error from pytest's exit status and its summary line."""
    if code == 1:
        return "caught"
    if code == 0:
        return "skipped" if re.search(r"\bskipped\b", summary) and not re.search(r"\bpassed\b", summary) else "survived"
    return "error"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--only", nargs="+", metavar="NAME", help="run only these mutations")
    p.add_argument("--list", action="store_true", help="list the mutations and exit")
    args = p.parse_args(argv)
    restored = restore_leftovers()
    if restored:
        print(f"restored files a killed run left mutated: {', '.join(restored)}")
    if args.list:
        for m in MUTATIONS:
            print(f"{m.name:30} {m.path:28} {m.why}")
        return 0
    chosen = [m for m in MUTATIONS if not args.only or m.name in args.only]
    unknown = set(args.only or ()) - {m.name for m in MUTATIONS}
    if unknown:
        print(f"mutation_check: unknown mutations {', '.join(sorted(unknown))} (see --list)", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # SystemExit: the restore in MutatedFile.__exit__ runs
    files = [MutatedFile(m) for m in chosen]  # every snippet checked before anything is changed

    all_tests = tuple(dict.fromkeys(t for m in chosen for t in m.tests))
    t0 = time.perf_counter()
    code, summary = run_tests(all_tests)
    print(f"baseline (no mutation, {len(all_tests)} test selections): {summary} [{time.perf_counter() - t0:.1f} s]", flush=True)
    if code != 0:
        print("mutation_check: the tests fail without any mutation; fix them first", file=sys.stderr)
        return 1

    print(f"{'mutation':30} {'file':28} {'caught':>8} {'seconds':>8}  pytest")
    rows = []
    for m, f in zip(chosen, files):
        t = time.perf_counter()
        with f:
            code, summary = run_tests(m.tests)
        seconds = time.perf_counter() - t
        rows.append((m, verdict(code, summary), seconds))
        print(
            f"{m.name:30} {m.path:28} {'yes' if rows[-1][1] == 'caught' else rows[-1][1]:>8} {seconds:8.1f}  {summary}",
            flush=True,
        )
    missed = [m.name for m, v, _ in rows if v != "caught"]
    total = time.perf_counter() - t0
    print(f"{len(rows) - len(missed)} of {len(rows)} mutations caught in {total:.0f} s (baseline included)")
    if missed:
        print(f"mutation_check: not caught: {', '.join(missed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
