"""Map 1 from heights over the local ground (experts/elevation.py): cones on any tier, no tier a wall."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from awesomedog_gym.course_gen import CLIMB_LIMIT, generate_course
from awesomedog_gym.experts.elevation import ElevationMap, disk_footprint, disk_minimum_at, relative_obstacle_map
from awesomedog_gym.experts.mapper import Mapper
from awesomedog_gym.experts.occupancy_grid import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from awesomedog_gym.experts.perception import PerceptionConfig
from awesomedog_gym.robot import DEFAULT_POSE
from awesomedog_gym.sensors import DepthCamera
from awesomedog_gym.world import build_world

RES = 0.05
RULE = PerceptionConfig()  # the expert's defaults: obstacle_rise, ground_radius


def _grid(state: np.ndarray) -> OccupancyGrid:
    h, w = state.shape
    return OccupancyGrid(RES, w, h, (0.0, 0.0), state.astype(np.int8).reshape(-1))


def _scene() -> tuple[OccupancyGrid, np.ndarray]:
    """A 2 m x 2 m patch: floor, a 0.08 m tier with a 0.14 m upper tier on it (1.0 m wide), a cone on
    the floor and one standing on the upper tier, an unknown strip along the top edge."""
    n = 40
    state = np.full((n, n), FREE)
    top = np.full((n, n), np.nan, dtype=np.float32)
    state[10:30, 5:25] = OCCUPIED
    top[10:30, 5:25] = 0.08
    top[14:26, 5:25] = 0.14
    for (r, c), base in (((5, 32), 0.0), ((20, 15), 0.14)):  # cone tip cell and its flank
        state[r - 1 : r + 2, c - 1 : c + 2] = OCCUPIED
        top[r - 1 : r + 2, c - 1 : c + 2] = base + 0.06
        top[r, c] = base + 0.187
    state[38:, :] = UNKNOWN
    return _grid(state), top


def test_relative_rule_marks_cones_on_floor_and_tier_but_no_climbable_tier():
    map2, top = _scene()
    m1 = relative_obstacle_map(map2, top, RULE.obstacle_rise, RULE.ground_radius).grid
    assert m1[5, 32] == OCCUPIED, "a cone on the floor is an obstacle"
    assert m1[20, 15] == OCCUPIED, "a cone on the 0.14 m tier is an obstacle"
    tiers = np.zeros_like(m1, dtype=bool)
    tiers[10:30, 5:25] = True
    tiers[17:24, 12:19] = False  # the cone on the tier and its ground radius
    assert np.all(m1[tiers] == FREE), "no cell of a tier the gait climbs is an obstacle"
    assert np.all(m1[38:, :] == UNKNOWN)
    assert m1[2, 2] == FREE


def test_relative_rule_threshold_separates_what_the_gait_climbs_from_a_cone():
    assert CLIMB_LIMIT < RULE.obstacle_rise < 0.187
    assert RULE.ground_radius < 0.2  # the stairs' upper-tier inset: an upper tier sees the lower one
    n = 20
    for rise, expected in ((CLIMB_LIMIT, FREE), (0.187, OCCUPIED)):
        state = np.full((n, n), FREE)
        top = np.full((n, n), np.nan, dtype=np.float32)
        state[8:12, 8:12] = OCCUPIED
        top[8:12, 8:12] = rise
        m1 = relative_obstacle_map(_grid(state), top, RULE.obstacle_rise, RULE.ground_radius).grid
        assert m1[9, 9] == expected, f"a {rise} m block over the floor"


def test_occupied_cell_without_a_height_is_an_obstacle_and_shapes_are_checked():
    state = np.full((5, 5), FREE)
    state[2, 2] = OCCUPIED
    top = np.full((5, 5), np.nan, dtype=np.float32)
    assert relative_obstacle_map(_grid(state), top, 0.14, 0.15).grid[2, 2] == OCCUPIED
    with pytest.raises(ValueError, match="shape"):
        relative_obstacle_map(_grid(state), top[:4], 0.14, 0.15)


def test_disk_footprint_and_elevation_keeps_the_highest_point_per_cell():
    fp = disk_footprint(0.15, RES)
    assert fp.shape == (7, 7) and fp[3, 3] and fp[3, 0] and not fp[0, 0]
    layout = OccupancyGrid(RES, 4, 4, (0.0, 0.0))
    elevation = ElevationMap(layout)
    elevation.insert(np.array([[0.01, 0.01, 0.05], [0.02, 0.03, 0.12], [0.11, 0.01, 0.02], [5.0, 5.0, 1.0]]))
    elevation.insert(np.array([[0.04, 0.04, 0.07]]))
    assert elevation.top[0, 0] == pytest.approx(0.12)
    assert elevation.top[0, 2] == pytest.approx(0.02)
    assert np.isnan(elevation.top[3, 3])
    elevation.reset()
    assert np.all(np.isnan(elevation.top))


# ------------------------------------------------------------------ rendered: a hard course's stair
def _tall_stair_course():
    """The first hard course whose stair's upper tier stands above 0.125 m (well above the old 0.10 m band)."""
    for seed in range(200):
        track = generate_course(seed, "hard")
        for b in track.boxes:
            if b.name.endswith("stair_upper") and b.height >= 0.125:
                lower = next(x for x in track.boxes if x.name == b.name.replace("upper", "lower"))
                return track, lower, b
    raise AssertionError("no hard course with a tall stair in 200 seeds")


