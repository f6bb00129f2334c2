"""Course generator (PLACEHOLDER being replaced by the lead: same signature, same DIFFICULTIES keys).

``generate_course(seed, difficulty) -> Track``, deterministic per seed.
"""

from __future__ import annotations

import math

import numpy as np

from awesomedog_gym.track import Bounds, Box, ConeShape, FinishLine, Pose2D, Track

DIFFICULTIES = {"easy": 0.04, "medium": 0.06, "hard": 0.09}


def generate_course(seed: int, difficulty: str) -> Track:
    if difficulty not in DIFFICULTIES:
        raise ValueError(f"unknown difficulty {difficulty!r}; difficulties: {', '.join(DIFFICULTIES)}")
    rng = np.random.default_rng([int(seed), list(DIFFICULTIES).index(difficulty)])
    length = float(rng.uniform(6.0, 9.0))
    half = float(rng.uniform(0.45, 0.8))
    ys = np.arange(-0.5, length + 0.5, 0.375)
    cones = np.array([[s * half, y, 0.0] for s in (-1, 1) for y in ys])
    step_y = float(rng.uniform(2.5, length - 2.5))
    h = float(rng.uniform(0.5, 1.0) * DIFFICULTIES[difficulty])
    box = Box("step0", -half - 0.3, half + 0.3, step_y, step_y + 1.2, h)
    cones[:, 2] = np.where((cones[:, 1] >= step_y) & (cones[:, 1] <= step_y + 1.2), h, 0.0)
    return Track(name=f"gen-{difficulty}-{seed}", cones=cones, boxes=(box,), ramps=(), spawn=Pose2D(0.0, 0.0, math.pi / 2),
                 finish=FinishLine.northward(-half, half, length - 1.0), bounds=Bounds(-3, 3, -2, length + 2),
                 centerline=np.array([[0.0, 0.0], [0.0, length]]), cone_shape=ConeShape(), description="placeholder")
