"""Global planner: navfn's cost conversion + 8-connected Dijkstra + any-angle smoothing.

World frame: x east, y north, metres. Works on a :class:`Costmap`.

1. Traversal cost per cell (navfn): ``c < 253 -> 50 + floor(0.8 c)``; 253 / 254 ->
   blocked; 255 -> 253 when ``allow_unknown`` else blocked.
2. Dijkstra from the goal cell over the 8-connected grid (``scipy.sparse.csgraph``,
   compiled), edge weight = step length (m, ``res`` or ``sqrt(2) res``) x the mean
   of the two cells' traversal costs. ``PlanResult.cost`` is this potential at the
   start cell (units: cost x metres; free space costs 50 per metre).
3. Smoothing by line-of-sight shortcutting (string pulling): from each anchor
   the farthest later turning point of the Dijkstra path (within
   ``max_shortcut`` m of arc) is taken whose straight segment has a
   *valley-shaped* traversal-cost profile over the cells it crosses (exact grid
   traversal): along the segment the cost never rises above both a lower value
   met before it and one met after it. So a segment between two free-space
   vertices stays in free space (out of the 252 band), one leaving the band only
   descends, and no segment enters a cost class higher than both of its ends
   (both ends are vertices of the Dijkstra path). The result is any-angle, not
   45 deg-stepped.
4. Resampled at (at most) map-resolution spacing, from ``start_xy`` to ``goal_xy``.

Start in a blocked cell (the robot within the inscribed band of a cone): the
path starts at ``start_xy``, goes straight to the nearest reachable unblocked
cell within ``start_snap_radius`` and continues from there (``reason`` says so;
``start_adjusted`` is True). Goal in a blocked cell: ``goal_snap_radius``
(default 0: fail). Start or goal outside the map: ``ValueError``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from awesomedog_gym.experts.costmap import Costmap
from awesomedog_gym.experts.path_arc import arc_lengths

COST_NEUTRAL = 50
COST_FACTOR = 0.8
COST_UNKNOWN_TRAVERSAL = 253  # navfn: COST_OBS - 1 for unknown cells when allowed

_SQRT2 = float(np.sqrt(2.0))


@dataclass
class PlanResult:
    """A planned path in the world frame.

    ``path``: (N, 2) world points (m), start first, goal last, spaced at most one
    map resolution apart (empty (0, 2) when not found). ``cost``: Dijkstra
    potential of the start cell (cost x m; inf when not found). ``reason``: why it
    failed, or notes on success ("" when nothing to say).
    """

    found: bool
    path: np.ndarray = field(repr=False)
    cost: float
    reason: str = ""
    start_adjusted: bool = False
    raw_path: np.ndarray | None = field(default=None, repr=False)  # Dijkstra cell centres (before smoothing)

    @property
    def length(self) -> float:
        """Path length in metres (0 when not found)."""
        if len(self.path) < 2:
            return 0.0
        return float(np.linalg.norm(np.diff(self.path, axis=0), axis=1).sum())


def traversal_costs(costs: np.ndarray, allow_unknown: bool = True) -> np.ndarray:
    """navfn's per-cell traversal costs (float, inf = blocked) of a uint8 costmap array."""
    lut = np.full(256, np.inf)
    c = np.arange(253)
    lut[:253] = COST_NEUTRAL + np.floor(COST_FACTOR * c)
    if allow_unknown:
        lut[255] = COST_UNKNOWN_TRAVERSAL
    return lut[np.asarray(costs, dtype=np.uint8)]


_OFFSETS = tuple((dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1) if dr or dc)


