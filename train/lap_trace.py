"""One expert lap of a suite's course, traced: every ``every`` s of simulated time a row of the FSM
state, the trunk's pose and tilt, the command and the scripted gait's internals.

The lap is the README suite tables' (``report_lap_job``: start jitter 0.1 m / 10 deg), so a trace is
the lap a census counted. Row keys (:data:`COLUMNS`): ``t`` (s, simulated), ``state`` (the FSM's
integer: 3 FOLLOW_PATH, 4 UPSTAIR, 6 SLOPE, ...), ``x y z`` (m, world frame, the trunk), ``yaw pitch
roll`` (deg; pitch positive nose down), ``speed turn amp`` (the command), ``yaw_i speed_i`` (the gait's
integrals, rad/s and m/s), ``ground`` (m, under the trunk), ``cones`` (hit so far). Used by
``benchmarks/lap_trace.py`` (one lap as a table or CSV) and ``benchmarks/climb_tilt.py`` (every climb
of many laps).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

#: The keys of a trace row, in the order of the table and the CSV.
COLUMNS = ("t", "state", "x", "y", "z", "yaw", "pitch", "roll", "speed", "turn", "amp", "yaw_i", "speed_i", "ground", "cones")


def trace_lap(
    suite: str, index: int, seed: int, every: float, odometry_noise: float = 0.0, expert_config: dict[str, Any] | None = None
) -> tuple[dict[str, Any], list[dict[str, float]]]:
    """The lap's record and its trace rows (see the module docstring); ``expert_config``: ExpertConfig overrides."""
    from awesomedog_gym.gait_sim import euler_of_rotation
    from awesomedog_gym.train.suite_eval import report_lap_job, run_job

    rows: list[dict[str, float]] = []

    def observe(env: Any, policy: Any):
        expert = getattr(policy, "expert", policy)
        inner = env.unwrapped
        next_t = [0.0]

        def on_step(obs: Any, action: Any, info: dict[str, Any]) -> None:
            t = float(inner.data.time)
            if t + 1e-9 < next_t[0]:
                return
            next_t[0] = t + every
            q = inner.data.qpos
            roll, pitch, yaw = (math.degrees(a) for a in euler_of_rotation(inner.reader.rotation(inner.data)))
            cmd = np.asarray(action, dtype=float).ravel()
            gait = getattr(inner, "gait", None)
            rows.append(
                {
                    "t": round(t, 2),
                    "state": int(expert.state),
                    "x": round(float(q[0]), 3),
                    "y": round(float(q[1]), 3),
                    "z": round(float(q[2]), 3),
                    "yaw": round(yaw, 1),
                    "pitch": round(pitch, 1),
                    "roll": round(roll, 1),
                    "speed": round(float(cmd[0]), 2) if len(cmd) > 0 else math.nan,
                    "turn": round(float(cmd[1]), 2) if len(cmd) > 1 else math.nan,
                    "amp": round(float(cmd[2]), 2) if len(cmd) > 2 else math.nan,
                    "yaw_i": round(float(getattr(gait, "yaw_i", math.nan)), 3),
                    "speed_i": round(float(getattr(gait, "speed_i", math.nan)), 3),
                    "ground": round(float(inner.track.ground_height(float(q[0]), float(q[1]))), 3),
                    "cones": int(info.get("cones_hit", 0)),
                }
            )

        return on_step

    job = report_lap_job(suite, index, seed, odometry_noise, expert_config)
    record = run_job(job, observe)
    return record, rows
