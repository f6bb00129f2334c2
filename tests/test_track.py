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
    lines = [l for l in REFERENCE_CSV.read_text().splitlines() if not l.startswith("#")]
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
    tops = np.array([2.0 - mujoco.mj_ray(model, data, np.array([x, y, 2.0]), np.array([0.0, 0.0, -1.0]), cones_only, 1, -1, geomid)
                     for x, y in pos[:, :2]])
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
    assert course.finish.y == pytest.approx(9.5)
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
