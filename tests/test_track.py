"""The course world: cones where course_cones.csv puts them, obstacles at course.md's sizes,
and clear errors for malformed track files."""

import csv
import json
from pathlib import Path

import mujoco
import numpy as np
import pytest

from awesomedog_gym.track import Track, TrackError
from awesomedog_gym.world import build_world

# The course's cone positions as the original project published them (a copy of shared/reference/course_cones.csv,
# shipped with the tests so the check runs everywhere; the track file is built from it, not the other way round).
REFERENCE_CSV = Path(__file__).resolve().parent / "data" / "course_cones.csv"
COURSE_JSON = Path(__file__).resolve().parents[1] / "awesomedog_gym" / "data" / "tracks" / "course.json"


def _reference_cones() -> np.ndarray:
    lines = [line for line in REFERENCE_CSV.read_text().splitlines() if not line.startswith("#")]
    return np.array([[float(r["x"]), float(r["y"]), float(r["z_base"])] for r in csv.DictReader(lines)])


def test_world_has_110_cones_at_the_reference_positions(course):
    ref = _reference_cones()
    model, ids = build_world(course)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert len(ids.cone_geoms) == 110 == len(ref)
    # MuJoCo centres a mesh geom on its centroid, which lies on the cone's axis.
    pos = data.geom_xpos[ids.cone_geoms]
    assert np.max(np.abs(pos[:, :2] - ref[:, :2])) < 0.01
    # The base height: where a ray from above meets the cone's flat top, less the cone's height.
    geomid = np.zeros(1, dtype=np.int32)
    cones_only = np.array([0, 0, 1, 0, 0, 0], dtype=np.uint8)
    tops = np.array(
        [
            2.0 - mujoco.mj_ray(model, data, np.array([x, y, 2.0]), np.array([0.0, 0.0, -1.0]), cones_only, 1, -1, geomid)
            for x, y in pos[:, :2]
        ]
    )
    assert np.max(np.abs(tops - course.cone_shape.height - ref[:, 2])) < 0.01


def _surface_height(model, data, x, y):
    geomid = np.zeros(1, dtype=np.int32)
    groups = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)  # world geoms only (no robot, no cones)
    dist = mujoco.mj_ray(model, data, np.array([x, y, 2.0]), np.array([0.0, 0.0, -1.0]), groups, 1, -1, geomid)
    return 2.0 - dist


@pytest.mark.parametrize(
    "x, y, expected",
    [
        (5.5, 1.0, 0.0),  # floor before the step
        (5.5, 2.3, 0.054),  # on the step
        (4.5, 2.3, 0.054),  # the step spans the whole corridor
        (5.6, 4.17, 0.086),  # slope peak
        (5.6, 3.925, 0.043),  # half-way up the 10 degree ramp
        (5.6, 4.415, 0.043),  # half-way down
        (4.9, 4.17, 0.0),  # beside the hump: it can be walked around
        (5.5, 5.7, 0.054),  # lower stair tier
        (5.5, 6.2, 0.094),  # upper stair tier
        (5.5, 6.75, 0.054),  # lower tier, far side
        (5.5, 7.0, 0.0),
    ],
)
def test_obstacle_surfaces_match_course_md(course, x, y, expected):
    model, _ = build_world(course)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert _surface_height(model, data, x, y) == pytest.approx(expected, abs=0.002)
    assert float(course.ground_height(x, y)) == pytest.approx(expected, abs=0.002)


def test_centerline_and_finish(course):
    assert 19.0 <= course.centerline_length <= 21.5
    assert course.finish.start == pytest.approx((2.02, 9.5)) and course.finish.end == pytest.approx((2.92, 9.5))
    assert course.finish.direction == (0.0, 1.0)
    assert course.finish.crossed(np.array([2.5, 9.4]), np.array([2.5, 9.6]))
    assert not course.finish.crossed(np.array([2.5, 9.6]), np.array([2.5, 9.4]))  # southwards
    assert not course.finish.crossed(np.array([3.5, 9.4]), np.array([3.5, 9.6]))  # outside the line


def test_unknown_track_lists_known_ones():
    with pytest.raises(TrackError, match="known tracks: course"):
        Track.load("nosuchtrack")


def _write(tmp_path, mutate):
    raw = json.loads(COURSE_JSON.read_text())
    mutate(raw)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(raw))
    return path


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda r: r.pop("spawn"), "spawn"),
        (lambda r: r["spawn"].pop("yaw"), "spawn.yaw"),
        (lambda r: r["finish"].update(y="north"), "finish.y"),
        (lambda r: r.update(cones=[[1.0, 2.0]]), "cones"),
        (lambda r: r["boxes"][0].update(height=-0.1), "boxes[0]"),
        (lambda r: r.update(centerline=[[0.0, 0.0]]), "centerline"),
    ],
)
def test_malformed_track_file_names_file_and_field(tmp_path, mutate, field):
    path = _write(tmp_path, mutate)
    with pytest.raises(TrackError) as err:
        Track.from_file(path)
    assert str(path) in str(err.value) and field in str(err.value)


def test_invalid_json_and_missing_file(tmp_path):
    bad = tmp_path / "broken.json"
    bad.write_text("{not json")
    with pytest.raises(TrackError, match="broken.json.*not valid JSON"):
        Track.from_file(bad)
    with pytest.raises(TrackError, match="does not exist"):
        Track.from_file(tmp_path / "missing.json")


def test_user_track_file_round_trip(tmp_path):
    path = _write(tmp_path, lambda r: r.update(name="mine", cones=r["cones"][:5]))
    track = Track.load(str(path))
    assert track.name == "mine" and track.cones.shape == (5, 3)
    model, ids = build_world(track)
    assert len(ids.cone_geoms) == 5


