"""Exact, faster ``mj_multiRay`` for a camera's fixed fan of rays: tile culling and threads.

``mj_multiRay`` tests every ray against every geom of every body that its bounding
sphere passes, even geoms its ``geomgroup`` eliminates: per ray it loops over all ~130 geoms
of the course (robot included), ~120 ns per ray before any geom is hit-tested. This caster gives
each call only the geoms that a ray of it *can* hit, so the loop is a few geoms long:

- **World-only cast model** (the "geom-group culling" lever): a private copy of the ``MjModel``
  whose world body holds, in its first geom slots, only the geoms of the cast groups (floor,
  blocks, cones), and whose robot bodies hold none. It is never stepped: the physics model is
  untouched.
- **Tile culling**: the image is split into tiles (``tile`` pixels square). A tile's rays lie in
  a cone about its axis (half-angle fixed in the camera frame); a geom whose bounding sphere
  (its ``geom_aabb`` around its pose) lies outside that cone, widened by the sphere's angular
  radius and a 1e-6 rad margin, cannot be hit by any ray of the tile and is left out of the
  tile's call. Planes are always kept.
- **Threads**: tiles are split over the calling thread and a small persistent thread pool
  (MuJoCo's bindings release the GIL), each taking the next run of tiles when free; each thread
  has its own model copy and ``MjData`` (``mj_multiRay`` allocates on the ``MjData`` stack, so a
  shared one is not thread-safe). A run's rays get the same result whichever thread casts them, so
  the image does not depend on scheduling.

Exactness: every geom a tile keeps is tested by ``mj_multiRay`` itself with the same arrays
(type, size, AABB, bounding radius, mesh, world pose copied from the simulation's ``MjData``),
and every geom it leaves out misses every ray of the tile; the nearest hit of each ray is
therefore the same double as ``mj_multiRay`` on the simulation model gives (checked bit for bit
in ``tests/test_raycast.py``). Only the id of the hit geom may differ where two geoms are hit at
exactly the same distance. Moving geoms (free cones) work too: their poses are read every cast.
"""

from __future__ import annotations

import copy
import os
from concurrent.futures import ThreadPoolExecutor, wait
from dataclasses import dataclass

import mujoco
import numpy as np

#: Geom types whose ray test reads only the per-geom arrays copied into the slots (and meshes,
#: which are shared by the copy). Others (height fields, SDFs) make the caster fall back to a
#: plain ``mj_multiRay`` on the simulation model.
_SLOT_TYPES = {
    int(mujoco.mjtGeom.mjGEOM_PLANE),
    int(mujoco.mjtGeom.mjGEOM_SPHERE),
    int(mujoco.mjtGeom.mjGEOM_CAPSULE),
    int(mujoco.mjtGeom.mjGEOM_ELLIPSOID),
    int(mujoco.mjtGeom.mjGEOM_CYLINDER),
    int(mujoco.mjtGeom.mjGEOM_BOX),
    int(mujoco.mjtGeom.mjGEOM_MESH),
}
#: Per-geom model arrays that ``mj_multiRay`` reads (elimination, bounding angles, hit tests).
_SLOT_MODEL_FIELDS = (
    "geom_type",
    "geom_dataid",
    "geom_size",
    "geom_aabb",
    "geom_rbound",
    "geom_group",
    "geom_matid",
    "geom_rgba",
)
#: Default culling tile edge, px: 40 x 40 tiles (48 at 320x240) balance the per-call cost of
#: ``mj_multiRay`` (~2 us + slot loading) against tighter culling (``benchmarks/raycast.py``: the
#: fastest at 120x90, within the machine's noise of 80 px at 320x240; 20 px is slower at both).
DEFAULT_TILE = 40
#: Angular safety margin of the tile test, rad (float error of the test itself is ~1e-8 rad).
ANGLE_MARGIN = 1e-6


def default_threads() -> int:
    """Threads of a caster when none is asked for: one per core this process may run on (a suite
    worker pinned to one core casts on one thread, not on all the machine's)."""
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


