"""Which humps the scripted gait climbs: a ramp up and a ramp down across a straight approach.

Prints, per ramp angle and ramp length, how many of N jittered starts (0.05 m, 0.1 rad) got
past the hump without a fall under a fixed command: the expert's SLOPE mode (0.6, 0, 1.2)
and the default walk (1.0, 0, 1.0). The generator's ``SLOPE_LIMIT_DEG`` rests on this table.

    python benchmarks/hump_climb.py [--starts 4] [--angles 8,10,12,14] [--runs 0.4,0.6]
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from awesomedog_gym.gait import ScriptedGait
from awesomedog_gym.gait_sim import flat_track, simulate
from awesomedog_gym.track import Ramp
from awesomedog_gym.world import build_world

COMMANDS = {"SLOPE (0.6, 0, 1.2)": (0.6, 0.0, 1.2), "default (1.0, 0, 1.0)": (1.0, 0.0, 1.0)}
HUMP_START_Y = 2.0  # m ahead of the spawn line


def climbs(
    angle_deg: float, run: float, command: tuple[float, float, float], starts: int, seconds: float = 10.0
) -> tuple[int, int]:
    """(starts that got 0.3 m past the hump without falling, falls)."""
    peak = run * math.tan(math.radians(angle_deg))
    y0 = HUMP_START_Y
    ramps = (Ramp("up", -1.5, 1.5, y0, y0 + run, 0.0, peak), Ramp("down", -1.5, 1.5, y0 + run, y0 + 2 * run, peak, 0.0))
    track = dataclasses.replace(flat_track(), ramps=ramps)
    model, _ = build_world(track)
    rng = np.random.default_rng(0)
    over = falls = 0
    for _ in range(starts):
        pose = (rng.uniform(-0.05, 0.05), 0.5, math.pi / 2 + rng.uniform(-0.1, 0.1))
        result = simulate(model, ScriptedGait(), np.array(command), seconds, start_pose=pose, track=track)
        falls += result.fell
        over += (not result.fell) and result.xyz[-1, 1] > y0 + 2 * run + 0.3
    return over, falls


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--starts", type=int, default=4)
    p.add_argument("--angles", default="8,10,12,14")
    p.add_argument("--runs", default="0.4,0.6")
    args = p.parse_args()
    angles = [float(a) for a in args.angles.split(",")]
    runs = [float(r) for r in args.runs.split(",")]
    print("| angle (deg) | ramp (m) | " + " | ".join(COMMANDS) + " |")
    print("|---|---|" + "---|" * len(COMMANDS))
    for angle in angles:
        for run in runs:
            cells = []
            for command in COMMANDS.values():
                over, falls = climbs(angle, run, command, args.starts)
                cells.append(f"{over}/{args.starts} over, {falls} falls")
            print(f"| {angle:g} | {run:g} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
