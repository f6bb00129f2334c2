"""The seed's two maps from depth frames (experts/mapper.py), checked on views of the course."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from awesomedog_gym.experts.map_plot import plot_maps
from awesomedog_gym.experts.mapper import Mapper, MapperConfig
from awesomedog_gym.experts.occupancy_grid import FREE, OCCUPIED, UNKNOWN
from awesomedog_gym.experts.pointcloud import depth_to_world
from awesomedog_gym.robot import DEFAULT_POSE
from awesomedog_gym.sensors import DepthCamera
from awesomedog_gym.track import Track
from awesomedog_gym.world import GROUP_CONES, GROUP_WORLD, build_spec, build_world, world_ids

try:
    import octomap  # noqa: F401

    HAVE_OCTOMAP = True
except ImportError:  # pragma: no cover
    HAVE_OCTOMAP = False

TRUNK_HEIGHT = 0.27  # standing trunk height over the local ground, m
NORTH = math.pi / 2


@pytest.fixture(scope="module")
def course():
    track = Track.load("course")
    model, ids = build_world(track)
    return track, model, ids, mujoco.MjData(model)


def place(track, model, data, x: float, y: float, yaw: float) -> None:
    """Put the dog kinematically at (x, y) facing ``yaw``, standing on the local ground."""
    data.qpos[:3] = [x, y, TRUNK_HEIGHT + float(track.ground_height(x, y))]
    data.qpos[3:7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    data.qpos[7:15] = DEFAULT_POSE
    mujoco.mj_forward(model, data)


def body_pose(ids, data) -> tuple[np.ndarray, np.ndarray]:
    return data.xpos[ids.trunk_body].copy(), data.xmat[ids.trunk_body].reshape(3, 3).copy()


# ------------------------------------------------------------------------ course views
VIEWS = {
    "start_corridor": [(0.0, -0.75, NORTH), (0.0, -0.55, NORTH)],
    "before_step": [(5.54, 0.6, NORTH), (5.54, 0.8, NORTH)],
    "before_slope": [(5.54, 3.0, NORTH), (5.54, 3.2, NORTH)],
    "before_stair": [(5.54, 4.75, NORTH), (5.54, 4.9, NORTH)],
}
VIEW_RANGE = 3.0  # cones within this horizontal distance of the camera must be mapped, m
OBSTACLE_RANGE = 2.5  # step / slope / stair surfaces within this distance must be mapped, m


def _obstacle_footprints(track: Track):
    for b in track.boxes:
        yield b.name, b.x_min, b.x_max, b.y_min, b.y_max
    for r in track.ramps:
        lo, hi = sorted((r.y_start, r.y_end))
        yield r.name, r.x_min, r.x_max, lo, hi


def _visible_cones(track, model, data, cam: DepthCamera, cone_geoms) -> list[int]:
    """Cones in view of the camera: tip within VIEW_RANGE (horizontally), inside the image with a
    2-pixel margin, and the line of sight to it not blocked (mj_ray hits that cone first). The tip
    is the point 0.17 m above the cone's base, inside map 1's band (the cones are 0.187 m tall)."""
    pos, rot = cam.pose(data)
    intr = cam.intrinsics
    groups = np.zeros(6, dtype=np.uint8)
    groups[[GROUP_WORLD, GROUP_CONES]] = 1
    seen = []
    for i, (cx, cy, cz) in enumerate(track.cones):
        tip = np.array([cx, cy, cz + 0.17])
        if math.hypot(cx - pos[0], cy - pos[1]) > VIEW_RANGE:
            continue
        p = rot.T @ (tip - pos)
        if p[2] <= 0.05:
            continue
        u = intr.fx * p[0] / p[2] + intr.cx
        v = intr.fy * p[1] / p[2] + intr.cy
        if not (2 <= u < intr.width - 2 and 2 <= v < intr.height - 2):
            continue
        geom = np.array([-1], dtype=np.int32)
        d = tip - pos
        mujoco.mj_ray(model, data, pos, d / np.linalg.norm(d), groups, 1, -1, geom)
        if geom[0] == cone_geoms[i]:
            seen.append(i)
    return seen


@pytest.mark.parametrize("view", list(VIEWS))
def test_course_views_cones_in_map1_obstacles_in_map2_floor_free(course, view):
    track, model, ids, data = course
    cam = DepthCamera(model, width=320, height=240)
    mapper = Mapper(track)
    endpoints = []
    first_pose = None
    for x, y, yaw in VIEWS[view]:
        place(track, model, data, x, y, yaw)
        first_pose = first_pose or cam.pose(data)
        depth = cam.render(data)
        mapper.update(depth, cam.intrinsics, *body_pose(ids, data))
        pts, origin = depth_to_world(depth, cam.intrinsics, *body_pose(ids, data))
        endpoints.append(pts[np.hypot(pts[:, 0] - origin[0], pts[:, 1] - origin[1]) < OBSTACLE_RANGE])
    endpoints = np.concatenate(endpoints)
    m1, m2 = mapper.map1, mapper.map2

    # 1. Every cone in view is occupied in map 1 within one cell of its true position.
    visible = _visible_cones(track, model, data, cam, ids.cone_geoms)
    assert len(visible) >= 8, f"{view}: only {len(visible)} cones in view, the view is badly chosen"
    for i in visible:
        col, row = m1.world_to_cell(*track.cones[i, :2])
        window = m1.grid[row - 1 : row + 2, col - 1 : col + 2]
        assert np.any(window == OCCUPIED), f"{view}: cone {i} at {track.cones[i, :2]} missing from map 1"

    # 2. Step, slope and stair: in map 2 over >= 80% of their visible footprint, never in map 1.
    # Visible footprint: cells of the footprint holding a ray end point within OBSTACLE_RANGE (the
    # camera saw the surface there). Farther away the camera sees little more than the slope's
    # foot, which the height-test ground filter (1 cm) counts as ground.
    cone_xy = track.cones[:, :2]
    checked = 0
    for name, x0, x1, y0, y1 in _obstacle_footprints(track):
        on = (endpoints[:, 0] > x0) & (endpoints[:, 0] < x1) & (endpoints[:, 1] > y0) & (endpoints[:, 1] < y1)
        col, row = m2.world_to_cell(endpoints[on, 0], endpoints[on, 1])
        cells = np.unique(row * m2.width + col)
        if len(cells) < 20:
            continue
        checked += 1
        frac = np.mean(m2.data[cells] == OCCUPIED)
        assert frac >= 0.8, f"{view}: {name} occupied in map 2 over only {frac:.0%} of its visible footprint"
        # Away from the cones standing on it (> 0.15 m), the obstacle is not in map 1.
        cx, cy = m1.cell_to_world(cells % m1.width, cells // m1.width)
        far_from_cones = np.min(np.hypot(cx[:, None] - cone_xy[None, :, 0], cy[:, None] - cone_xy[None, :, 1]), axis=1) > 0.15
        assert np.sum(far_from_cones) > 10
        assert not np.any(m1.data[cells[far_from_cones]] == OCCUPIED), f"{view}: {name} shows up in map 1"
    assert checked >= (0 if view == "start_corridor" else 1)

    # 3. The floor ahead of the first pose (0.3 .. 1.5 m, within 30 degrees of the heading, clear
    # of cones and obstacles) is free in both maps.
    cam_pos, cam_rot = first_pose
    heading = math.atan2(cam_rot[1, 2], cam_rot[0, 2])
    cols, rows = np.meshgrid(np.arange(m1.width), np.arange(m1.height))
    gx, gy = m1.cell_to_world(cols.ravel(), rows.ravel())
    dist = np.hypot(gx - cam_pos[0], gy - cam_pos[1])
    bearing = np.angle(np.exp(1j * (np.arctan2(gy - cam_pos[1], gx - cam_pos[0]) - heading)))
    sel = (dist > 0.3) & (dist < 1.5) & (np.abs(bearing) < math.radians(30))
    sel &= np.min(np.hypot(gx[:, None] - cone_xy[None, :, 0], gy[:, None] - cone_xy[None, :, 1]), axis=1) > 0.2
    for _, x0, x1, y0, y1 in _obstacle_footprints(track):
        sel &= ~((gx > x0 - 0.1) & (gx < x1 + 0.1) & (gy > y0 - 0.1) & (gy < y1 + 0.1))
    assert np.sum(sel) > 25
    assert np.all(m1.data[sel] == FREE), f"{view}: floor not free in map 1"
    assert np.all(m2.data[sel] == FREE), f"{view}: floor not free in map 2"


def test_one_voxel_map_gives_the_same_map1_as_an_unfiltered_map(course):
    """The design claim: the ground filter does not change map 1, so one voxel map serves both."""
    track, model, ids, data = course
    cam = DepthCamera(model, width=80, height=60)
    filtered = Mapper(track)
    unfiltered = Mapper(track, filter_ground=False)
    for x, y, yaw in track.centerline_poses(8, start=5.0, stop=11.0):
        place(track, model, data, x, y, yaw)
        depth = cam.render(data)
        filtered.update(depth, cam.intrinsics, *body_pose(ids, data))
        unfiltered.update(depth, cam.intrinsics, *body_pose(ids, data))
    np.testing.assert_array_equal(filtered.map1.data, unfiltered.map1.data)
    # ... while map 2 does change: the floor is occupied without the filter.
    assert np.sum(unfiltered.map2.data == OCCUPIED) > 3 * np.sum(filtered.map2.data == OCCUPIED)


# ------------------------------------------------------------------------ clearing
def test_removed_object_is_cleared_by_later_scans():
    track = Track.load("course")
    spec = build_spec(track)
    # A 0.3 m tall crate in the start corridor, 1 m ahead of the dog.
    spec.worldbody.add_geom(
        name="crate", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.15, 0.1, 0.15], pos=[0.0, 0.35, 0.15], group=GROUP_WORLD
    )
    with_crate = spec.compile()
    ids_a = world_ids(with_crate, len(track.cones))
    without, ids_b = build_world(track)
    mapper = Mapper(track)
    poses = [(0.0, -0.75, NORTH), (0.05, -0.7, NORTH + 0.05), (-0.05, -0.65, NORTH - 0.05)]

    def scan(model, ids, pose):
        data = mujoco.MjData(model)
        place(track, model, data, *pose)
        cam = DepthCamera(model, width=160, height=120)
        mapper.update(cam.render(data), cam.intrinsics, *body_pose(ids, data))

    for pose in poses[:2]:
        scan(with_crate, ids_a, pose)
    crate_cells = np.flatnonzero(mapper.map1.data == OCCUPIED)
    cx, cy = mapper.map1.cell_to_world(crate_cells % mapper.map1.width, crate_cells // mapper.map1.width)
    on_crate = (np.abs(cx) < 0.2) & (np.abs(cy - 0.35) < 0.15)
    crate_cells = crate_cells[on_crate]
    assert len(crate_cells) >= 5  # its front face is mapped
    for k in range(6):
        scan(without, ids_b, poses[k % len(poses)])
    assert np.all(mapper.map1.data[crate_cells] == FREE), "the removed crate is still in map 1"


# ------------------------------------------------------------------------ backends
@pytest.mark.skipif(not HAVE_OCTOMAP, reason="octomap-python not installed")
def test_numpy_and_octomap_backends_agree_along_the_course(course):
    track, model, ids, data = course
    cam = DepthCamera(model, width=160, height=120)
    mappers = {b: Mapper(track, backend=b) for b in ("numpy", "octomap")}
    for x, y, yaw in track.centerline_poses(20):
        place(track, model, data, x, y, yaw)
        depth = cam.render(data)
        for m in mappers.values():
            m.update(depth, cam.intrinsics, *body_pose(ids, data))
    for which in ("map1", "map2"):
        a = getattr(mappers["numpy"], which).data
        b = getattr(mappers["octomap"], which).data
        known = (a != UNKNOWN) | (b != UNKNOWN)
        occupied = (a == OCCUPIED) | (b == OCCUPIED)
        assert known.sum() > 10000 and occupied.sum() > 100
        assert np.mean(a[known] == b[known]) >= 0.97, which
        assert np.mean(a[occupied] == b[occupied]) >= 0.95, which


# ------------------------------------------------------------------------ API
def test_update_every_and_lazy_cached_maps(course):
    track, model, ids, data = course
    cam = DepthCamera(model, width=40, height=30)
    mapper = Mapper(track, update_every=3)
    place(track, model, data, 0.0, -0.7, NORTH)
    depth = cam.render(data)
    inserted = [mapper.update(depth, cam.intrinsics, *body_pose(ids, data)) for _ in range(7)]
    assert inserted == [True, False, False, True, False, False, True]
    assert mapper.frames_inserted == 3 and mapper.voxels.scans == 3
    m1 = mapper.map1
    assert mapper.map1 is m1  # cached
    mapper.update(depth, cam.intrinsics, *body_pose(ids, data))  # skipped frame: map unchanged
    assert mapper.map1 is m1
    mapper.update(depth, cam.intrinsics, *body_pose(ids, data))
    mapper.update(depth, cam.intrinsics, *body_pose(ids, data))  # inserted
    assert mapper.map1 is not m1
    assert (m1.width, m1.height, m1.resolution, m1.origin) == (180, 240, 0.05, (-1.5, -1.5))
    mapper.reset()
    assert np.all(mapper.map1.data == UNKNOWN) and np.all(mapper.map2.data == UNKNOWN)
    assert mapper.frames_seen == 0


def test_bad_inputs_raise_clear_errors(course):
    track, model, ids, data = course
    cam = DepthCamera(model, width=40, height=30)
    mapper = Mapper(track)
    place(track, model, data, 0.0, -0.7, NORTH)
    depth = cam.render(data)
    pos, rot = body_pose(ids, data)
    with pytest.raises(ValueError, match="shape"):
        mapper.update(depth[:-1], cam.intrinsics, pos, rot)
    with pytest.raises(ValueError, match="dtype"):
        mapper.update(depth.astype(np.int16), cam.intrinsics, pos, rot)
    with pytest.raises(ValueError, match="body_position must be finite"):
        mapper.update(depth, cam.intrinsics, np.array([0.0, np.nan, 0.3]), rot)
    with pytest.raises(ValueError, match="body_rotation must be finite"):
        mapper.update(depth, cam.intrinsics, pos, np.full((3, 3), np.nan))
    assert mapper.frames_seen == 0
    assert mapper.update(np.zeros_like(depth), cam.intrinsics, pos, rot)  # no returns at all: fine
    assert np.all(mapper.map1.data == UNKNOWN)
    with pytest.raises(ValueError, match="update_every"):
        MapperConfig(update_every=0)
    with pytest.raises(ValueError, match="ground_tolerance"):
        MapperConfig(ground_tolerance=0.2)
    with pytest.raises(ValueError, match="map1_z"):
        Mapper(track, map1_z=(0.5, 0.1))


def test_points_outside_the_map_bounds_are_dropped(course):
    track, model, ids, data = course
    cam = DepthCamera(model, width=80, height=60)
    place(track, model, data, 0.0, -0.7, NORTH)
    depth = cam.render(data)
    small = Mapper((-1.0, -1.0, 1.0, 0.5))  # x -1..1, y -1..0.5: the corridor goes on beyond
    small.update(depth, cam.intrinsics, *body_pose(ids, data))
    m1 = small.map1
    assert (m1.width, m1.height, m1.origin) == (40, 30, (-1.0, -1.0))
    pts, _ = depth_to_world(depth, cam.intrinsics, *body_pose(ids, data))
    beyond = pts[pts[:, 1] > 0.6]
    assert len(beyond) > 100
    assert np.all(small.voxels.occupancy_at(beyond) == UNKNOWN)
    # Cones inside the small map are still mapped, and the floor up to its edge is free.
    assert np.sum(m1.data == OCCUPIED) >= 3
    assert small.map2.value_at(0.0, 0.45) == FREE


def test_plot_maps_writes_a_png(course, tmp_path):
    track, model, ids, data = course
    cam = DepthCamera(model, width=40, height=30)
    mapper = Mapper(track)
    place(track, model, data, 0.0, -0.7, NORTH)
    mapper.update(cam.render(data), cam.intrinsics, *body_pose(ids, data))
    out = plot_maps(
        mapper.map1,
        mapper.map2,
        track,
        tmp_path / "sub" / "maps.png",
        trajectory=np.array([[0.0, -0.7], [0.0, -0.2]]),
        paths={"plan": track.centerline},
    )
    assert out.exists() and out.stat().st_size > 10000
    import matplotlib.image

    img = matplotlib.image.imread(out)
    assert img.shape[1] > img.shape[0] * 0.8  # two maps side by side
    with pytest.raises(ValueError, match="trajectory"):
        plot_maps(mapper.map1, mapper.map2, track, tmp_path / "x.png", trajectory=np.zeros(3))
