"""Voxel maps (experts/voxel_map.py): update semantics, projection, and numpy vs OctoMap."""

from __future__ import annotations

import sys

import numpy as np
import pytest

from awesomedog_gym.experts.occupancy_grid import FREE, OCCUPIED, UNKNOWN
from awesomedog_gym.experts.voxel_map import (
    OCTOMAP_INSTALL_HINT,
    NumpyVoxelMap,
    SensorModel,
    make_voxel_map,
)

BOUNDS = (-1.5, -1.5, 7.5, 10.5)  # x_min, y_min, x_max, y_max of the course
RES = 0.05

try:
    import octomap  # noqa: F401

    HAVE_OCTOMAP = True
except ImportError:  # pragma: no cover - the dev environment has it
    HAVE_OCTOMAP = False

BACKENDS = ["numpy", pytest.param("octomap", marks=pytest.mark.skipif(not HAVE_OCTOMAP, reason="octomap-python not installed"))]


def centre(key) -> np.ndarray:
    return (np.asarray(key, dtype=float) + 0.5) * RES


def state(vm, key) -> int:
    return int(vm.occupancy_at(centre(key)[None])[0])


def f32_sum(*steps, start=0.0) -> np.float32:
    """OctoMap's float32 log-odds accumulation with clamping."""
    s = SensorModel()
    v = np.float32(start)
    for step in steps:
        v = np.float32(min(max(v + step, s.log_clamp_min), s.log_clamp_max))
    return v


# ------------------------------------------------------------------------ sensor model
def test_sensor_model_log_odds_are_octomaps():
    s = SensorModel()
    assert float(s.log_hit) == pytest.approx(0.847, abs=1e-3)
    assert float(s.log_miss) == pytest.approx(-0.405, abs=1e-3)
    assert float(s.log_clamp_min) == pytest.approx(-1.992, abs=1e-3)
    assert float(s.log_clamp_max) == pytest.approx(3.476, abs=1e-3)
    assert float(s.log_threshold) == 0.0
    if HAVE_OCTOMAP:
        vm = make_voxel_map("octomap", BOUNDS)
        t = vm.tree
        assert np.float32(t.getProbHitLog()) == s.log_hit
        assert np.float32(t.getProbMissLog()) == s.log_miss
        assert np.float32(t.getClampingThresMinLog()) == s.log_clamp_min
        assert np.float32(t.getClampingThresMaxLog()) == s.log_clamp_max
    with pytest.raises(ValueError):
        SensorModel(prob_hit=0.4)


# ------------------------------------------------------------------------ one scan
@pytest.mark.parametrize("backend", BACKENDS)
def test_single_ray_clears_its_path_and_hits_its_end(backend):
    vm = make_voxel_map(backend, BOUNDS)
    origin = centre((0, 0, 6))
    end = centre((20, 0, 6))  # 1 m along +x
    vm.insert(end[None], origin)
    assert state(vm, (20, 0, 6)) == OCCUPIED
    for i in range(0, 20):  # origin voxel included, end voxel excluded
        assert state(vm, (i, 0, 6)) == FREE
    assert state(vm, (21, 0, 6)) == UNKNOWN
    assert state(vm, (10, 1, 6)) == UNKNOWN
    grid = vm.project(0.15, 5.0)
    assert grid.value_at(end[0], end[1]) == OCCUPIED
    assert grid.value_at(0.5 * 1.0, end[1]) == FREE
    assert grid.value_at(0.5, 0.5) == UNKNOWN


@pytest.mark.parametrize("backend", BACKENDS)
def test_hit_wins_over_miss_within_a_scan_and_once_per_scan(backend):
    vm = make_voxel_map(backend, BOUNDS)
    origin = centre((0, 0, 6))
    near, far = centre((10, 0, 6)), centre((20, 0, 6))
    # Three rays cross voxel 5, one ends in 10, another passes 10 on the way to 20.
    vm.insert(np.array([near, far, far + [0.0, 0.01, 0.0]]), origin)
    assert state(vm, (10, 0, 6)) == OCCUPIED
    if isinstance(vm, NumpyVoxelMap):
        lg = vm.logodds_grid
        kx, ky, kz = np.array([5, 10, 20]) - vm.volume.key_min[0], -vm.volume.key_min[1], 6 - vm.volume.key_min[2]
        assert lg[kz, ky, kx[0]] == f32_sum(SensorModel().log_miss)  # one miss, not three
        assert lg[kz, ky, kx[1]] == f32_sum(SensorModel().log_hit)
        assert lg[kz, ky, kx[2]] == f32_sum(SensorModel().log_hit)