@dataclass(frozen=True)
class Tiles:
    """The rays grouped by image tile: ``order`` (N,) ray indices tile by tile, ``bounds`` (T + 1,)
    offsets of each tile in ``order``, ``planes`` (T, 4, 3) unit inward normals of the four planes
    through the origin that bound the tile's pyramid of rays and ``corners`` (T, 4, 3) its corner
    rays (ray frame)."""

    order: np.ndarray
    bounds: np.ndarray
    planes: np.ndarray
    corners: np.ndarray

    @classmethod
    def of(cls, unit_rays: np.ndarray, width: int, height: int, tile: int | None) -> "Tiles":
        """Tiles of ``tile`` x ``tile`` pixels over row-major (height, width) rays; ``None``: one tile.

        ``unit_rays`` must be a pinhole grid (each row and column of pixels on one plane through
        the origin), so the four corner rays of a tile span a pyramid holding all of its rays;
        checked here (``ValueError`` otherwise)."""
        n = width * height
        v, u = np.divmod(np.arange(n), width)
        size = max(width, height) if tile is None else int(tile)
        if size < 1:
            raise ValueError(f"tile must be a positive number of pixels, got {tile}")
        tile_id = (v // size) * (-(-width // size)) + u // size
        order = np.argsort(tile_id, kind="stable")
        counts = np.bincount(tile_id)
        bounds = np.concatenate([[0], np.cumsum(counts)])
        grid = unit_rays.reshape(height, width, 3)
        planes = np.empty((len(counts), 4, 3))
        corner_rays = np.empty((len(counts), 4, 3))
        for t in range(len(counts)):
            idx = order[bounds[t] : bounds[t + 1]]
            v0, v1, u0, u1 = v[idx].min(), v[idx].max(), u[idx].min(), u[idx].max()
            corners = [grid[v0, u0], grid[v0, u1], grid[v1, u1], grid[v1, u0]]
            corner_rays[t] = corners
            axis = unit_rays[idx].mean(axis=0)
            for k in range(4):
                nrm = np.cross(corners[k], corners[(k + 1) % 4])
                if np.linalg.norm(nrm) < 1e-12:  # a one-pixel-wide tile: widen by the axis direction
                    nrm = np.cross(corners[k], axis) if k % 2 == 0 else -np.cross(corners[(k + 1) % 4], axis)
                nrm /= np.linalg.norm(nrm)
                planes[t, k] = nrm if nrm @ axis >= 0 else -nrm
            if np.min(unit_rays[idx] @ planes[t].T) < -1e-12:
                raise ValueError("the rays are not a pinhole grid: a tile's corner rays do not bound it")
        return cls(order, bounds, planes, corner_rays)


class _Slots:
    """One thread's cast model copy and ``MjData``: the geoms of a call go into slots 0..c-1 of
    the world body, which holds nothing else; every other body holds no geom."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = copy.deepcopy(model)
        self.data = mujoco.MjData(self.model)
        m = self.model
        m.body_geomnum[:] = 0
        m.body_bvhadr[1:] = -1
        m.geom_bodyid[:] = 0
        if m.body_bvhadr[0] >= 0:  # the world body's bounding sphere must pass every ray: huge
            root = m.bvh_aabb[m.body_bvhadr[0]]
            root[:3] = 0.0
            root[3:] = 1e10
        self.data.xipos[0] = 0.0
        self.held = np.empty(0, dtype=np.int64)

    def load(self, source: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray) -> None:
        """Put ``geoms`` (ids in ``source``) in the slots, with their poses from ``data``."""
        m, c = self.model, len(geoms)
        if not np.array_equal(self.held, geoms):
            for name in _SLOT_MODEL_FIELDS:
                getattr(m, name)[:c] = getattr(source, name)[geoms]
            m.body_geomnum[0] = c
            self.held = geoms.copy()
        self.data.geom_xpos[:c] = data.geom_xpos[geoms]
        self.data.geom_xmat[:c] = data.geom_xmat[geoms]


class TiledRayCaster:
    """Casts a fixed fan of rays (``unit_rays`` (N,) x 3, unit, in a frame rotated by ``rot``
    into the world) from a point, as ``mj_multiRay(model, data, pnt, rays @ rot.T, groups, 1, -1,
    ..., cutoff)`` would, exactly, only faster.

    ``width`` x ``height``: the ray grid (row-major) that ``tile`` (pixels, ``None`` = one tile)
    splits; ``threads``: pool size (``None``: one per CPU); ``cull``: ``False`` keeps every cast
    geom in every tile (the world-only model alone). ``groups`` (6,) uint8 geom groups to cast.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        unit_rays: np.ndarray,
        width: int,
        height: int,
        groups: np.ndarray,
        cutoff: float,
        tile: int | None = 40,
        threads: int | None = None,
        cull: bool = True,
    ) -> None:
        self.unit_rays = np.ascontiguousarray(unit_rays, dtype=np.float64)
        if self.unit_rays.shape != (width * height, 3):
            raise ValueError(f"unit_rays must have shape ({width * height}, 3), got {self.unit_rays.shape}")
        self.groups = np.asarray(groups, dtype=np.uint8)
        self.cutoff = float(cutoff)
        self.cull = bool(cull)
        self.threads = default_threads() if threads is None else int(threads)
        if self.threads < 1:
            raise ValueError(f"threads must be >= 1, got {threads}")
        self.tiles = Tiles.of(self.unit_rays, width, height, tile)
        self._pool: ThreadPoolExecutor | None = None  # made on the first threaded cast
        self._pool_pid = os.getpid()
        self.bind(model)

    # ------------------------------------------------------------------ model
    def bind(self, model: mujoco.MjModel) -> None:
        """Cast from now on in ``model`` (the next course): new slot copies, same rays."""
        self.model = model
        group_of = np.clip(model.geom_group, 0, mujoco.mjNGROUP - 1)
        cast = np.flatnonzero(self.groups[group_of] != 0)
        self.exact_slots = bool(np.all(np.isin(model.geom_type[cast], list(_SLOT_TYPES))))
        self._cast = cast
        self._is_plane = model.geom_type[cast] == int(mujoco.mjtGeom.mjGEOM_PLANE)
        self._aabb = model.geom_aabb[cast]
        self._half = self._aabb[:, 3:] * (1 + 1e-9) + 1e-12
        self._rbound = model.geom_rbound[cast]
        self._slots = [_Slots(model) for _ in range(self.threads)] if self.exact_slots else []

    def close(self) -> None:
        """Stop the threads (a later cast starts them again)."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None

    def __getstate__(self) -> dict:
        """Copies and pickles (e.g. of an env) get their own threads and slot models: the slot
        copies are not valid models to MuJoCo's loader, so they are rebuilt, not pickled."""
        state = self.__dict__.copy()
        state["_pool"] = None
        state["_slots"] = None
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._pool_pid = os.getpid()
        self.bind(self.model)

    # ---------------------------------------------------------------- culling
    def candidates(self, data: mujoco.MjData, pnt: np.ndarray, rot: np.ndarray) -> list[np.ndarray]:
        """Per tile, the ids (in the simulation model) of the cast geoms a ray of it may hit.

        A geom is left out of a tile when its box (``geom_aabb`` at its pose, grown by 1e-9
        relative and 1e-12 m) lies wholly more than 1 nm outside one of the tile's four
        planes; a plane geom is left out when every corner ray of the tile points more than 1e-9
        to its back (``mj_multiRay`` rejects rays with ``normal . ray > -1e-15``: all of the tile's
        rays, which are positive sums of its corner rays)."""
        cast = self._cast
        planes = self.tiles.planes
        if not self.cull:
            return [cast] * len(planes)
        xpos, xmat = data.geom_xpos[cast], data.geom_xmat[cast].reshape(-1, 3, 3)
        centre = xpos + np.einsum("gij,gj->gi", xmat, self._aabb[:, :3])
        normals = planes.reshape(-1, 3)  # (4 T, 3) in the ray frame
        # Box support along each normal: n.c + sum_k h_k |n.a_k|, all in the ray frame.
        support = normals @ ((centre - pnt) @ rot).T
        for k in range(3):
            support += np.abs(normals @ (xmat[:, :, k] @ rot).T) * self._half[:, k]
        keep = np.all(support.reshape(len(planes), 4, -1) >= -1e-9, axis=1)
        plane_normal = xmat[self._is_plane][:, :, 2] @ rot  # (P, 3) in the ray frame
        facing = np.min(self.tiles.corners @ plane_normal.T, axis=1) <= 1e-9  # (T, P)
        keep[:, self._is_plane] = facing
        # mj_multiRay drops geoms beyond the cutoff by this very test (with a margin here).
        beyond = np.linalg.norm(xpos - pnt, axis=1) > self.cutoff + self._rbound + 1e-6
        keep &= ~beyond[None, :]
        return [cast[row] for row in keep]

    # ------------------------------------------------------------------- cast
    def cast(
        self, data: mujoco.MjData, pnt: np.ndarray, rot: np.ndarray, vec: np.ndarray, dist: np.ndarray, geomid: np.ndarray
    ) -> None:
        """``mj_multiRay(model, data, pnt, vec, groups, 1, -1, geomid, dist, None, N, cutoff)``, exactly.

        ``vec`` (3 N,): the world ray directions, ``unit_rays @ rot.T`` flattened (computed by the
        caller, so they are the very doubles a plain ``mj_multiRay`` would get); ``rot`` (3, 3) only
        places the tiles; ``data``: the simulation's (poses after forward). Fills ``dist`` (N,) ray
        lengths (-1 = no hit) and ``geomid`` (N,) simulation geom ids."""
        self.cast_many([(data, pnt, rot, vec, dist, geomid)])

    def cast_many(self, jobs: list[tuple]) -> None:
        """:meth:`cast` for several ``(data, pnt, rot, vec, dist, geomid)`` at once (e.g. the envs of
        a vector env on this model): all their tiles share the thread pool."""
        if not self.exact_slots:
            for data, pnt, _, vec, dist, geomid in jobs:
                mujoco.mj_multiRay(self.model, data, pnt, vec, self.groups, 1, -1, geomid, dist, None, len(dist), self.cutoff)
            return
        order = self.tiles.order
        bounds = self.tiles.bounds
        work = []  # (job, first ray, end ray, geoms): runs of consecutive tiles with the same geoms
        tiled = []
        for j, (data, pnt, rot, vec, _, _) in enumerate(jobs):
            pnt = np.array(pnt, dtype=np.float64)
            rot = np.asarray(rot, dtype=np.float64).reshape(3, 3)
            # np.take: the same rows as fancy indexing, three times faster (0.7 against 2.2 ms at 320x240)
            vec_t = np.take(np.asarray(vec, dtype=np.float64).reshape(-1, 3), order, axis=0).reshape(-1)
            tiled.append((pnt, vec_t, np.empty(len(order)), np.empty(len(order), dtype=np.int32)))
            for t, geoms in enumerate(self.candidates(data, pnt, rot)):
                if work and work[-1][0] == j and np.array_equal(work[-1][3], geoms):
                    work[-1] = (j, work[-1][1], int(bounds[t + 1]), geoms)  # tiles are contiguous in `order`
                else:
                    work.append((j, int(bounds[t]), int(bounds[t + 1]), geoms))
        if self.threads > 1:  # no run longer than a quarter of a thread's share of the rays
            longest = max(1, -(-len(order) // (4 * self.threads)))
            work = [(j, a0, min(a0 + longest, b), g) for j, a, b, g in work for a0 in range(a, b, longest)]
        # Each thread takes the next run when free (a run with cones costs many sky runs); thread k
        # loads its runs' geoms into its own slots, so who casts a run does not change its result.
        n_runs = min(self.threads, len(work))
        shared = iter(work)  # next() holds the GIL: no run is taken twice

        def run(k: int) -> None:
            slots = self._slots[k]
            for j, a, b, geoms in shared:
                pnt, vec_t, d_out, g_out = tiled[j]
                if len(geoms) == 0:
                    d_out[a:b] = -1.0
                    g_out[a:b] = -1
                    continue
                slots.load(self.model, jobs[j][0], geoms)
                g_view = g_out[a:b]
                mujoco.mj_multiRay(
                    slots.model,
                    slots.data,
                    pnt,
                    vec_t[3 * a : 3 * b],
                    self.groups,
                    1,
                    -1,
                    g_view,
                    d_out[a:b],
                    None,
                    b - a,
                    self.cutoff,
                )
                hit = g_view >= 0
                g_view[hit] = geoms[g_view[hit]]  # slot -> simulation geom id

        if n_runs <= 1:
            run(0)
        else:
            if self._pool is None or self._pool_pid != os.getpid():  # none yet, or inherited by a fork
                self._pool = ThreadPoolExecutor(self.threads - 1, thread_name_prefix="raycast")
                self._pool_pid = os.getpid()
            helpers = [self._pool.submit(run, k) for k in range(1, n_runs)]
            try:
                run(0)  # the calling thread casts too
            finally:
                wait(helpers)
            for h in helpers:
                h.result()  # a helper's error, raised here
        for (_, _, _, _, dist, geomid), (_, _, d_out, g_out) in zip(jobs, tiled):
            dist[order] = d_out
            geomid[order] = g_out
