"""Depth ray-casting benchmark: each lever of the cast, ms per frame and x vs today's cast.

Frames: the dog placed kinematically at evenly spaced poses along the centre line of the
``course`` and of generated courses (facing along it), one depth frame per pose. Every lever
casts every frame; levers take turns frame by frame (so machine load hits them alike), each
frame ``--repeats`` times, keeping its fastest (wall clock; and its least CPU time, summed over
threads: the work, which machine load changes less); the table gives the median over frames.
"image vs today" compares every pixel with today's cast: the same doubles (bit for bit), or
the largest difference and the share of pixels more than 1 mm off.

Levers (cumulative where marked +):

- today: one ``mj_multiRay`` on the simulation model (geom groups world + cones, cutoff = range);
- no range cutoff: today without the cutoff (the cutoff's gain today; same image);
- world-only model: the caster's model copy holding only the world geoms (no robot in the loop);
- + tile culling: per 40 px tile only the geoms its rays can hit (also 20 and 80 px);
- + threads: the tiles over N threads (the default: one per CPU);
- cones as cylinders: the cone mesh swapped for a cylinder primitive of its base radius
  (not the same image: the most a cone primitive could gain);
- batched: ``render_batch`` of 4 envs' data, per frame.

    python benchmarks/raycast.py [--frames 12] [--size 320x240] [--repeats 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import copy
import math
import os
import time
from typing import Callable

import mujoco
import numpy as np

from awesomedog_gym.course_gen import generate_course
from awesomedog_gym.provenance import write_result_json
from awesomedog_gym.raycast import TiledRayCaster, default_threads
from awesomedog_gym.robot import DEFAULT_POSE, NOMINAL_HEIGHT
from awesomedog_gym.sensors import DepthCamera
from awesomedog_gym.track import Track
from awesomedog_gym.world import build_world

GENERATED = (("medium", 3), ("hard", 11))


def place(model: mujoco.MjModel, data: mujoco.MjData, track: Track, x: float, y: float, yaw: float) -> None:
    data.qpos[:3] = [x, y, NOMINAL_HEIGHT + float(track.ground_height(x, y))]
    data.qpos[3:7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    data.qpos[7:15] = DEFAULT_POSE
    mujoco.mj_forward(model, data)


def cylinder_cones(model: mujoco.MjModel, cone_geoms: np.ndarray) -> mujoco.MjModel:
    """A copy of ``model`` whose cone meshes are cylinders of the mesh's base radius and height
    (same geom frame; not the same image)."""
    m = copy.deepcopy(model)
    aabb = m.geom_aabb[cone_geoms]
    m.geom_type[cone_geoms] = mujoco.mjtGeom.mjGEOM_CYLINDER
    m.geom_dataid[cone_geoms] = -1
    m.geom_size[cone_geoms] = np.column_stack([aabb[:, 3], aabb[:, 5], np.zeros(len(aabb))])
    m.geom_aabb[cone_geoms, :3] = 0.0
    return m


class Scene:
    """One course's model, a data per frame (and 4 for the batch), and the levers' casts."""

    def __init__(self, track: Track, n_frames: int, width: int, height: int) -> None:
        self.track = track
        self.model, ids = build_world(track)
        poses = track.centerline_poses(n_frames)
        self.datas = []
        for x, y, yaw in poses:
            d = mujoco.MjData(self.model)
            place(self.model, d, track, x, y, yaw)
            self.datas.append(d)
        self.batch = [self.datas[(i + k) % len(self.datas)] for i in range(len(self.datas)) for k in range(4)]
        today = DepthCamera(self.model, width=width, height=height, tile=None)
        self.today = today
        unit, groups, rng = today._unit_cam, today._groups, today.intrinsics.max_range
        n = width * height
        cyl_model = cylinder_cones(self.model, ids.cone_geoms)
        self.levers: dict[str, Callable[[int], np.ndarray]] = {
            "today": lambda i: today.render(self.datas[i]),
            "no range cutoff (today without it)": lambda i: self._plain(self.model, i, 1e9),
        }

        def caster_lever(**kw):
            caster = TiledRayCaster(self.model, unit, width, height, groups, rng, **kw)
            return lambda i: self._cast(caster, i)

        self.levers["world-only model"] = caster_lever(tile=None, threads=1, cull=False)
        for tile in (20, 40, 80):
            self.levers[f"+ tile culling {tile} px"] = caster_lever(tile=tile, threads=1)
        threads = default_threads()
        self.levers[f"+ threads ({threads}), default"] = caster_lever(tile=40, threads=threads)
        cyl = TiledRayCaster(cyl_model, unit, width, height, groups, rng, tile=40, threads=1)
        self.levers["cones as cylinders, tiles 40 px, 1 thread"] = lambda i: self._cast(cyl, i, model=cyl_model)
        default = DepthCamera(self.model, width=width, height=height)
        self.levers["batched 4 envs, per frame"] = lambda i: default.render_batch(self.batch[4 * i : 4 * i + 4])[0]
        self.batch_size = {"batched 4 envs, per frame": 4}
        self._n = n
        self._groups, self._range = groups, rng

    def _vec(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        d = self.datas[i]
        cam = self.today
        pnt = d.cam_xpos[cam.camera_id]
        rot = d.cam_xmat[cam.camera_id].reshape(3, 3)
        return pnt, rot, (cam._unit_cam @ rot.T).reshape(-1)

    def _depth(self, dist: np.ndarray, geomid: np.ndarray) -> np.ndarray:
        return self.today._to_depth(dist, geomid).reshape(self.today.shape)

    def _plain(self, model: mujoco.MjModel, i: int, cutoff: float) -> np.ndarray:
        pnt, _, vec = self._vec(i)
        dist, gid = np.empty(self._n), np.empty(self._n, dtype=np.int32)
        mujoco.mj_multiRay(model, self.datas[i], pnt, vec, self._groups, 1, -1, gid, dist, None, self._n, cutoff)
        return self._depth(dist, gid)

    def _cast(self, caster: TiledRayCaster, i: int, model: mujoco.MjModel | None = None) -> np.ndarray:
        pnt, rot, vec = self._vec(i)
        dist, gid = np.empty(self._n), np.empty(self._n, dtype=np.int32)
        caster.cast(self.datas[i], pnt, rot, vec, dist, gid)
        return self._depth(dist, gid)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=12, help="frames along the course (default 12; generated: a third each)")
    ap.add_argument("--size", default="320x240", help="WxH of the depth image (default 320x240)")
    ap.add_argument("--repeats", type=int, default=3, help="casts per lever and frame; the fastest counts (default 3)")
    ap.add_argument("--json", help="also write the table and its provenance to this JSON file")
    args = ap.parse_args()
    try:
        w, h = (int(v) for v in args.size.lower().split("x"))
    except ValueError:
        ap.error(f"--size must be WxH, e.g. 320x240, got {args.size!r}")
    if args.frames < 1 or args.repeats < 1:
        ap.error("--frames and --repeats must be >= 1")
    load_before = os.getloadavg()[0]
    scenes = [Scene(Track.load("course"), args.frames, w, h)]
    scenes += [Scene(generate_course(seed, level), max(1, args.frames // 3), w, h) for level, seed in GENERATED]
    names = list(scenes[0].levers)
    times: dict[str, list[float]] = {k: [] for k in names}
    cpu: dict[str, list[float]] = {k: [] for k in names}
    diffs = dict.fromkeys(names, 0.0)
    off = dict.fromkeys(names, 0)  # pixels more than 1 mm off
    n_pixels = 0
    for scene in scenes:
        for i in range(len(scene.datas)):
            ref = scene.levers["today"](i)
            for name in names:
                best = best_cpu = math.inf
                for _ in range(args.repeats):
                    c0, t0 = time.process_time(), time.perf_counter()
                    image = scene.levers[name](i)
                    best = min(best, time.perf_counter() - t0)
                    best_cpu = min(best_cpu, time.process_time() - c0)
                times[name].append(best / scene.batch_size.get(name, 1))
                cpu[name].append(best_cpu / scene.batch_size.get(name, 1))
                err = np.abs(image.astype(np.float64) - ref)
                diffs[name] = max(diffs[name], float(np.max(err)))
                off[name] += int(np.count_nonzero(err > 1e-3))
            n_pixels += ref.size
    today = float(np.median(times["today"]))
    rows = [
        {
            "lever": k,
            "ms": float(np.median(v)) * 1e3,
            "speedup": today / float(np.median(v)),
            "cpu_ms": float(np.median(cpu[k])) * 1e3,
            "max_diff_m": diffs[k],
            "share_off_by_1mm": off[k] / n_pixels,
        }
        for k, v in times.items()
    ]
    n_frames = sum(len(s.datas) for s in scenes)
    load_after = os.getloadavg()[0]
    print(
        f"Depth casting at {w}x{h}: {n_frames} frames (course + generated {', '.join(f'{lv}-{s}' for lv, s in GENERATED)}), "
        f"{os.cpu_count()} CPUs, load average {load_before:.1f} before / {load_after:.1f} after; "
        f"median over frames of the fastest of {args.repeats} casts.\n"
    )
    print("| lever | ms per frame | x vs today | CPU ms per frame (all threads) | image vs today |")
    print("|---|---|---|---|---|")
    for r in rows:
        if r["max_diff_m"] == 0:
            diff = "same, bit for bit"
        else:
            diff = f"max {r['max_diff_m'] * 1e3:.1f} mm; {r['share_off_by_1mm']:.2%} of pixels > 1 mm off"
        print(f"| {r['lever']} | {r['ms']:.2f} | {r['speedup']:.2f}x | {r['cpu_ms']:.2f} | {diff} |")
    if args.json:
        write_result_json(
            args.json,
            {
                "size": [w, h],
                "frames": n_frames,
                "repeats": args.repeats,
                "load_average": [load_before, load_after],
                "cpus": os.cpu_count(),
                "rows": rows,
            },
        )


if __name__ == "__main__":
    main()
