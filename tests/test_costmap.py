"""Costmap values against stack.md section 3 / costmap_2d on hand-built maps."""

import math

import numpy as np
import pytest

from awesomedog_gym.experts.costmap import (
    INSCRIBED_INFLATED_OBSTACLE,
    LETHAL_OBSTACLE,
    NO_INFORMATION,
    ORIGINAL_FOOTPRINT,
    build_costmap,
    footprint_inscribed_radius,
    passes_near_obstacle,
)
from awesomedog_gym.experts.occupancy_grid import OccupancyGrid

RES = 0.05


def single_obstacle_grid(fill=0, n=41):
    g = OccupancyGrid(RES, n, n, (0.0, 0.0))
    g.data[:] = fill
    g.grid[n // 2, n // 2] = 100
    return g


def expected_cost(d, inscribed=0.1, radius=0.352, csf=0.0):
    if d == 0:
        return 254
    if d <= inscribed + 1e-9:
        return 253
    if d <= radius + 1e-9:
        return math.floor(252 * math.exp(-csf * (d - inscribed)))
    return None  # untouched


def test_original_footprint_inscribed_radius():
    assert footprint_inscribed_radius(ORIGINAL_FOOTPRINT) == pytest.approx(0.1)
    assert footprint_inscribed_radius([[-0.25, -0.145], [-0.25, 0.145], [0.25, 0.145], [0.25, -0.145]]) == pytest.approx(0.145)


def test_static_layer_values():
    g = OccupancyGrid(RES, 3, 1, (0.0, 0.0), np.array([100, 0, -1]))
    cm = build_costmap(g, inflation_radius=0.0)
    assert cm.costs.tolist() == [[254, 0, 255]]


@pytest.mark.parametrize("csf", [0.0, 3.0, 10.0])
def test_inflation_matches_formula_on_all_cells(csf):
    g = single_obstacle_grid()
    cm = build_costmap(g, cost_scaling_factor=csf)
    n = g.width
    rows, cols = np.mgrid[0:n, 0:n]
    d = np.hypot(rows - n // 2, cols - n // 2) * RES
    for r, c in [(20, 20), (20, 22), (22, 20), (21, 22), (20, 23), (23, 23), (20, 27), (25, 25), (20, 28), (20, 40), (0, 0)]:
        exp = expected_cost(d[r, c], csf=csf)
        assert cm.costs[r, c] == (0 if exp is None else exp), (r, c, d[r, c])
    # whole-map check: lethal, inscribed, band, outside
    assert cm.costs[20, 20] == LETHAL_OBSTACLE
    assert np.all(cm.costs[(d > 0) & (d <= 0.1 + 1e-9)] == INSCRIBED_INFLATED_OBSTACLE)
    band = (d > 0.1 + 1e-9) & (d <= 0.352)
    exp_band = np.floor(252 * np.exp(-csf * (d[band] - 0.1)))
    assert np.array_equal(cm.costs[band], exp_band.astype(np.uint8))
    assert np.all(cm.costs[d > 0.352] == 0)


def test_original_band_is_252_and_ends_at_radius():
    cm = build_costmap(single_obstacle_grid())
    assert cm.costs[20, 20 + 7] == 252  # 0.35 m <= 0.352
    assert cm.costs[20, 20 + 8] == 0  # 0.40 m > 0.352
    # costmap_2d's rounding of the radius to whole cells (ceil(0.352/0.05) = 8 cells = 0.40 m)
    cm_ceil = build_costmap(single_obstacle_grid(), radius_mode="ceil")
    assert cm_ceil.costs[20, 28] == 252
    assert cm_ceil.costs[20, 29] == 0


def test_unknown_cells_keep_no_information_in_band_but_take_inscribed():
    g = single_obstacle_grid(fill=-1)
    cm = build_costmap(g)
    assert cm.costs[20, 20] == LETHAL_OBSTACLE
    assert cm.costs[20, 22] == INSCRIBED_INFLATED_OBSTACLE  # 0.10 m: >= 253 overwrites unknown
    assert cm.costs[20, 23] == NO_INFORMATION  # 0.15 m: band (252) leaves unknown as unknown
    assert cm.costs[20, 35] == NO_INFORMATION  # beyond the radius
    cm2 = build_costmap(g, inflate_unknown=True)
    assert cm2.costs[20, 23] == 252
    assert cm2.costs[20, 35] == NO_INFORMATION


def test_inflation_takes_max_of_overlapping_obstacles():
    g = OccupancyGrid(RES, 40, 20, (0.0, 0.0))
    g.data[:] = 0
    g.grid[10, 10] = 100
    g.grid[10, 16] = 100  # 0.30 m apart: the middle is band from both
    cm = build_costmap(g, cost_scaling_factor=5.0)
    d_mid = 0.15
    assert cm.costs[10, 13] == math.floor(252 * math.exp(-5.0 * (d_mid - 0.1)))
    # cell (10, 12): 0.10 from the first obstacle -> inscribed wins over the band of the second
    assert cm.costs[10, 12] == INSCRIBED_INFLATED_OBSTACLE


def test_costmap_geometry_and_lookup():
    g = OccupancyGrid(RES, 10, 8, (-1.0, 2.0))
    g.data[:] = 0
    g.grid[3, 4] = 100
    cm = build_costmap(g, inflation_radius=0.0)
    x, y = cm.cell_to_world(4, 3)
    assert (x, y) == pytest.approx((-1.0 + 4.5 * RES, 2.0 + 3.5 * RES))
    assert cm.cost_at(x, y) == LETHAL_OBSTACLE
    assert cm.cost_at(-2.0, 0.0) == NO_INFORMATION  # off the map
    assert cm.contains(x, y) and not cm.contains(-1.01, 2.0)


def test_passes_near_obstacle_reads_clearance_from_the_inflation_costs():
    """A path 0.30 m beside an obstacle passes within 0.35 m of it but not within 0.25 m;
    unknown cells and points off the map do not count."""
    g = single_obstacle_grid()
    cm = build_costmap(g, inflation_radius=0.5, inscribed_radius=0.25, cost_scaling_factor=2.0)
    ox, oy = cm.cell_to_world(20, 20)
    path = np.column_stack([np.linspace(ox - 0.5, ox + 0.5, 21), np.full(21, oy + 0.30)])
    assert passes_near_obstacle(cm, path, 0.35, 2.0)
    assert not passes_near_obstacle(cm, path, 0.25, 2.0)
    assert passes_near_obstacle(cm, path, 0.8, 2.0)  # beyond the inflation radius: any inflated cost
    assert not passes_near_obstacle(cm, path + (0.0, 0.6), 0.8, 2.0)  # outside the band altogether
    assert not passes_near_obstacle(cm, path + (10.0, 0.0), 0.35, 2.0)  # off the map
    unknown = build_costmap(single_obstacle_grid(fill=-1), inflation_radius=0.5, inscribed_radius=0.25)
    assert not passes_near_obstacle(unknown, path, 0.35, 2.0)  # band over unknown stays unknown


def test_occupancy_grid_crop_keeps_world_coordinates():
    grid = OccupancyGrid.from_bounds(-1.0, -2.0, 3.0, 2.0, 0.05, fill=0)
    grid.data[grid.index(1.02, 0.51)] = 100
    sub = grid.crop(0.5, 0.0, 1.5, 1.0)
    assert sub.width == 21 and sub.height == 21
    assert sub.value_at(1.02, 0.51) == 100 and sub.value_at(0.7, 0.2) == 0
    assert sub.value_at(2.0, 0.5) == -1  # outside the crop: unknown
    with pytest.raises(ValueError, match="outside the map"):
        grid.crop(10.0, 10.0, 11.0, 11.0)


@pytest.mark.parametrize(
    "old, new",
    [
        ("SEED_FOOTPRINT", "ORIGINAL_FOOTPRINT"),
        ("SEED_INFLATION_RADIUS", "ORIGINAL_INFLATION_RADIUS"),
        ("SEED_COST_SCALING_FACTOR", "ORIGINAL_COST_SCALING_FACTOR"),
    ],
)
def test_old_constant_names_still_work_with_a_warning(old, new):
    from awesomedog_gym.experts import costmap

    with pytest.warns(DeprecationWarning, match=f"{old} is deprecated.*{new}"):
        value = getattr(costmap, old)
    assert value == getattr(costmap, new)
    with pytest.raises(AttributeError):
        costmap.SEED_NOTHING  # noqa: B018