@pytest.mark.parametrize("backend", BACKENDS)
def test_one_hit_occupies_three_misses_free(backend):
    vm = make_voxel_map(backend, BOUNDS)
    origin = centre((0, 0, 6))
    target = (10, 0, 6)
    vm.insert(centre(target)[None], origin)
    for _ in range(3):
        assert state(vm, target) == OCCUPIED
        vm.insert(centre((20, 0, 6))[None], origin)  # passes through the target voxel
    assert state(vm, target) == FREE  # 0.847 - 3 * 0.405 < 0
    s = SensorModel()
    if isinstance(vm, NumpyVoxelMap):
        lg = vm.logodds_grid
        km = vm.volume.key_min
        assert lg[6 - km[2], -km[1], 10 - km[0]] == f32_sum(s.log_hit, s.log_miss, s.log_miss, s.log_miss)
        for _ in range(10):
            vm.insert(centre((20, 0, 6))[None], origin)
        assert lg[6 - km[2], -km[1], 10 - km[0]] == s.log_clamp_min  # clamped
    else:
        node = vm.tree.search(centre(target))
        assert np.float32(node.getLogOdds()) == f32_sum(s.log_hit, s.log_miss, s.log_miss, s.log_miss)


@pytest.mark.parametrize("backend", BACKENDS)
def test_beyond_max_range_clears_to_max_range_and_marks_nothing(backend):
    vm = make_voxel_map(backend, BOUNDS, max_range=1.0)
    origin = centre((0, 0, 6))
    vm.insert(centre((40, 0, 6))[None], origin)  # 2 m away
    assert state(vm, (40, 0, 6)) == UNKNOWN
    for i in range(0, 19):
        assert state(vm, (i, 0, 6)) == FREE
    assert state(vm, (20, 0, 6)) == UNKNOWN  # the truncated end voxel is excluded, beyond untouched
    assert state(vm, (25, 0, 6)) == UNKNOWN


@pytest.mark.parametrize("backend", BACKENDS)
def test_free_only_mask_equals_free_only_points(backend):
    pts, origin, ground = _random_scans(7, 1)[0]
    kw = {"dedupe_rays": False} if backend == "numpy" else {}  # order-independent rays
    a, b = make_voxel_map(backend, BOUNDS, **kw), make_voxel_map(backend, BOUNDS, **kw)
    a.insert(pts, origin, ground)
    b.insert(
        np.concatenate([ground[:50], pts, ground[50:]]),
        origin,
        free_only_mask=np.r_[np.ones(50, bool), np.zeros(len(pts), bool), np.ones(len(ground) - 50, bool)],
    )
    for lo, hi in [(0.15, 5.0), (0.0, 5.0)]:
        np.testing.assert_array_equal(a.project(lo, hi).data, b.project(lo, hi).data)


@pytest.mark.parametrize("backend", BACKENDS)
def test_clear_only_points_clear_their_ray_but_not_their_voxel(backend):
    vm = make_voxel_map(backend, BOUNDS)
    origin = centre((0, 0, 6))
    ground = centre((30, 0, 0))
    vm.insert(np.empty((0, 3)), origin, free_only_points=ground[None])
    assert state(vm, (30, 0, 0)) == UNKNOWN  # not occupied, not touched by its own ray
    along = origin + np.linspace(0.0, 0.95, 40)[:, None] * (ground - origin)
    assert np.all(vm.occupancy_at(along) == FREE)
    # A second clear-only point beyond it crosses the first one's voxel: now it is free.
    vm.insert(np.empty((0, 3)), origin, free_only_points=(origin + 1.5 * (ground - origin))[None])
    assert state(vm, (30, 0, 0)) == FREE


def _logodds_at(vm, key) -> np.float32 | None:
    if isinstance(vm, NumpyVoxelMap):
        km = vm.volume.key_min
        v = vm.logodds_grid[key[2] - km[2], key[1] - km[1], key[0] - km[0]]
        return None if np.isnan(v) else np.float32(v)
    node = vm.tree.search(centre(key))
    try:
        return np.float32(node.getLogOdds())
    except Exception:
        return None