# ------------------------------------------------------------------ format version 2
def _v2_track(**changes) -> Track:
    """The course as version 2, its step turned by 30 degrees and its ramps by -90 (rising along +x)."""
    raw = json.loads(Track.load("course").to_json())
    raw["boxes"][0]["yaw"] = np.radians(30.0)
    for r in raw["ramps"]:
        r["yaw"] = -np.pi / 2
    raw.update(changes)
    return Track.from_json(json.dumps(raw))


def test_version_1_loads_as_version_2_and_round_trips_bit_for_bit():
    course = Track.load("course")
    text = course.to_json()
    assert json.loads(text)["version"] == 2
    again = Track.from_json(text)
    assert again.to_json() == text
    assert again.finish == course.finish and again.boxes == course.boxes
    assert np.array_equal(again.cones, course.cones)


def test_turned_blocks_height_matches_the_compiled_world():
    track = _v2_track()
    model, _ = build_world(track)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng(0)
    pts = []
    for block in (*track.boxes, *track.ramps):
        lo, hi = block.corners().min(axis=0), block.corners().max(axis=0)
        pts.append(rng.uniform(lo - 0.2, hi + 0.2, size=(60, 2)))
    pts = np.vstack(pts)
    # stay 2 cm off the edges: a ramp box's end face leans out up to 2 x RAMP_THICKNESS x sin(angle) past its footprint
    edges = np.vstack([b.corners() for b in (*track.boxes, *track.ramps)])
    expected = track.ground_height(pts[:, 0], pts[:, 1])
    measured = np.array([_surface_height(model, data, x, y) for x, y in pts])
    scalar = np.array([track.ground_height_at(x, y) for x, y in pts])
    assert np.array_equal(expected, scalar)
    near_edge = np.zeros(len(pts), dtype=bool)
    for block in (*track.boxes, *track.ramps):
        c = block.corners()
        for i in range(4):
            a, b = c[i], c[(i + 1) % 4]
            t = np.clip(((pts - a) @ (b - a)) / ((b - a) @ (b - a)), 0, 1)
            near_edge |= np.linalg.norm(pts - (a + t[:, None] * (b - a)), axis=1) < 0.02
    assert edges.shape == (20, 2)
    ok = ~near_edge
    assert ok.sum() > 200
    assert np.max(np.abs(measured[ok] - expected[ok])) < 1e-6
    # the turned step really moved: points of its version-1 footprint corner are off it now
    step = track.boxes[0]
    assert track.ground_height_at(step.x_min + 0.05, step.y_min + 0.05) == 0.0


def test_ramp_turned_rises_along_its_heading():
    track = _v2_track()
    up = track.ramps[0]  # slope_up, turned by -90 degrees: rises along +x
    cx, cy = up.center
    heights = [float(up.height_at(np.array(cx + d), np.array(cy))) for d in (-0.2, 0.0, 0.2)]
    assert heights[0] < heights[1] < heights[2]
    assert heights[1] == pytest.approx((up.height_start + up.height_end) / 2)
    assert float(up.height_at(np.array(cx), np.array(cy + 0.4))) == pytest.approx(heights[1])  # level across it


@pytest.mark.parametrize("heading_deg", [0.0, 45.0, 90.0, 180.0, -135.0])
def test_finish_segment_crossed_only_in_its_direction(heading_deg):
    from awesomedog_gym.track import FinishLine

    h = np.radians(heading_deg)
    d = np.array([np.cos(h), np.sin(h)])
    n = np.array([-d[1], d[0]])  # along the segment
    centre = np.array([3.0, 4.0])
    line = FinishLine(tuple(centre - 0.5 * n), tuple(centre + 0.5 * n), h)
    assert line.crossed(centre - 0.1 * d, centre + 0.1 * d)
    assert not line.crossed(centre + 0.1 * d, centre - 0.1 * d)  # backwards
    assert not line.crossed(centre + 0.8 * n - 0.1 * d, centre + 0.8 * n + 0.1 * d)  # beside the segment
    assert not line.crossed(centre - 0.3 * d, centre - 0.1 * d)  # not reached


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda r: r["spawn"].update(x=100.0), "spawn"),
        (lambda r: r["finish"].update(start=[50.0, 9.5]), "finish.start"),
        (lambda r: r["finish"].update(start=[2.0]), "finish.start"),
        (lambda r: r["finish"].pop("heading"), "finish.heading"),
        (lambda r: r.update(version=3), "version"),
        (lambda r: r["boxes"][0].update(yaw="north"), "boxes[0].yaw"),
        (lambda r: r["ramps"][0].update(y_end=r["ramps"][0]["y_start"]), "ramps[0]"),
        (lambda r: r["cones"].append([r["centerline"][1][0], r["centerline"][1][1], 0.0]), "centerline"),
    ],
)
def test_malformed_version_2_file_names_file_and_field(tmp_path, mutate, field):
    raw = json.loads(Track.load("course").to_json())
    mutate(raw)
    path = tmp_path / "bad2.json"
    path.write_text(json.dumps(raw))
    with pytest.raises(TrackError) as err:
        Track.from_file(path)
    assert str(path) in str(err.value) and field in str(err.value)


def test_version_1_spawn_outside_bounds_is_refused(tmp_path):
    path = _write(tmp_path, lambda r: r["spawn"].update(y=-20.0))
    with pytest.raises(TrackError, match="spawn.*outside the bounds"):
        Track.from_file(path)