@lru_cache(maxsize=8)
def _grid_structure(height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    """CSR structure (indices, indptr) of the 8-connected graph on the grid padded by one cell.

    Node = flat index into the (height + 2, width + 2) padded grid; each interior
    node has its 8 neighbours (in ``_OFFSETS`` order), border nodes none.
    """
    hp, wp = height + 2, width + 2
    idx = np.arange(hp * wp).reshape(hp, wp)
    cols = np.stack([idx[1 + dr : hp - 1 + dr, 1 + dc : wp - 1 + dc] for dr, dc in _OFFSETS], axis=-1)
    counts = np.zeros(hp * wp, dtype=np.int64)
    counts[idx[1:-1, 1:-1].ravel()] = 8
    indptr = np.zeros(hp * wp + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    out = (cols.reshape(-1).astype(np.int32), indptr.astype(np.int32))
    for a in out:
        a.setflags(write=False)
    return out


def potential_from(
    trav: np.ndarray, source_index: int, resolution: float, limit: float = np.inf
) -> tuple[np.ndarray, np.ndarray]:
    """Dijkstra from one cell (flat index ``row * width + col``) over the 8-connected grid.

    Edge weight = step length (m) x mean traversal cost of its two cells; edges
    touching a blocked (inf) cell weigh inf and are never relaxed. Cells whose
    potential exceeds ``limit`` are left unexplored. Returns (distance,
    predecessor) as flat (height * width) arrays (inf / -9999 where unreachable;
    predecessors point towards the source).
    """
    h, w = trav.shape
    hp, wp = h + 2, w + 2
    indices, indptr = _grid_structure(h, w)
    tp = np.full((hp, wp), np.inf)
    tp[1:-1, 1:-1] = trav
    centre = tp[1:-1, 1:-1]
    data = np.empty((h, w, 8))
    for k, (dr, dc) in enumerate(_OFFSETS):
        np.add(centre, tp[1 + dr : hp - 1 + dr, 1 + dc : wp - 1 + dc], out=data[..., k])
    data *= 0.5 * resolution * np.array([_SQRT2 if dr and dc else 1.0 for dr, dc in _OFFSETS])
    n = hp * wp
    graph = csr_matrix((data.reshape(-1), indices, indptr), shape=(n, n))
    r, c = divmod(int(source_index), w)
    with np.errstate(invalid="ignore"):
        dist, pred = dijkstra(graph, directed=True, indices=(r + 1) * wp + (c + 1), return_predecessors=True, limit=float(limit))
    dist = dist.reshape(hp, wp)[1:-1, 1:-1].reshape(-1)
    pred = pred.reshape(hp, wp)[1:-1, 1:-1].reshape(-1)
    ok = pred >= 0
    pr, pc = np.divmod(pred[ok], wp)
    out = np.full(h * w, -9999, dtype=np.int64)
    out[ok] = (pr - 1) * w + (pc - 1)
    return dist, out


def _nearest_reachable(costmap: Costmap, dist: np.ndarray, col: int, row: int, radius: float) -> tuple[int, int] | None:
    """Nearest cell (col, row) with finite potential within ``radius`` m of cell (col, row)."""
    r = int(np.ceil(radius / costmap.resolution))
    r0, r1 = max(0, row - r), min(costmap.height, row + r + 1)
    c0, c1 = max(0, col - r), min(costmap.width, col + r + 1)
    rows, cols = np.mgrid[r0:r1, c0:c1]
    d2 = (rows - row) ** 2 + (cols - col) ** 2
    reach = np.isfinite(dist.reshape(costmap.height, costmap.width)[r0:r1, c0:c1])
    ok = reach & (d2 * costmap.resolution**2 <= radius**2 + 1e-12)
    if not ok.any():
        return None
    k = np.argmin(np.where(ok, d2, np.iinfo(np.int64).max))
    return int(cols.ravel()[k]), int(rows.ravel()[k])


def _segment_costs(trav: np.ndarray, costmap: Costmap, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Traversal costs of the cells each segment a[k] -> b[k] (world m, on the map) passes through, in order.

    Exact cell traversal: the segment is cut at its grid-line crossings and each
    piece of positive length gives its cell (a segment through a cell corner does
    not visit the two cells that only touch it there). Returns a (K, M) array;
    rows are padded at the end with the last cell's cost.
    """
    k_seg = len(a)
    res = costmap.resolution
    o = np.asarray(costmap.origin)
    pa, pb = (a - o) / res, (b - o) / res  # cell units
    p0 = pa.T.reshape(-1)  # x of all segments, then y
    p1 = pb.T.reshape(-1)
    f0 = np.floor(p0)
    n = np.abs(np.floor(p1) - f0)
    m_max = max(1, int(n.max()))
    m = np.arange(m_max, dtype=float)[None, :]
    d = p1 - p0
    up = d >= 0
    k = (f0 + up)[:, None] + np.where(up, 1.0, -1.0)[:, None] * m  # grid lines crossed, in order
    t = (k - p0[:, None]) / np.where(d != 0, d, 1.0)[:, None]
    t[m >= n[:, None]] = 1.0
    tt = np.empty((k_seg, 2 * m_max + 2))
    tt[:, 0] = 0.0
    tt[:, -1] = 1.0
    tt[:, 1 : m_max + 1] = t[:k_seg]
    tt[:, m_max + 1 : -1] = t[k_seg:]
    tt.sort(axis=1)
    mid = 0.5 * (tt[:, 1:] + tt[:, :-1])
    # Zero-length pieces (corner touches, padding) repeat the previous piece.
    pos = np.where(tt[:, 1:] - tt[:, :-1] > 1e-9, np.arange(mid.shape[1]), 0)
    np.maximum.accumulate(pos, axis=1, out=pos)
    mid = mid[np.arange(k_seg)[:, None], pos]
    h, w = trav.shape
    # Each piece's midpoint (K, 2, M) in cell units, x and y together, clamped to the map.
    cell = (pa[:, :, None] + mid[:, None, :] * (pb - pa)[:, :, None]).clip(0, np.array([[w - 1], [h - 1]])).astype(np.int64)
    return trav.reshape(-1)[cell[:, 1] * w + cell[:, 0]]


def _valley(c: np.ndarray, tol: float) -> np.ndarray:
    """Per row: True when the sequence has no peak (no value above a lower one before it and one after it)."""
    pre = np.minimum.accumulate(c, axis=1)
    suf = np.minimum.accumulate(c[:, ::-1], axis=1)[:, ::-1]
    bound = np.maximum(pre, suf) + tol
    return np.all(c <= bound, axis=1)


def turning_points(points: np.ndarray) -> np.ndarray:
    """Indices of a polyline's ends and of the vertices where its direction changes."""
    pts = np.asarray(points, dtype=float)
    n = len(pts)
    if n <= 2:
        return np.arange(n)
    d = np.diff(pts, axis=0)
    cross = d[:-1, 0] * d[1:, 1] - d[:-1, 1] * d[1:, 0]
    dot = np.einsum("ij,ij->i", d[:-1], d[1:])
    turn = (np.abs(cross) > 1e-9 * (1.0 + np.abs(dot))) | (dot <= 0)
    return np.concatenate([[0], np.nonzero(turn)[0] + 1, [n - 1]])


def smooth_path(
    points: np.ndarray,
    trav: np.ndarray,
    costmap: Costmap,
    max_shortcut: float = 12.0,
    tol: float = 0.0,
    first_reach: float = 2.0,
) -> np.ndarray:
    """String-pull a polyline (K, 2) (see the module docstring); returns the kept vertices.

    Candidate vertices are the polyline's turning points (where an 8-connected
    cell path changes direction) and its ends. From each anchor the candidates
    within ``first_reach`` m of arc are tested in one batch; while the farthest
    of a batch is visible, the next batch (reach doubled, up to
    ``max_shortcut`` m) is tested too. The farthest visible candidate becomes the
    next anchor (the next candidate when none is: the original polyline between
    turning points is straight, so it is kept).
    """
    pts = np.asarray(points, dtype=float)
    if len(pts) <= 2:
        return pts.copy()
    pts = pts[turning_points(pts)]
    n = len(pts)
    arc = arc_lengths(pts)
    keep = [0]
    i = 0
    while i < n - 1:
        nxt = i + 1
        lo_j = i + 2
        reach = min(first_reach, max_shortcut)
        while lo_j <= n - 1:
            hi_j = int(np.searchsorted(arc, arc[i] + reach, side="right")) - 1
            hi_j = min(n - 1, max(hi_j, lo_j))
            cand = np.arange(lo_j, hi_j + 1)
            c = _segment_costs(trav, costmap, np.repeat(pts[i][None], cand.size, axis=0), pts[cand])
            ok = np.nonzero(_valley(c, tol))[0]
            if ok.size:
                nxt = int(cand[ok[-1]])
            if not ok.size or ok[-1] != cand.size - 1 or reach >= max_shortcut:
                break
            lo_j, reach = hi_j + 1, min(2.0 * reach, max_shortcut)
        keep.append(nxt)
        i = nxt
    return pts[keep]


def resample(path: np.ndarray, spacing: float) -> np.ndarray:
    """Resample a polyline at equal arc-length steps of at most ``spacing`` m (keeps both ends)."""
    path = np.asarray(path, dtype=float)
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    keep = np.concatenate([[True], seg > 1e-12])
    path = path[keep]
    if len(path) < 2:
        return path.copy()
    arc = arc_lengths(path)
    n = max(2, int(np.ceil(arc[-1] / spacing - 1e-9)) + 1)
    s = np.linspace(0.0, arc[-1], n)
    return np.column_stack([np.interp(s, arc, path[:, 0]), np.interp(s, arc, path[:, 1])])


def plan_path(
    costmap: Costmap,
    start_xy: np.ndarray | tuple[float, float],
    goal_xy: np.ndarray | tuple[float, float],
    allow_unknown: bool = True,
    start_snap_radius: float = 0.3,
    goal_snap_radius: float = 0.0,
    smooth: bool = True,
    max_shortcut: float = 12.0,
    spacing: float | None = None,
    potential_limit: float | None = None,
) -> PlanResult:
    """Plan from ``start_xy`` to ``goal_xy`` (world m) on ``costmap``.

    Args:
        allow_unknown: unknown (255) cells cost 253 instead of blocking (navfn default).
        start_snap_radius / goal_snap_radius: metres searched for the nearest reachable
            unblocked cell when the start / goal cell is blocked.
        smooth: string-pull the Dijkstra path (any-angle); False keeps the 8-connected cell path.
        max_shortcut: longest straight segment tried by the smoothing, metres.
        spacing: output point spacing, metres (default: the map resolution).
        potential_limit: stop Dijkstra at this potential (cost x m, e.g. 1.2 x the last
            plan's cost when replanning); when the start is not reached within it, the
            search is rerun without a limit. None: full search.

    Raises:
        ValueError: start or goal outside the map.
    """
    start = np.asarray(start_xy, dtype=float).reshape(2)
    goal = np.asarray(goal_xy, dtype=float).reshape(2)
    for name, p in (("start", start), ("goal", goal)):
        if not costmap.contains(p[0], p[1]):
            lo = costmap.origin
            hi = (lo[0] + costmap.width * costmap.resolution, lo[1] + costmap.height * costmap.resolution)
            raise ValueError(
                f"{name} ({p[0]:.3f}, {p[1]:.3f}) lies outside the costmap "
                f"x [{lo[0]:.3f}, {hi[0]:.3f}), y [{lo[1]:.3f}, {hi[1]:.3f})"
            )
    spacing = costmap.resolution if spacing is None else float(spacing)
    empty = np.zeros((0, 2))
    trav = traversal_costs(costmap.costs, allow_unknown)
    w = costmap.width
    gc, gr = (int(v) for v in costmap.world_to_cell(goal[0], goal[1]))
    sc, sr = (int(v) for v in costmap.world_to_cell(start[0], start[1]))
    notes = []
    goal_pt = goal

    if not np.isfinite(trav[gr, gc]):
        snapped = None
        if goal_snap_radius > 0:
            free = np.where(np.isfinite(trav), 0.0, np.inf).ravel()  # reachability not known yet: any unblocked cell
            snapped = _nearest_reachable(costmap, free, gc, gr, goal_snap_radius)
        if snapped is None:
            reason = f"goal cell (col {gc}, row {gr}) is blocked (cost {costmap.costs[gr, gc]})"
            return PlanResult(False, empty, float("inf"), reason)
        gc, gr = snapped
        goal_pt = np.array(costmap.cell_to_world(gc, gr), dtype=float)
        notes.append(f"goal moved to nearest unblocked cell ({np.linalg.norm(goal_pt - goal):.3f} m)")

    def resolve_start(dist: np.ndarray) -> tuple[int, int, bool, str] | str:
        """(col, row, adjusted, note) of the start cell to trace from, or the failure reason."""
        if np.isfinite(trav[sr, sc]):
            if not np.isfinite(dist[sr * w + sc]):
                return "goal unreachable from start (no unblocked connection)"
            return sc, sr, False, ""
        snapped = _nearest_reachable(costmap, dist, sc, sr, start_snap_radius)
        if snapped is None:
            return (
                f"start cell (col {sc}, row {sr}) is blocked (cost {costmap.costs[sr, sc]}) and no reachable "
                f"cell lies within {start_snap_radius} m"
            )
        snap_pt = np.array(costmap.cell_to_world(*snapped), dtype=float)
        note = f"start in a blocked cell: moved to nearest reachable cell ({np.linalg.norm(snap_pt - start):.3f} m)"
        return snapped[0], snapped[1], True, note

    limit = np.inf if potential_limit is None else float(potential_limit)
    dist, pred = potential_from(trav, gr * w + gc, costmap.resolution, limit)
    resolved = resolve_start(dist)
    if isinstance(resolved, str) and np.isfinite(limit):  # the limit was too tight: full run
        dist, pred = potential_from(trav, gr * w + gc, costmap.resolution)
        resolved = resolve_start(dist)
    if isinstance(resolved, str):
        return PlanResult(False, empty, float("inf"), resolved)
    sc, sr, start_adjusted, note = resolved
    if note:
        notes.append(note)
    s_idx = sr * w + sc

    # Walk the predecessor tree from the start to the goal.
    cells = [s_idx]
    g_idx = gr * w + gc
    v = s_idx
    while v != g_idx:
        v = int(pred[v])
        cells.append(v)
    cells_arr = np.asarray(cells)
    cx, cy = costmap.cell_to_world(cells_arr % w, cells_arr // w)
    raw = np.column_stack([cx, cy])

    # Polyline: start point, (snap cell), interior cell centres, goal point.
    inner = raw[1:-1] if len(raw) > 2 else np.zeros((0, 2))
    head = [start, raw[0]] if start_adjusted else [start]
    body = np.vstack([inner, goal_pt[None]])
    if smooth:
        first = raw[0] if start_adjusted else start
        body = smooth_path(np.vstack([first[None], body]), trav, costmap, max_shortcut=max_shortcut)[1:]
    poly = np.vstack([np.asarray(head), body])
    path = resample(poly, spacing)
    path.setflags(write=False)  # read by every control step until the next plan (path_arc keeps its lengths)
    return PlanResult(True, path, float(dist[s_idx]), "; ".join(notes), start_adjusted, raw)


def _timing_check(repeats: int = 30) -> None:
    """Print plan_path timings on a 180 x 240 cell map of cone-like obstacles (``python -m ...planner``)."""
    import time

    from awesomedog_gym.experts.costmap import build_costmap
    from awesomedog_gym.experts.occupancy_grid import OccupancyGrid

    grid = OccupancyGrid.from_bounds(-1.5, -1.5, 7.5, 10.5, 0.05, fill=0)  # 180 cols x 240 rows
    rng = np.random.default_rng(0)
    for x, y in rng.uniform((-1.0, -1.0), (7.0, 10.0), size=(110, 2)):
        c, r = grid.world_to_cell(x, y)
        grid.grid[max(r - 1, 0) : r + 2, max(c - 1, 0) : c + 2] = 100
    costmap = build_costmap(grid)
    start, goal = (-1.2, -1.2), (7.2, 10.2)
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = plan_path(costmap, start, goal)
        ts.append(time.perf_counter() - t0)
    ms = 1e3 * np.asarray(ts)
    print(
        f"plan_path on {grid.width}x{grid.height} cells: found={result.found} length={result.length:.2f} m, "
        f"min {ms.min():.1f} ms, median {np.median(ms):.1f} ms, max {ms.max():.1f} ms"
    )


if __name__ == "__main__":
    _timing_check()