@pytest.mark.parametrize("backend", BACKENDS)
def test_clear_only_ray_through_clamped_pruned_voxels(backend):
    """Clear-only rays miss voxels at the upper clamp, also inside a pruned OctoMap leaf."""
    s = SensorModel()
    vm = make_voxel_map(backend, BOUNDS)
    origin = centre((0, 0, 6))
    block = [(x, y, z) for x in (10, 11) for y in (0, 1) for z in (6, 7)]  # aligned 2x2x2: prunes
    for _ in range(6):
        vm.insert(np.array([centre(k) for k in block]), origin)
    assert all(_logodds_at(vm, k) == s.log_clamp_max for k in block)
    if backend == "octomap":
        assert any(it.getSize() == pytest.approx(2 * RES) for it in vm.tree.begin_leafs())
    # A clear-only point in (11, 0, 6): its ray enters the block at (10, 0, 6), the only block
    # voxel it crosses (OctoMap: the hit there is skipped at the clamp, the leaf stays pruned).
    vm.insert(np.empty((0, 3)), origin, free_only_points=centre((11, 0, 6))[None])
    for k in block:
        expected = f32_sum(s.log_miss, start=s.log_clamp_max) if k == (10, 0, 6) else s.log_clamp_max
        assert _logodds_at(vm, k) == expected, k
    vm.insert(np.empty((0, 3)), origin, free_only_points=centre((14, 0, 6))[None])
    assert _logodds_at(vm, (14, 0, 6)) is None  # its own voxel: untouched
    assert _logodds_at(vm, (13, 0, 6)) == s.log_miss


@pytest.mark.parametrize("backend", BACKENDS)
def test_points_outside_the_map_are_not_marked_but_clear_inside(backend):
    vm = make_voxel_map(backend, BOUNDS, z_range=(-0.1, 1.0))
    origin = np.array([7.0, 1.0, 0.3])
    outside = np.array([[8.0, 1.0, 0.3], [7.0, 1.0, 1.6], [7.0, 11.0, 0.3]])
    vm.insert(outside, origin)
    assert np.all(vm.occupancy_at(outside) == UNKNOWN)
    # The in-map part of the rays is free (up to the last voxel inside the map).
    assert np.all(vm.occupancy_at(np.array([[7.1, 1.0, 0.3], [7.45, 1.0, 0.3], [7.0, 1.0, 0.95], [7.0, 10.45, 0.3]])) == FREE)
    grid = vm.project(0.15, 5.0)
    assert (grid.width, grid.height, grid.origin) == (180, 240, (-1.5, -1.5))
    assert grid.value_at(7.475, 1.0) == FREE


def test_sensor_outside_the_map_still_clears_the_inside():
    vm = make_voxel_map("numpy", BOUNDS)
    origin = np.array([8.0, 1.0, 0.3])  # east of the map
    vm.insert(np.array([[6.0, 1.0, 0.3]]), origin)
    assert vm.occupancy_at(np.array([[6.0, 1.0, 0.3]]))[0] == OCCUPIED
    assert np.all(vm.occupancy_at(np.array([[6.5, 1.0, 0.3], [7.45, 1.0, 0.3]])) == FREE)


@pytest.mark.parametrize("backend", BACKENDS)
def test_bad_input_raises(backend):
    vm = make_voxel_map(backend, BOUNDS)
    with pytest.raises(ValueError, match="non-finite"):
        vm.insert(np.array([[1.0, np.nan, 0.2]]), np.zeros(3))
    with pytest.raises(ValueError, match="sensor_origin must be finite"):
        vm.insert(np.ones((2, 3)), np.array([0.0, np.inf, 0.3]))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        vm.insert(np.ones((2, 2)), np.zeros(3))
    with pytest.raises(ValueError, match="free_only_points"):
        vm.insert(np.ones((2, 3)), np.zeros(3), free_only_points=np.ones(3))
    with pytest.raises(ValueError, match="free_only_mask must have shape"):
        vm.insert(np.ones((2, 3)), np.zeros(3), free_only_mask=np.ones(3, dtype=bool))
    with pytest.raises(ValueError, match="not both"):
        vm.insert(np.ones((2, 3)), np.zeros(3), np.ones((1, 3)), free_only_mask=np.ones(2, dtype=bool))
    with pytest.raises(ValueError, match="min_z < max_z"):
        vm.project(1.0, 0.5)
    with pytest.raises(ValueError, match="unknown voxel-map backend"):
        make_voxel_map("voxblox", BOUNDS)


