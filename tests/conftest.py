"""Shared fixtures. Headless rendering: MuJoCo uses EGL unless the caller chose a backend."""

import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from awesomedog_gym.track import Bounds, FinishLine, Pose2D, Track  # noqa: E402

MUTATION_BACKUP = Path(__file__).resolve().parents[1] / ".mutation_backup"


def pytest_sessionstart(session):
    """Refuse to test a tree that a killed benchmarks/mutation_check.py left with a bug in it."""
    if os.environ.get("AWESOMEDOG_MUTATION_RUN") != "1" and any(MUTATION_BACKUP.glob("*.json")):
        pytest.exit(
            f"{MUTATION_BACKUP} holds the originals of files a killed mutation check left mutated: "
            "run `python benchmarks/mutation_check.py --list` to restore them",
            returncode=3,
        )


def flat_track(cones=None, boxes=(), ramps=()) -> Track:
    """An open 20 x 20 m floor (optionally with a few obstacles) for tests."""
    return Track(
        name="flat",
        cones=np.zeros((0, 3)) if cones is None else np.asarray(cones, dtype=float),
        boxes=tuple(boxes),
        ramps=tuple(ramps),
        spawn=Pose2D(0.0, 0.0, 0.0),
        finish=FinishLine.northward(-1.0, 1.0, 9.0),
        bounds=Bounds(-10.0, 10.0, -10.0, 10.0),
        centerline=np.array([[0.0, 0.0], [10.0, 0.0]]),
    )


@pytest.fixture
def course() -> Track:
    return Track.load("course")


@pytest.fixture
def run_cli(capsys):
    """``run_cli([...])`` runs ``awesomedog ...`` in this process: ``(exit code, stdout, stderr)``
    (argparse's ``SystemExit`` counted as an exit code; any other exception propagates)."""
    from awesomedog_gym.cli import main

    def run(argv):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as exc:
            code = exc.code
        out, err = capsys.readouterr()
        return code, out, err

    return run


@pytest.fixture(scope="session")
def offscreen_gl():
    """Skip (naming the cause) where no offscreen OpenGL context can be made (MUJOCO_GL=egl without EGL);
    only making the context is guarded, so a rendering bug still fails its test."""
    import mujoco

    try:
        context = mujoco.GLContext(64, 48)
        context.make_current()
    except (ImportError, RuntimeError, mujoco.FatalError) as exc:
        pytest.skip(f"no offscreen OpenGL context (MUJOCO_GL={os.environ.get('MUJOCO_GL')}): {type(exc).__name__}: {exc}")
    context.free()


@pytest.fixture(scope="session")
def ray_cluster():
    """A local Ray with 2 CPUs, started once and shared by every test that asks for it (skipped
    only where Ray is not installed: it is the optional ``distributed`` extra)."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, logging_level="ERROR")
    yield ray
    ray.shutdown()