def _map_stair(rule: str, min_z: float = 0.15):
    track, lower, upper = _tall_stair_course()
    model, ids = build_world(track)
    data = mujoco.MjData(model)
    cam = DepthCamera(model, width=120, height=90)
    mapper = Mapper(track, map1_rule=rule, map1_z=(min_z, 5.0))
    heading = lower.yaw + math.pi / 2
    d = np.array([math.cos(heading), math.sin(heading)])
    centre = np.array([(lower.x_min + lower.x_max) / 2, (lower.y_min + lower.y_max) / 2])
    half = (lower.y_max - lower.y_min) / 2
    for back in (1.3, 1.0, 0.7):
        x, y = centre - (half + back) * d
        data.qpos[:3] = [x, y, 0.27]
        data.qpos[3:7] = [math.cos(heading / 2), 0.0, 0.0, math.sin(heading / 2)]
        data.qpos[7:15] = DEFAULT_POSE
        mujoco.mj_forward(model, data)
        mapper.update(cam.render(data), cam.intrinsics, data.xpos[ids.trunk_body], data.xmat[ids.trunk_body].reshape(3, 3))
    # Cells on the stair's route across it: the lower tier's middle third across the corridor.
    m1 = mapper.map1
    along = np.linspace(-half + 0.05, half - 0.05, 20)
    across = np.linspace(-0.15, 0.15, 5)
    side = np.array([-d[1], d[0]])
    pts = centre[None, None, :] + along[:, None, None] * d + across[None, :, None] * side
    return (
        track,
        mapper,
        m1.value_at(pts[..., 0].ravel(), pts[..., 1].ravel()),
        mapper.map2.value_at(pts[..., 0].ravel(), pts[..., 1].ravel()),
    )


def test_tall_stair_is_climbable_terrain_under_the_relative_rule_and_a_wall_under_a_band():
    _, mapper, m1, m2 = _map_stair("relative")
    seen = m2 == OCCUPIED
    assert seen.sum() >= 40, "the camera saw the stair"
    assert np.all(m1[seen] == FREE), "the relative rule keeps the stair's route free in map 1"
    _, _, band_m1, band_m2 = _map_stair("original", min_z=0.10)
    assert np.mean(band_m1[band_m2 == OCCUPIED] == OCCUPIED) > 0.3, "the absolute 0.10 m band walls it off"


def test_cones_in_view_are_obstacles_under_the_relative_rule():
    track, mapper, _, _ = _map_stair("relative")
    m1 = mapper.map1
    top = mapper.elevation.top
    hit = 0
    for x, y, z in track.cones:
        col, row = m1.world_to_cell(x, y)
        if not (0 < row < m1.height - 1 and 0 < col < m1.width - 1):
            continue
        window = top[row - 1 : row + 2, col - 1 : col + 2]
        if not np.any(window > z + 0.16):  # the camera saw this cone's top
            continue
        hit += 1
        assert np.any(m1.grid[row - 1 : row + 2, col - 1 : col + 2] == OCCUPIED), f"cone at {x:.2f}, {y:.2f} missing"
    assert hit >= 4


@pytest.mark.parametrize("radius", [0.05, 0.1, 0.15, 0.23])
def test_disk_minimum_equals_the_footprint_filter(radius):
    from scipy import ndimage

    rng = np.random.default_rng(3)
    values = rng.uniform(0.0, 0.2, (37, 53)).astype(np.float32)
    values[rng.random(values.shape) < 0.3] = np.inf
    expected = ndimage.minimum_filter(values, footprint=disk_footprint(radius, RES), mode="constant", cval=np.inf)
    rows, cols = np.nonzero(rng.random(values.shape) < 0.5)
    assert np.array_equal(disk_minimum_at(values, rows, cols, radius, RES), expected[rows, cols])