@pytest.mark.parametrize("backend", BACKENDS)
def test_reset_forgets_everything(backend):
    vm = make_voxel_map(backend, BOUNDS)
    vm.insert(np.array([[1.0, 1.0, 0.2]]), np.array([0.0, 0.0, 0.3]))
    assert np.any(vm.project(0.0, 5.0).data != UNKNOWN)
    vm.reset()
    assert np.all(vm.project(0.0, 5.0).data == UNKNOWN)


# ------------------------------------------------------------------------ projection
def test_projection_band_overlap_is_octomap_servers():
    vm = make_voxel_map("numpy", BOUNDS)
    origin = centre((0, 0, 6))
    vm.insert(np.array([centre((10, 0, 2)), centre((10, 4, 3)), centre((10, 8, -1)), centre((10, 12, 0))]), origin)
    m1 = vm.project(0.15, 5.0)
    m2 = vm.project(0.0, 5.0)
    x = centre((10, 0, 0))[0]
    # z key 2 is [0.10, 0.15): touches 0.15 but does not overlap the band; key 3 does.
    assert m1.value_at(x, centre((0, 0, 0))[1]) != OCCUPIED
    assert m1.value_at(x, centre((0, 4, 0))[1]) == OCCUPIED
    # key -1 is [-0.05, 0): not in [0, 5]; key 0 is.
    assert m2.value_at(x, centre((0, 8, 0))[1]) != OCCUPIED
    assert m2.value_at(x, centre((0, 12, 0))[1]) == OCCUPIED
    assert m2.value_at(x, centre((0, 0, 0))[1]) == OCCUPIED


@pytest.mark.skipif(not HAVE_OCTOMAP, reason="octomap-python not installed")
def test_octomap_projection_covers_pruned_leaves():
    vm = make_voxel_map("octomap", BOUNDS)
    # An 8x8x8 block aligned to the octree (keys 32768 + 8..15 on each axis) made free: it prunes to one leaf.
    keys = np.stack(np.meshgrid(*[np.arange(8, 16)] * 3, indexing="ij"), axis=-1).reshape(-1, 3)
    for k in keys:
        vm.tree.updateNode(centre(k), False)
    vm.tree.updateNode(centre((30, 30, 4)), True)  # and one occupied voxel
    sizes = [it.getSize() for it in vm.tree.begin_leafs()]
    assert max(sizes) == pytest.approx(8 * RES)
    grid = vm.project(0.0, 5.0)
    for kx in range(8, 16):
        for ky in range(8, 16):
            assert grid.value_at(*centre((kx, ky, 0))[:2]) == FREE
    assert np.sum(grid.data == FREE) == 64
    assert np.sum(grid.data == OCCUPIED) == 1
    assert grid.value_at(*centre((30, 30, 0))[:2]) == OCCUPIED
    # Band above the block: nothing.
    assert np.all(vm.project(0.8, 5.0).data == UNKNOWN)


def test_missing_octomap_gives_install_command(monkeypatch):
    monkeypatch.setitem(sys.modules, "octomap", None)  # makes `import octomap` fail
    with pytest.raises(ImportError, match="awesomedog-gym\\[octomap\\]") as info:
        make_voxel_map("octomap", BOUNDS)
    assert OCTOMAP_INSTALL_HINT in str(info.value)
    assert "pip install" in str(info.value)


# ------------------------------------------------------------------ numpy vs OctoMap
def _random_scans(seed: int, n_scans: int = 3):
    rng = np.random.default_rng(seed)
    scans = []
    for _ in range(n_scans):
        origin = np.array([1.0, 1.0, 0.3]) + rng.normal(0.0, 0.3, 3) * [1.0, 1.0, 0.1]
        pts = origin + rng.normal(0.0, 1.0, (300, 3)) * [2.0, 2.0, 0.1]
        pts[:, 2] = np.abs(pts[:, 2])
        pts[:10] = origin + rng.normal(0.0, 1.0, (10, 3)) * [12.0, 12.0, 0.05]  # some beyond max range / the map
        ground = origin + rng.normal(0.0, 1.0, (200, 3)) * [2.0, 2.0, 0.0]
        ground[:, 2] = rng.uniform(-0.004, 0.004, len(ground))
        scans.append((pts, origin, ground))
    return scans


