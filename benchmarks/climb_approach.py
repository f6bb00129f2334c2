"""Climbs as the expert approaches them: a walk along a line, the climb command from detection on.

``step_climb.py`` holds one command from a standstill; the expert instead walks up at the path
law's 0.7 m/s (amplitude 1) and switches to its climb command where detection fires, about
0.55 m before the riser, steering along its path with the turn clipped to the climb limit.
This script does that on a single block across the approach: per block height and approach angle
(the line's angle off square-on), how many of N jittered starts (0.05 m across the line, 0.1 rad
of heading) end 0.3 m past the block's far edge without a fall. ``--gait-config`` passes
``ScriptedGait`` overrides, so a gait change is measured here before it goes into the loop
(``failure_census.py`` on ``train-*`` suites).

    python benchmarks/climb_approach.py [--starts 12] [--heights 0.07,0.085,0.10] [--angles 0,20,35]
        [--gait-config '{"level_gain": 0.5}'] [--climb-command 1.0:0:1.4] [--max-turn 2.0] [--json out.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from multiprocessing import Pool
from typing import Any

import numpy as np

BLOCK_START = 1.5  # m along +y from the line's reference point to the riser
BLOCK_DEPTH = 1.0  # m (the generator's steps are 0.8-1.4 m deep)
DETECTION_AHEAD = 0.55  # m before the riser where the expert's detection fires (the climb command starts)
WALK_SPEED = 0.7  # the path law's top speed (ControllerConfig), the approach's command
STEER_GAIN = 2.0  # turn per rad of heading error (the line follower of gait_sim)
CROSS_GAIN = 2.0  # rad of heading correction per atan(m) of cross-track error


def climb_run(job: tuple[dict[str, Any], tuple[float, float, float], float, float, float, int]) -> dict[str, Any]:
    """Starts over a block of ``height`` m approached ``angle_deg`` off square-on: over and falls."""
    from awesomedog_gym.gait import ScriptedGait
    from awesomedog_gym.gait_sim import flat_track, simulate
    from awesomedog_gym.track import Box
    from awesomedog_gym.world import build_world

    gait_config, climb_command, max_turn, height, angle_deg, starts = job
    y0, y1 = BLOCK_START, BLOCK_START + BLOCK_DEPTH
    track = dataclasses.replace(flat_track(), boxes=(Box("step", -4.0, 4.0, y0, y1, height),))
    model, _ = build_world(track)
    rng = np.random.default_rng([int(round(height * 1000)), int(round(angle_deg))])
    heading = math.pi / 2 + math.radians(angle_deg)
    d = (math.cos(heading), math.sin(heading))
    over = falls = 0
    for _ in range(starts):
        offset = rng.uniform(-0.05, 0.05)
        start = (-d[0] + offset, -d[1], heading + rng.uniform(-0.1, 0.1))

        def command(t: float, state: Any, pose: np.ndarray) -> np.ndarray:
            left = d[0] * pose[1] - d[1] * pose[0]  # cross-track error, + left of the line through (0, 0)
            error = (heading - math.atan(CROSS_GAIN * left) - pose[2] + math.pi) % (2 * math.pi) - math.pi
            climbing = y0 - DETECTION_AHEAD < pose[1] < y1 + 0.3
            speed, amplitude, limit = (climb_command[0], climb_command[2], max_turn) if climbing else (WALK_SPEED, 1.0, 2.0)
            return np.array([speed, float(np.clip(-STEER_GAIN * error, -limit, limit)), amplitude])

        result = simulate(
            model, ScriptedGait(**gait_config), command, 12.0, start_pose=start, track=track, until=lambda xyz: xyz[1] > y1 + 0.4
        )
        falls += result.fell
        over += (not result.fell) and result.xyz[-1, 1] > y1 + 0.3
    return {"height": height, "angle_deg": angle_deg, "starts": starts, "over": over, "falls": falls}


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",")]


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--starts", type=int, default=12)
    p.add_argument("--heights", default="0.07,0.085,0.10")
    p.add_argument("--angles", default="0,20,35")
    p.add_argument("--gait-config", default="{}", help="ScriptedGait overrides (JSON object)")
    p.add_argument("--climb-command", default="1.0:0:1.4", help="speed:turn:amplitude from detection on")
    p.add_argument("--max-turn", type=float, default=2.0, help="the climb's turn limit (ClimbSteeringConfig.max_turn)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--json", default=None)
    args = p.parse_args()
    try:
        gait_config = json.loads(args.gait_config)
        climb = tuple(float(v) for v in args.climb_command.split(":"))
        heights, angles = _floats(args.heights), _floats(args.angles)
    except ValueError as err:
        p.error(f"bad argument: {err}")
    if not isinstance(gait_config, dict) or len(climb) != 3:
        p.error("--gait-config must be a JSON object and --climb-command speed:turn:amplitude")
    jobs = [(gait_config, climb, args.max_turn, h, a, args.starts) for h in heights for a in angles]
    with Pool(args.workers) as pool:
        rows = pool.map(climb_run, jobs, chunksize=1)
    print(f"| height (m) | {' | '.join(f'{a:g} deg' for a in angles)} |")
    print("|---|" + "---|" * len(angles))
    for h in heights:
        cells = [f"{r['over']}/{r['starts']} ({r['falls']} falls)" for r in rows if r["height"] == h]
        print(f"| {h:g} | " + " | ".join(cells) + " |")
    total, n = sum(r["over"] for r in rows), sum(r["starts"] for r in rows)
    print(f"over {total}/{n}, falls {sum(r['falls'] for r in rows)}")
    if args.json:
        from awesomedog_gym.provenance import write_result_json

        payload = {"gait_config": gait_config, "climb_command": list(climb), "max_turn": args.max_turn, "rows": rows}
        write_result_json(args.json, {**payload, "over": total, "starts": n})


if __name__ == "__main__":
    main()
