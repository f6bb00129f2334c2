"""Which steps the scripted gait climbs: a block across the approach, entered square-on or at an angle.

Prints, per block height, approach angle and climb command (speed, turn, amplitude), how many of N
jittered starts (0.05 m, 0.1 rad around the approach angle) got 0.3 m past the block's far edge
(up and down again) without a fall. The generator's ``CLIMB_LIMIT`` and the expert's climb command
rest on this table (generalisation.md's first table was the square-on column at speed 1.0).

    python benchmarks/step_climb.py [--starts 8] [--heights 0.06,0.08,0.09,0.10] [--angles 0,20]
        [--commands 1.0:0:1.4,1.0:0:1.6,1.0:1:1.6,1.0:2:1.6]
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from awesomedog_gym.gait import ScriptedGait
from awesomedog_gym.gait_sim import flat_track, simulate
from awesomedog_gym.track import Box
from awesomedog_gym.world import build_world

BLOCK_START_Y = 1.2  # m ahead of the spawn line (detection fires about 0.55 m before a block)
BLOCK_DEPTH = 1.2  # m along the approach (the generator's steps are 0.8-1.4 m deep)


def climbs(
    height: float, angle_deg: float, command: tuple[float, float, float], starts: int, seconds: float = 8.0
) -> tuple[int, int]:
    """(starts that got 0.3 m past the block's far edge without falling, falls)."""
    y0 = BLOCK_START_Y
    track = dataclasses.replace(flat_track(), boxes=(Box("step", -2.0, 2.0, y0, y0 + BLOCK_DEPTH, height),))
    model, _ = build_world(track)
    rng = np.random.default_rng(0)
    over = falls = 0
    for _ in range(starts):
        yaw = math.pi / 2 + math.radians(angle_deg) + rng.uniform(-0.1, 0.1)
        pose = (rng.uniform(-0.05, 0.05), 0.5, yaw)
        result = simulate(model, ScriptedGait(), np.array(command), seconds, start_pose=pose, track=track)
        falls += result.fell
        over += (not result.fell) and result.xyz[-1, 1] > y0 + BLOCK_DEPTH + 0.3
    return over, falls


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--starts", type=int, default=8)
    p.add_argument("--heights", default="0.06,0.08,0.09,0.10")
    p.add_argument("--angles", default="0,20")
    p.add_argument("--commands", default="1.0:0:1.4,1.0:0:1.6,1.0:1:1.6,1.0:2:1.6", help="speed:turn:amplitude triples")
    args = p.parse_args()
    heights = [float(h) for h in args.heights.split(",")]
    angles = [float(a) for a in args.angles.split(",")]
    commands = [tuple(float(v) for v in c.split(":")) for c in args.commands.split(",")]
    header = " | ".join(f"({s:g}, {t:g}, {a:g})" for s, t, a in commands)
    print(f"| height (m) | approach (deg) | {header} |")
    print("|---|---|" + "---|" * len(commands))
    for height in heights:
        for angle in angles:
            cells = []
            for command in commands:
                over, falls = climbs(height, angle, command, args.starts)
                cells.append(f"{over}/{args.starts} ({falls} falls)")
            print(f"| {height:g} | {angle:g} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
