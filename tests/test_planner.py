"""Planner on hand-built costmaps: avoidance, band avoidance, reachability, any-angle paths."""

import numpy as np
import pytest

from awesomedog_gym.experts.costmap import build_costmap
from awesomedog_gym.experts.occupancy_grid import OccupancyGrid
from awesomedog_gym.experts.planner import plan_path, traversal_costs

RES = 0.05


def open_grid(w=100, h=60, fill=0):
    g = OccupancyGrid(RES, w, h, (0.0, 0.0))
    g.data[:] = fill
    return g


def dense_costs(cm, path, step=0.005):
    """Costmap values along the path polyline, sampled every 5 mm."""
    seg = np.diff(path, axis=0)
    pts = [path[:1]]
    for a, s in zip(path[:-1], seg):
        n = max(1, int(np.ceil(np.linalg.norm(s) / step)))
        pts.append(a + np.linspace(0, 1, n + 1)[1:, None] * s)
    pts = np.vstack(pts)
    return cm.cost_at(pts[:, 0], pts[:, 1])


def test_navfn_cost_conversion():
    c = np.array([[0, 1, 100, 252, 253, 254, 255]], dtype=np.uint8)
    t = traversal_costs(c, allow_unknown=True)
    assert t[0, :4].tolist() == [50, 50, 130, 251]
    assert np.isinf(t[0, 4]) and np.isinf(t[0, 5]) and t[0, 6] == 253
    assert np.isinf(traversal_costs(c, allow_unknown=False)[0, 6])


def test_open_diagonal_path_is_straight():
    cm = build_costmap(open_grid(120, 80))
    start, goal = np.array([0.12, 0.31]), np.array([5.83, 3.77])
    r = plan_path(cm, start, goal)
    assert r.found
    assert np.allclose(r.path[0], start) and np.allclose(r.path[-1], goal)
    euclid = np.linalg.norm(goal - start)
    assert r.length <= 1.02 * euclid
    steps = np.linalg.norm(np.diff(r.path, axis=0), axis=1)
    assert steps.max() <= RES + 1e-9
    # an unsmoothed 8-connected path is measurably longer
    raw = plan_path(cm, start, goal, smooth=False)
    assert raw.length > 1.05 * euclid


def test_path_avoids_lethal_and_goes_around_wall():
    g = open_grid(100, 60)
    g.grid[0:45, 50] = 100  # wall from the bottom, open above row 45
    cm = build_costmap(g)
    r = plan_path(cm, (0.5, 0.5), (4.5, 0.5))
    assert r.found
    c = dense_costs(cm, r.path)
    assert np.all(c < 253)
    assert r.path[:, 1].max() > 45 * RES  # went around the wall's end


def test_path_stays_out_of_band_through_wide_gap():
    g = open_grid(100, 100)
    g.grid[:, 50] = 100
    g.grid[10:14, 50] = 0  # narrow gap (0.2 m): band only
    g.grid[60:90, 50] = 0  # wide gap (1.5 m): a free strip in the middle
    cm = build_costmap(g)
    start, goal = (0.5, 1.0), (4.5, 1.0)  # the narrow gap is the nearer one
    r = plan_path(cm, start, goal)
    assert r.found
    c = dense_costs(cm, r.path)
    assert np.all(c == 0), np.unique(c)  # never enters the 252 band
    assert r.path[:, 1].max() > 3.0  # used the wide gap


def test_path_crosses_band_only_where_it_must():
    g = open_grid(100, 60)
    g.grid[:, 50] = 100
    g.grid[28:33, 50] = 0  # the only gap: 0.25 m, all band (centre 0.15 m from the wall)
    cm = build_costmap(g)
    r = plan_path(cm, (0.5, 1.5), (4.5, 1.5))
    assert r.found
    c = dense_costs(cm, r.path)
    assert np.all(c < 253)
    in_band = np.nonzero(c == 252)[0]
    assert in_band.size > 0
    # the band stretch is one contiguous crossing of the wall's band (0.70 m + gap), not more
    xs = np.vstack([r.path])
    assert (in_band.max() - in_band.min() + 1) * 0.005 < 1.0
    assert np.all(np.abs(xs[:, 1] - 1.5) < 0.6)