def _voxels_numpy(vm: NumpyVoxelMap) -> dict:
    sg, lg = vm.state_grid, vm.logodds_grid
    kz, ky, kx = np.nonzero(sg >= 0)
    km = vm.volume.key_min
    return {(int(a + km[0]), int(b + km[1]), int(c + km[2])): float(lg[c, b, a]) for a, b, c in zip(kx, ky, kz)}


def _voxels_octomap(vm, km, shape) -> dict:
    out = {}
    for it in vm.tree.begin_leafs():
        n = int(round(it.getSize() / RES))
        k0 = np.rint((np.array([it.getX(), it.getY(), it.getZ()]) - it.getSize() / 2) / RES).astype(int)
        for i in range(n):
            for j in range(n):
                for k in range(n):
                    key = (k0[0] + i, k0[1] + j, k0[2] + k)
                    if all(km[a] <= key[a] < km[a] + shape[a] for a in range(3)):
                        out[key] = it.getValue()
    return out


@pytest.mark.skipif(not HAVE_OCTOMAP, reason="octomap-python not installed")
@pytest.mark.parametrize("seed", [0, 1])
def test_numpy_equals_octomap_voxel_for_voxel(seed):
    """One ray per point (dedupe off): the same voxels with the same float32 log-odds."""
    nm = make_voxel_map("numpy", BOUNDS, max_range=8.0, dedupe_rays=False)
    om = make_voxel_map("octomap", BOUNDS, max_range=8.0)
    for pts, origin, ground in _random_scans(seed):
        nm.insert(pts, origin, ground)
        om.insert(pts, origin, ground)
    a = _voxels_numpy(nm)
    b = _voxels_octomap(om, nm.volume.key_min, nm.volume.shape_xyz)
    assert len(a) > 10000
    keys = set(a) | set(b)
    differ = [k for k in keys if k not in a or k not in b or np.float32(a[k]) != np.float32(b[k])]
    # Exact but for rays passing within float32 rounding of a voxel edge or corner.
    assert len(differ) <= 2e-4 * len(keys), differ[:10]
    for lo, hi in [(0.15, 5.0), (0.0, 5.0)]:
        g1, g2 = nm.project(lo, hi).data, om.project(lo, hi).data
        assert np.sum(g1 != g2) <= 2e-4 * np.sum((g1 != UNKNOWN) | (g2 != UNKNOWN))


@pytest.mark.parametrize("backend", BACKENDS)
def test_occupied_voxels_are_the_occupied_ones(backend):
    """occupied_voxels (what a Rerun recording draws) lists exactly the voxels occupancy_at calls occupied."""
    vm = make_voxel_map(backend, BOUNDS, max_range=8.0)
    for pts, origin, ground in _random_scans(0):
        vm.insert(pts, origin, ground)
    centres, sizes = vm.occupied_voxels()
    assert len(centres) > 100 and centres.shape == (len(sizes), 3)
    assert np.all(vm.occupancy_at(centres) == OCCUPIED)
    if backend == "numpy":
        assert np.all(sizes == RES)
        lo, hi = vm.volume.lower, vm.volume.upper
        assert np.all((centres > lo) & (centres < hi))
        assert len(centres) == int(np.count_nonzero(vm.state_grid == 1))
    # The occupied columns are map 2's occupied cells (band z 0..5 m covers the volume above the floor).
    grid = vm.project(vm.volume.lower[2], 5.0)
    col, row = grid.world_to_cell(centres[:, 0], centres[:, 1])
    assert np.all(grid.grid[row, col] == OCCUPIED)


@pytest.mark.parametrize("dedupe", [True, False])
def test_chunked_ray_casting_is_the_one_chunk_cast(monkeypatch, dedupe):
    """The DDA runs in cache-sized chunks of crossings: any chunk size gives the same map, bit for bit."""
    from awesomedog_gym.experts import voxel_map

    maps = []
    for chunk in (10**9, 97):
        monkeypatch.setattr(voxel_map, "_CAST_CHUNK", chunk)
        vm = make_voxel_map("numpy", BOUNDS, max_range=8.0, dedupe_rays=dedupe)
        for pts, origin, ground in _random_scans(3):
            vm.insert(pts, origin, ground)
        maps.append(vm.logodds.copy())
    assert np.count_nonzero(~np.isnan(maps[0])) > 10000
    np.testing.assert_array_equal(maps[0], maps[1])
