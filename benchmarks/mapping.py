"""Mapping benchmark: numpy vs OctoMap voxel maps on depth frames along the course.

For each frame size, the dog is placed kinematically at evenly spaced poses along the
track's centre line (facing along it) and the depth camera renders one frame per pose.
Each backend's :class:`~awesomedog_gym.experts.mapper.Mapper` then integrates the frames
in order; the time per frame is ``Mapper.update`` (depth -> points -> world -> ground
filter -> voxel insert) plus both projections (``map1`` and ``map2``). Agreement is
measured on the final maps: the share of cells that either backend marks known (free or
occupied) on which both agree, and the same over cells either marks occupied.

numpy timings are the per-frame minimum over ``--repeats`` runs of the whole sequence
(the machine may be shared), OctoMap's one run. Prints a markdown table.

    .venv/bin/python benchmarks/mapping.py [--frames 24] [--sizes 320x240,80x60] [--repeats 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import math
import os
import time

import mujoco
import numpy as np

from awesomedog_gym.experts.mapper import Mapper
from awesomedog_gym.experts.occupancy_grid import OCCUPIED, UNKNOWN
from awesomedog_gym.provenance import write_result_json
from awesomedog_gym.robot import DEFAULT_POSE
from awesomedog_gym.sensors import DepthCamera
from awesomedog_gym.track import Track
from awesomedog_gym.world import build_world

TRUNK_HEIGHT = 0.27


def render_frames(track: Track, width: int, height: int, n: int):
    model, ids = build_world(track)
    data = mujoco.MjData(model)
    cam = DepthCamera(model, width=width, height=height)
    frames = []
    for x, y, yaw in track.centerline_poses(n):
        data.qpos[:3] = [x, y, TRUNK_HEIGHT + float(track.ground_height(x, y))]
        data.qpos[3:7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        data.qpos[7:15] = DEFAULT_POSE
        mujoco.mj_forward(model, data)
        frames.append((cam.render(data), data.xpos[ids.trunk_body].copy(), data.xmat[ids.trunk_body].reshape(3, 3).copy()))
    return frames, cam.intrinsics


def run(mapper: Mapper, frames, intrinsics) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-frame seconds of (update, both projections) wall time, and of both in CPU time."""
    mapper.reset()
    t_ins, t_proj, t_cpu = [], [], []
    for depth, pos, rot in frames:
        c0 = time.process_time()
        t0 = time.perf_counter()
        mapper.update(depth, intrinsics, pos, rot)
        t1 = time.perf_counter()
        _ = mapper.map1, mapper.map2
        t2 = time.perf_counter()
        t_cpu.append(time.process_time() - c0)
        t_ins.append(t1 - t0)
        t_proj.append(t2 - t1)
    return np.array(t_ins), np.array(t_proj), np.array(t_cpu)


def agreement(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    known = (a != UNKNOWN) | (b != UNKNOWN)
    occ = (a == OCCUPIED) | (b == OCCUPIED)
    return float(np.mean(a[known] == b[known])), float(np.mean(a[occ] == b[occ]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=24, help="frames along the centre line (default 24)")
    ap.add_argument("--sizes", default="320x240,80x60", help="comma-separated WxH frame sizes")
    ap.add_argument("--repeats", type=int, default=3, help="numpy runs per size; per-frame minimum is reported")
    ap.add_argument("--no-octomap", action="store_true", help="skip the OctoMap reference")
    ap.add_argument("--json", help="also write the table and its provenance to this JSON file")
    args = ap.parse_args()
    load_before = os.getloadavg()[0]
    track = Track.load("course")
    rows = []
    for size in args.sizes.split(","):
        w, h = (int(v) for v in size.lower().split("x"))
        frames, intr = render_frames(track, w, h, args.frames)
        n_points = int(np.median([np.sum((d > 0) & np.isfinite(d)) for d, _, _ in frames]))
        results = {}
        variants = [
            ("numpy", dict(backend="numpy"), args.repeats),
            ("numpy, one ray per point", dict(backend="numpy", dedupe_rays=False), 1),
        ]
        if not args.no_octomap:
            variants.append(("octomap", dict(backend="octomap"), 1))
        for name, kw, reps in variants:
            mapper = Mapper(track, **kw)
            best_ins = best_proj = best_cpu = None
            for _ in range(reps):
                ti, tp, tc = run(mapper, frames, intr)
                best_ins = ti if best_ins is None else np.minimum(best_ins, ti)
                best_proj = tp if best_proj is None else np.minimum(best_proj, tp)
                best_cpu = tc if best_cpu is None else np.minimum(best_cpu, tc)
            results[name] = (best_ins, best_proj, best_cpu, mapper.map1.data.copy(), mapper.map2.data.copy())
        ref = results.get("octomap")
        for name, (ti, tp, tc, m1, m2) in results.items():
            total = ti + tp
            row = {
                "frame": f"{w}x{h}",
                "points": n_points,
                "backend": name,
                "median": np.median(total) * 1e3,
                "p90": np.percentile(total, 90) * 1e3,
                "cpu": np.median(tc) * 1e3,
                "insert": np.median(ti) * 1e3,
                "proj": np.median(tp) * 1e3,
            }
            if ref is not None:
                ref_total = ref[0] + ref[1]
                row["speedup"] = np.median(ref_total) / np.median(total)
                row["speedup_insert"] = np.median(ref[0]) / np.median(ti)
                row["a1"] = agreement(m1, ref[3])
                row["a2"] = agreement(m2, ref[4])
            rows.append(row)

    load_after = os.getloadavg()[0]
    print(
        f"Mapping along the course: {args.frames} frames per size, {os.cpu_count()} CPUs, "
        f"load average {load_before:.1f} before / {load_after:.1f} after; time = Mapper.update + map1 + map2 per frame "
        f"(wall-clock median and 90th percentile, CPU-time median; update = depth -> voxels).\n"
    )
    print(
        "| frame | points/frame | backend | median ms | p90 ms | CPU ms | update ms | 2 projections ms "
        "| speed-up vs octomap (total / update) | map 1 agreement known / occupied | map 2 agreement known / occupied |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        sp = f"{r['speedup']:.0f}x / {r['speedup_insert']:.0f}x" if "speedup" in r else "-"
        a1 = f"{r['a1'][0]:.2%} / {r['a1'][1]:.2%}" if "a1" in r else "-"
        a2 = f"{r['a2'][0]:.2%} / {r['a2'][1]:.2%}" if "a2" in r else "-"
        print(
            f"| {r['frame']} | {r['points']} | {r['backend']} | {r['median']:.1f} | {r['p90']:.1f} | {r['cpu']:.1f} | "
            f"{r['insert']:.1f} | {r['proj']:.2f} | {sp} | {a1} | {a2} |"
        )

    if args.json:
        payload = {"frames": args.frames, "repeats": args.repeats, "load_average": [load_before, load_after], "rows": rows}
        write_result_json(args.json, payload)


if __name__ == "__main__":
    main()
