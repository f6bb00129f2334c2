"""Step / slope detection: the original's map-2 rule and the height-profile classifier."""

import numpy as np
import pytest

from awesomedog_gym.experts.detection import (
    ObstacleKind,
    classify_obstacle,
    height_profile,
    original_obstacle_ahead,
)
from awesomedog_gym.experts.occupancy_grid import OccupancyGrid

RES = 0.05


def map_with_occupied_path_points(k_occupied):
    """A free map and a 10-point path along +x whose first k points lie on occupied cells."""
    g = OccupancyGrid(RES, 40, 10, (0.0, 0.0))
    g.data[:] = 0
    path = np.column_stack([0.025 + RES * np.arange(20), np.full(20, 0.225)])
    cols, rows = g.world_to_cell(path[:k_occupied, 0], path[:k_occupied, 1])
    g.grid[rows, cols] = 100
    return g, path


@pytest.mark.parametrize("k,expected", [(0, False), (5, False), (6, True), (10, True)])
def test_original_rule_threshold(k, expected):
    g, path = map_with_occupied_path_points(k)
    assert original_obstacle_ahead(g, path) is expected


def test_original_rule_reads_only_first_ten_points():
    g, path = map_with_occupied_path_points(0)
    cols, rows = g.world_to_cell(path[10:20, 0], path[10:20, 1])
    g.grid[rows, cols] = 100  # occupied, but beyond the first 10 points
    assert not original_obstacle_ahead(g, path)
    assert original_obstacle_ahead(g, path, n_points=20)


