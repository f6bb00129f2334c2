"""Shared fixtures. Headless rendering: MuJoCo uses EGL unless the caller chose a backend."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from awesomedog_gym.track import Bounds, FinishLine, Pose2D, Track  # noqa: E402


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