def test_no_path_reported():
    g = open_grid(100, 60)
    g.grid[:, 50] = 100
    cm = build_costmap(g)
    r = plan_path(cm, (0.5, 1.5), (4.5, 1.5))
    assert not r.found
    assert "unreachable" in r.reason
    assert r.path.shape == (0, 2)


def test_unknown_space_allowed_or_blocking():
    g = open_grid(100, 60)
    g.grid[:, 40:60] = -1  # an unknown band across the map
    cm = build_costmap(g)
    assert plan_path(cm, (0.5, 1.5), (4.5, 1.5), allow_unknown=True).found
    r = plan_path(cm, (0.5, 1.5), (4.5, 1.5), allow_unknown=False)
    assert not r.found


def test_start_in_blocked_cell_moves_to_nearest_free():
    g = open_grid(100, 60)
    g.grid[30, 20] = 100
    cm = build_costmap(g)
    start = cm.cell_to_world(21, 30)  # 0.05 m from the cone: inscribed (253)
    assert cm.cost_at(*start) == 253
    r = plan_path(cm, start, (4.5, 1.5))
    assert r.found and r.start_adjusted
    assert "start" in r.reason
    assert np.allclose(r.path[0], start)
    c = dense_costs(cm, r.path)
    first_ok = np.argmax(c < 253)
    assert np.all(c[first_ok:] < 253)  # after leaving the blocked start area it never enters it again
    # deep inside an obstacle with nothing reachable nearby: refused
    g2 = open_grid(100, 60)
    g2.grid[10:50, 10:50] = 100
    r2 = plan_path(build_costmap(g2), (1.5, 1.5), (4.5, 1.5))
    assert not r2.found and "blocked" in r2.reason


def test_goal_in_blocked_cell_fails_and_goal_outside_raises():
    g = open_grid(100, 60)
    g.grid[30, 80] = 100
    cm = build_costmap(g)
    r = plan_path(cm, (0.5, 1.5), cm.cell_to_world(80, 30))
    assert not r.found and "goal" in r.reason
    r2 = plan_path(cm, (0.5, 1.5), cm.cell_to_world(80, 30), goal_snap_radius=0.3)
    assert r2.found
    with pytest.raises(ValueError, match="goal"):
        plan_path(cm, (0.5, 1.5), (10.0, 1.5))
    with pytest.raises(ValueError, match="start"):
        plan_path(cm, (-1.0, 1.5), (1.0, 1.5))


def test_cost_is_potential_of_free_straight_path():
    cm = build_costmap(open_grid(100, 20))
    start, goal = cm.cell_to_world(10, 10), cm.cell_to_world(60, 10)
    r = plan_path(cm, start, goal)
    assert r.cost == pytest.approx(50 * 2.5)  # 50 per metre of free space


def test_potential_is_the_octile_distance_in_free_space():
    """Free space costs 50 per metre; a diagonal step is sqrt(2) cells long: the potential of cell (row, col)
    from the source is 50 x res x (sqrt(2) min(dr, dc) + |dr - dc|)."""
    from awesomedog_gym.experts.planner import potential_from

    trav = np.full((9, 12), 50.0)
    dist, pred = potential_from(trav, 0, RES)
    rows, cols = np.divmod(np.arange(trav.size), trav.shape[1])
    octile = np.sqrt(2.0) * np.minimum(rows, cols) + np.abs(rows - cols)
    assert dist == pytest.approx(50 * RES * octile, rel=1e-12)
    assert pred[0] == -9999 and np.all(pred[1:] >= 0)


def test_edge_weight_is_the_mean_of_the_two_cells():
    """Along one row of traversal costs 50, 130, 50, 210 the potential grows by res x each pair's mean."""
    from awesomedog_gym.experts.planner import potential_from

    trav = np.array([[50.0, 130.0, 50.0, 210.0]])
    dist, _ = potential_from(trav, 0, RES)
    assert dist == pytest.approx(RES * np.array([0.0, 90.0, 180.0, 310.0]))
    back, _ = potential_from(trav, 3, RES)  # the same edges walked the other way weigh the same
    assert back == pytest.approx(RES * np.array([310.0, 220.0, 130.0, 0.0]))