def test_original_rule_uses_original_index_arithmetic_with_offset_origin():
    g = OccupancyGrid(RES, 30, 20, (-1.0, 2.0))
    g.data[:] = 0
    path = np.column_stack([-0.875 + RES * np.arange(10), np.full(10, 2.51)])  # cell centres, not edges
    idx = int((2.51 - 2.0) // RES) * 30 + ((path[:, 0] + 1.0) // RES).astype(int)  # row * width + col
    g.data[idx[:6]] = 100
    assert original_obstacle_ahead(g, path)
    g.data[idx[5]] = 0
    assert not original_obstacle_ahead(g, path)
    assert not original_obstacle_ahead(g, None)


S = (np.arange(30) + 0.5) * 0.05  # 1.5 m profile, 5 cm bins


def slope_profile(deg, start=0.4, top=0.086):
    return np.clip((S - start) * np.tan(np.radians(deg)), 0.0, top)


@pytest.mark.parametrize(
    "name,z,kind",
    [
        ("flat", 0.003 * np.sin(S * 40.0), ObstacleKind.NONE),
        ("step", np.where(S > 0.6, 0.054, 0.0), ObstacleKind.STEP),
        ("step_noisy", np.where(S > 0.6, 0.054, 0.0) + 0.004 * np.cos(S * 31.0), ObstacleKind.STEP),
        ("stair", np.where(S > 0.5, 0.054, 0.0) + np.where(S > 0.7, 0.04, 0.0), ObstacleKind.STAIR),
        ("slope10", slope_profile(10.0), ObstacleKind.SLOPE),
        ("slope6", slope_profile(6.0), ObstacleKind.SLOPE),
        ("slope15", slope_profile(15.0, top=0.2), ObstacleKind.SLOPE),
        ("gentle2", slope_profile(2.0), ObstacleKind.NONE),
        ("cone_spike", np.where((S > 0.6) & (S < 0.75), 0.18, 0.0), ObstacleKind.NONE),
        ("step_down", np.where(S > 0.6, 0.0, 0.054), ObstacleKind.NONE),
        ("wall", np.where(S > 0.6, 0.5, 0.0), ObstacleKind.NONE),
    ],
)
def test_classify_synthetic_profiles(name, z, kind):
    assert classify_obstacle(S, z) is kind, name


def test_classify_ignores_empty_bins():
    z = np.where(S > 0.6, 0.054, 0.0)
    z[12:14] = np.nan  # occluded bins at the edge
    assert classify_obstacle(S, z) is ObstacleKind.STEP
    assert classify_obstacle(S, np.full_like(S, np.nan)) is ObstacleKind.NONE


def test_height_profile_bins_points_near_path():
    rng = np.random.default_rng(0)
    xy = np.column_stack([rng.uniform(-0.5, 2.0, 20000), rng.uniform(-1.0, 1.0, 20000)])
    z = np.where(xy[:, 0] > 0.6, 0.054, 0.0)
    z[np.abs(xy[:, 1]) > 0.3] = 0.5  # tall things off the corridor must not count
    pts = np.column_stack([xy, z])
    path = np.column_stack([np.linspace(0.0, 2.0, 41), np.zeros(41)])
    s, zmax = height_profile(pts, path, corridor_halfwidth=0.15, ds=0.05, length=1.5)
    assert s.shape == (30,) and np.allclose(s, S)
    assert np.allclose(zmax[s < 0.6], 0.0)
    assert np.allclose(zmax[s > 0.6], 0.054)
    assert classify_obstacle(s, zmax) is ObstacleKind.STEP


def test_height_profile_follows_a_bent_path_and_ignores_points_behind():
    # path: 0.5 m along +x, then along +y; a box only beside the second leg's start
    path = np.array([[0.0, 0.0], [0.5, 0.0], [0.5, 1.0]])
    pts = np.array(
        [
            [0.5, 0.3, 0.07],  # on the second leg, s = 0.8
            [-0.3, 0.0, 0.9],  # behind the start: ignored
            [0.2, 0.0, 0.01],  # first leg, s = 0.2
            [0.9, 0.3, 0.9],  # 0.4 m off the path: ignored
        ]
    )
    s, z = height_profile(pts, path, corridor_halfwidth=0.15, ds=0.1, length=1.5)
    assert z[int(0.8 / 0.1)] == pytest.approx(0.07)
    assert z[2] == pytest.approx(0.01)
    assert np.isnan(z[0]) and np.nansum(z) == pytest.approx(0.08)


def _height_profile_by_point(pts, path, halfwidth, ds, length):
    """The profile's definition, point by point, on the path cut one segment past ``length`` m of
    arc: the nearest segment (the first of equals), its arc, the lateral distance; points before the
    start, past the cut path's end or off the corridor are dropped."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    path = path[: np.searchsorted(arc, length) + 2]
    nb = int(np.ceil(length / ds - 1e-9))
    z = np.full(nb, -np.inf)
    for p in pts:
        best = None
        for i in range(len(path) - 1):
            a, ab = path[i], path[i + 1] - path[i]
            t_raw = float((p[:2] - a) @ ab / (ab @ ab))
            t = min(max(t_raw, 0.0), 1.0)
            d = float(np.linalg.norm(p[:2] - a - t * ab))
            if best is None or d < best[0]:
                best = (d, i, t, t_raw)
        d, i, t, t_raw = best
        s = arc[i] + t * seg[i]
        if d > halfwidth or (i == 0 and t_raw < 0) or (i == len(path) - 2 and t_raw > 1) or s >= nb * ds:
            continue
        k = min(int(s / ds), nb - 1)
        z[k] = max(z[k], p[2])
    return np.where(np.isfinite(z), z, np.nan)


def test_height_profile_is_its_point_by_point_definition_on_random_clouds():
    rng = np.random.default_rng(3)
    for _ in range(40):
        path = np.cumsum(rng.normal(0.0, 0.08, (int(rng.integers(2, 25)), 2)), axis=0)
        pts = np.column_stack([rng.uniform(-0.5, 1.5, (300, 2)), rng.uniform(0.0, 0.3, 300)])
        _, z = height_profile(pts, path, corridor_halfwidth=0.15, ds=0.05, length=1.5)
        np.testing.assert_allclose(z, _height_profile_by_point(pts, path, 0.15, 0.05, 1.5), rtol=0, atol=1e-12)


def test_the_old_name_of_the_original_rule_still_works_with_a_warning():
    from awesomedog_gym.experts.detection import seed_obstacle_ahead

    g, path = map_with_occupied_path_points(6)
    with pytest.warns(DeprecationWarning, match="seed_obstacle_ahead is deprecated.*original_obstacle_ahead"):
        assert seed_obstacle_ahead(g, path) is True
    g, path = map_with_occupied_path_points(5)
    with pytest.warns(DeprecationWarning):
        assert seed_obstacle_ahead(g, path) is False
