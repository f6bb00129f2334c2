"""The course generator: valid, deterministic courses within each level's documented ranges."""

import json
import math

import mujoco
import numpy as np
import pytest

from awesomedog_gym.course_gen import (
    CLIMB_LIMIT,
    DIFFICULTIES,
    DOG_HALF_WIDTH,
    SLOPE_LIMIT_DEG,
    course_problems,
    difficulty_table,
    generate_course,
)
from awesomedog_gym.track import Box, Track, route_clearance
from awesomedog_gym.world import build_world

SEEDS_PER_LEVEL = 1000


def _spans_corridor(track: Track, block) -> bool:
    """Independent of the generator: across the route at the block's centre, the cone walls (the
    nearest cone on each side within 0.5 m along) lie on the block: it cannot be walked around."""
    centre = np.array(block.center)
    route = track.centerline
    gaps = [route_clearance(route[i : i + 2], centre[None])[0] for i in range(len(route) - 1)]
    i = int(np.argmin(gaps))
    d = (route[i + 1] - route[i]) / np.linalg.norm(route[i + 1] - route[i])
    left = np.array([-d[1], d[0]])
    rel = track.cones[:, :2] - centre
    along, side = rel @ d, rel @ left
    for sign in (1.0, -1.0):
        mine = (np.sign(side) == sign) & (np.abs(along) < 0.5)
        if not mine.any():
            return False
        wall = np.min(np.abs(side[mine]))
        if float(block.height_at(*(centre + sign * wall * left))) <= 0.0:
            return False
    return True


@pytest.mark.parametrize("difficulty", list(DIFFICULTIES))
def test_a_thousand_seeds_per_level_give_valid_courses(difficulty):
    level = DIFFICULTIES[difficulty]
    steps, ramps, widths = [], [], []
    for seed in range(SEEDS_PER_LEVEL):
        track = generate_course(seed, difficulty)
        assert course_problems(track) == [], (seed, course_problems(track))
        assert track.layout_problem() is None
        # the route is clear of every cone by the dog's half width plus a cone's base radius
        assert route_clearance(track.centerline, track.cones[:, :2]).min() >= DOG_HALF_WIDTH + 0.0725
        blocks = (*track.boxes, *track.ramps)
        assert all(_spans_corridor(track, b) for b in blocks), seed
        obstacles = {b.name.split("_")[0] for b in blocks}  # blocks are named ob<i>_<part>
        assert level.obstacles[0] <= len(obstacles) <= level.obstacles[1]
        for b in track.boxes:
            under = max(
                [o.height for o in track.boxes if o is not b and o.height < b.height and np.allclose(o.center, b.center)],
                default=0.0,
            )
            steps.append(b.height - under)
        ramps += [abs(math.degrees(r.angle)) for r in track.ramps]
        n_seg = len(track.centerline) - 1
        assert level.segments[0] <= n_seg <= level.segments[1]
        widths.append(np.linalg.norm(np.subtract(track.finish.end, track.finish.start)))
    # every rise and ramp within the level's ranges; hard reaches the climbing limits, never past them
    assert max(steps) <= CLIMB_LIMIT + 1e-12 and max(ramps) <= SLOPE_LIMIT_DEG + 1e-9
    assert min(widths) >= level.corridor_width[0] - 1e-9 and max(widths) <= level.corridor_width[1] + 1e-9
    if difficulty == "hard":
        assert max(steps) > CLIMB_LIMIT - 0.002 and max(ramps) > SLOPE_LIMIT_DEG - 0.2
        assert min(widths) < level.corridor_width[0] + 0.01


def test_same_seed_same_course_and_json_round_trips_bit_for_bit():
    a, b = generate_course(42, "medium"), generate_course(42, "medium")
    assert a.to_json() == b.to_json()
    assert Track.from_json(a.to_json()).to_json() == a.to_json()
    assert generate_course(43, "medium").to_json() != a.to_json()
    assert generate_course(42, "hard").to_json() != a.to_json()


def test_generated_course_compiles_with_surfaces_where_the_track_says():
    track = generate_course(5, "hard")
    model, ids = build_world(track)
    assert len(ids.cone_geoms) == len(track.cones)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    geomid = np.zeros(1, dtype=np.int32)
    world_only = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)
    for block in (*track.boxes, *track.ramps):
        x, y = block.center
        dist = mujoco.mj_ray(model, data, np.array([x, y, 2.0]), np.array([0.0, 0.0, -1.0]), world_only, 1, -1, geomid)
        assert 2.0 - dist == pytest.approx(float(track.ground_height(x, y)), abs=1e-6)
        assert track.ground_height(x, y) > 0.0


def test_bad_difficulty_and_seed_are_refused():
    with pytest.raises(ValueError, match="unknown difficulty 'extreme'.*easy, medium, hard"):
        generate_course(0, "extreme")
    with pytest.raises(ValueError, match="seed"):
        generate_course(-1, "easy")


def test_difficulty_table_lists_every_level_and_parameter():
    table = difficulty_table()
    assert table.splitlines()[0] == "| parameter | easy | medium | hard |"
    assert "| step height (m) | 0.03-0.054 | 0.04-0.07 | 0.06-0.1 |" in table


def test_invalid_layout_is_detected():
    track = generate_course(1, "easy")
    raw = json.loads(track.to_json())
    raw["cones"].append([*track.centerline[1].tolist(), 0.0])  # a cone on the route's corner
    with pytest.raises(Exception, match="passes through cone"):
        Track.from_json(json.dumps(raw))
    # a step taller than the dog can climb
    tall = Track(**{**track.__dict__, "boxes": (Box("wall", -1, 1, -1, 1, 0.3),)})
    assert any("rises" in p for p in course_problems(tall))
