"""Where the expert's laps go wrong: per course, the result and the FSM state at every cone hit and fall.

Runs the expert on courses of a suite (one lap each, start jitter 0.1 m / 10 deg, episode seed =
``--seed`` + course index as ``awesomedog evaluate --suite``), in ``--workers`` processes, and prints
one line per course that did not finish clean: the states (3 FOLLOW_PATH, 4 UPSTAIR, 6 SLOPE, ...)
in which cones were hit, and for a fall the nearest block, its height and the ground under the trunk.
The summary line counts finished, clean, falls and time-outs. Tune on ``train-*`` suites only.

    python benchmarks/failure_census.py --suite train-medium --courses 20-59 \\
        [--expert-config '{"control": {...}}'] [--json census.json]
"""

from __future__ import annotations

import argparse
import sys
from multiprocessing import Pool
from typing import Any

import numpy as np
from tqdm import tqdm

from awesomedog_gym.json_object import parse_json_object
from awesomedog_gym.provenance import write_result_json
from awesomedog_gym.suites import parse_course_selection
from awesomedog_gym.train.policies import expert_config


def _nearest_block(track: Any, x: float, y: float) -> dict[str, Any] | None:
    best = None
    for block in list(track.boxes) + list(track.ramps):
        centre = np.asarray(block.corners()).mean(axis=0)
        d = float(np.hypot(*(centre - [x, y])))
        height = getattr(block, "height", None)
        height = max(block.height_start, block.height_end) if height is None else height
        if best is None or d < best["distance"]:
            best = {"name": block.name, "distance": round(d, 2), "height": round(float(height), 3)}
    return best


def census_job(args: tuple[str, int, dict[str, Any], int, float]) -> dict[str, Any]:
    """One lap of course ``index`` of ``suite``: its record and the events (state, x, y) of cone hits and a fall."""
    from awesomedog_gym.train.suite_eval import report_lap_job, run_job

    suite, index, config, seed, odometry_noise = args
    hits: list[dict[str, Any]] = []
    held: dict[str, Any] = {}

    def observe(env: Any, policy: Any):
        count = [0]
        expert = getattr(policy, "expert", policy)
        held["env"] = env.unwrapped

        def on_step(obs: Any, action: Any, info: dict[str, Any]) -> None:
            n = int(info.get("cones_hit", 0))
            if n > count[0]:
                xy = env.unwrapped.data.qpos[:2]
                hits.append({"state": int(expert.state), "x": round(float(xy[0]), 2), "y": round(float(xy[1]), 2)})
                count[0] = n

        return on_step

    job = report_lap_job(suite, index, seed, odometry_noise, config)
    record = run_job(job, observe)
    out = {k: record[k] for k in ("finished", "cones_hit", "fell", "sim_time", "progress")}
    out.update(course=index, hits=hits)
    if record["fell"]:
        env = held["env"]
        x, y = (float(v) for v in env.data.qpos[:2])
        out["fall"] = {"x": round(x, 2), "y": round(y, 2), "ground": round(float(env.track.ground_height(x, y)), 3)}
        out["fall"]["block"] = _nearest_block(env.track, x, y)
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--suite", default="train-medium")
    p.add_argument("--courses", default="20", help="'N' (the first N), 'A-B' or 'i,j,k'")
    p.add_argument("--expert-config", default="{}", help="ExpertConfig overrides by stage (JSON)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--odometry-noise", type=float, default=0.0)
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--json", default=None)
    args = p.parse_args()
    try:
        config = parse_json_object(args.expert_config, "--expert-config")
        expert_config(config)  # a bad field is refused here, in one line, not in every worker
        courses = parse_course_selection(args.courses)
    except ValueError as exc:
        p.error(str(exc))
    jobs = [(args.suite, i, config, args.seed, args.odometry_noise) for i in courses]
    with Pool(args.workers) as pool:  # a bar on stderr: a census of 40 hard courses takes minutes
        laps = list(tqdm(pool.imap(census_job, jobs, chunksize=1), total=len(jobs), desc="laps", unit="lap", file=sys.stderr))
    for lap in laps:
        if lap["finished"] and lap["cones_hit"] == 0:
            continue
        hit_states = ",".join(str(h["state"]) for h in lap["hits"]) or "-"
        fall = lap.get("fall")
        fall_text = f" fell near {fall['block']['name']} ({fall['block']['height']} m), ground {fall['ground']} m" if fall else ""
        print(
            f"{args.suite}/{lap['course']}: finished {lap['finished']}, cones {lap['cones_hit']} (states {hit_states}){fall_text}"
        )
    summary = {
        "laps": len(laps),
        "finished": sum(lap["finished"] for lap in laps),
        "clean": sum(lap["finished"] and lap["cones_hit"] == 0 for lap in laps),
        "falls": sum(lap["fell"] for lap in laps),
        "timeouts": sum((not lap["finished"]) and (not lap["fell"]) for lap in laps),
    }
    print(f"{args.suite} courses {args.courses}: " + ", ".join(f"{k} {v}" for k, v in summary.items()))
    if args.json:
        payload = {"suite": args.suite, "courses": args.courses, "expert_config": config, "summary": summary, "laps": laps}
        write_result_json(args.json, payload)


if __name__ == "__main__":
    main()
