"""The original's perception: depth frames + body pose -> two projected 2D occupancy maps.

- **map 1** (path planning): the band z in [0.15, 5.0] m. Cones (0.187 m tall) show up;
  the step (0.054 m), the slope hump (0.086 m) and the stair (0.094 m) do not, so the
  planner can route over them.
- **map 2** (step / slope detection): the band z in [0.0, 5.0] m with the ground filtered
  out, so the step, the slope and the stair show up as occupied.

Design (see stack.md section 2 for the octomap_server semantics followed):

- **One voxel map, two projections.** Every frame is inserted once, with the ground
  filter on; map 1 and map 2 are two projections of that same voxel map. This is exactly
  what the original's two octomap_server instances give, whether map 1's filtered the ground
  or not: the filter only changes voxels that hold ground points (below
  ``ground_tolerance``), and those lie below map 1's band, so map 1's voxels get the same
  updates either way (checked in ``tests/test_mapper.py``). Half the work of two maps.
- **Ground filter: a height test against the floor plane** z = 0 (the course's floor is a
  known flat plane), not octomap_server's RANSAC plane fit: points with world
  z < ``ground_tolerance`` are ground. Their rays still clear free space, but their end
  voxels are not marked occupied (octomap_server's "insert ground points only as free").
  The depth camera and the pose are exact, so the tolerance can be tight (default
  0.01 m): raise it if the pose's height or tilt is noisy (a 3 mrad tilt error lifts
  the floor 1 cm at 3 m, and floor points above the tolerance become obstacles in
  map 2). Parts of the slope lower than the tolerance (its first and last 6 cm) count
  as ground; RANSAC's 0.04 m distance would drop more of it.
- Maps are projected lazily: ``map1`` / ``map2`` recompute at most once per inserted frame.
- ``update_every = n`` integrates only every n-th frame passed to :meth:`Mapper.update`
  (e.g. a 50 Hz control loop mapping at 10 Hz with ``n = 5``).

World frame: x east, y north, z up, metres. Body frame: x forward, y left, z up.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from awesomedog_gym.experts.elevation import ElevationMap, relative_obstacle_map
from awesomedog_gym.experts.occupancy_grid import OccupancyGrid
from awesomedog_gym.experts.pointcloud import CameraMount, camera_pose_world, depth_to_world, valid_depth_mask
from awesomedog_gym.experts.voxel_map import BoundsLike, SensorModel, VoxelMap, make_voxel_map
from awesomedog_gym.sensors import CameraIntrinsics
from awesomedog_gym.track import Track

MAP1_RULES = ("original", "relative")


@dataclass(frozen=True)
class MapperConfig:
    """Mapper settings; the defaults are the original's (octomap_server as in ``simulation.launch``).

    ``resolution`` voxel / cell edge (m); ``max_range`` rays are cut there (m);
    ``map1_z`` / ``map2_z`` projection bands (m); ``filter_ground`` and
    ``ground_tolerance`` (m) the ground filter; ``backend`` ``"numpy"`` or ``"octomap"``;
    ``update_every`` integrate every n-th frame; ``z_range`` vertical extent of the numpy
    voxel grid (m); ``dedupe_rays`` numpy only: one ray per distinct end voxel (faster;
    off = one ray per point, OctoMap's exact semantics); ``mount`` the camera on the trunk;
    ``sensor`` the occupancy model; ``map1_rule`` how map 1 is made: ``"original"`` (the original's
    projection of ``map1_z``) or ``"relative"`` (cells rising over ``obstacle_rise`` m above the
    lowest surface within ``ground_radius`` m: :mod:`~awesomedog_gym.experts.elevation`).
    """

    resolution: float = 0.05
    max_range: float = 15.0
    map1_z: tuple[float, float] = (0.15, 5.0)
    map2_z: tuple[float, float] = (0.0, 5.0)
    filter_ground: bool = True
    ground_tolerance: float = 0.01
    backend: str = "numpy"
    update_every: int = 1
    z_range: tuple[float, float] = (-0.1, 1.0)
    dedupe_rays: bool = True
    mount: CameraMount = field(default_factory=CameraMount)
    sensor: SensorModel = field(default_factory=SensorModel)
    map1_rule: str = "original"
    obstacle_rise: float = 0.14  # m; why: PerceptionConfig.obstacle_rise
    ground_radius: float = 0.15  # m; why: PerceptionConfig.ground_radius

    def __post_init__(self) -> None:
        if int(self.update_every) != self.update_every or self.update_every < 1:
            raise ValueError(f"update_every must be a positive integer, got {self.update_every}")
        for name in ("map1_z", "map2_z"):
            lo, hi = getattr(self, name)
            if not (np.isfinite(lo) and np.isfinite(hi) and lo < hi):
                raise ValueError(f"{name} must be (min_z, max_z) with min_z < max_z, got {(lo, hi)}")
        if not (np.isfinite(self.ground_tolerance) and self.ground_tolerance >= 0):
            raise ValueError(f"ground_tolerance must be >= 0 m, got {self.ground_tolerance}")
        if self.map1_rule not in MAP1_RULES:
            raise ValueError(f"map1_rule must be one of {MAP1_RULES}, got {self.map1_rule!r}")
        for name in ("obstacle_rise", "ground_radius"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be > 0 m, got {value}")
        if self.map1_rule == "original" and self.filter_ground and self.ground_tolerance >= self.map1_z[0]:
            raise ValueError("ground_tolerance must lie below map1_z's lower edge (one voxel map serves both maps)")


class Mapper:
    """Keeps the voxel map and its two projections up to date from depth frames.

    ``bounds``: the mapped x-y area (``Track.bounds``, a :class:`~awesomedog_gym.track.Track`,
    or ``(x_min, y_min, x_max, y_max)`` in m; default: the ``course`` track's bounds).
    Keyword arguments override fields of ``config``.
    """

    def __init__(self, bounds: BoundsLike | Track | None = None, config: MapperConfig | None = None, **overrides) -> None:
        config = config or MapperConfig()
        if overrides:
            config = replace(config, **overrides)
        self.config = config
        if isinstance(bounds, Track):
            bounds = bounds.bounds
        extra = {"dedupe_rays": config.dedupe_rays} if config.backend == "numpy" else {}
        self.voxels: VoxelMap = make_voxel_map(
            config.backend, bounds, config.resolution, config.max_range, config.z_range, config.sensor, **extra
        )
        self.elevation = ElevationMap(self.voxels.volume.empty_grid())
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Forget the map (all unknown) and the frame counter."""
        self.voxels.reset()
        self.elevation.reset()
        self.frames_seen = 0
        self.frames_inserted = 0
        self._map1: OccupancyGrid | None = None
        self._map2: OccupancyGrid | None = None

    @property
    def map1(self) -> OccupancyGrid:
        """Planning map (cones occupied; step, slope, stair not): the band ``config.map1_z``
        (``map1_rule="original"``) or map 2's cells too high to climb (``"relative"``)."""
        if self._map1 is None:
            c = self.config
            if c.map1_rule == "relative":
                self._map1 = relative_obstacle_map(self.map2, self.elevation.top, c.obstacle_rise, c.ground_radius)
            else:
                self._map1 = self.voxels.project(*c.map1_z)
        return self._map1

    @property
    def map2(self) -> OccupancyGrid:
        """Step/slope map: band ``config.map2_z``, ground filtered (step, slope, stair occupied)."""
        if self._map2 is None:
            self._map2 = self.voxels.project(*self.config.map2_z)
        return self._map2

    # ----------------------------------------------------------------- update
    def update(
        self, depth: np.ndarray, intrinsics: CameraIntrinsics, body_position: np.ndarray, body_rotation: np.ndarray
    ) -> bool:
        """Integrate one depth frame; returns whether it was inserted (see ``update_every``).

        ``depth``: (H, W) float z-depth image (m; 0 / NaN / inf = no return);
        ``intrinsics``: its pinhole intrinsics; ``body_position`` (3,): trunk centre in the
        world (m); ``body_rotation`` (3, 3): trunk -> world rotation (e.g. from
        :func:`~awesomedog_gym.experts.pointcloud.body_rotation_from_yaw_gravity`).
        Bad shapes, dtypes or non-finite poses raise ``ValueError`` (every frame is checked,
        also the skipped ones).
        """
        if (self.frames_seen % self.config.update_every) != 0:
            valid_depth_mask(depth, intrinsics)  # check the inputs of skipped frames too
            camera_pose_world(body_position, body_rotation, self.config.mount)
            self.frames_seen += 1
            return False
        points, origin = depth_to_world(depth, intrinsics, body_position, body_rotation, self.config.mount)
        self.frames_seen += 1
        self.insert_points(points, origin)
        return True

    def insert_points(self, points_world: np.ndarray, sensor_origin: np.ndarray) -> None:
        """Integrate a world-frame point cloud (N, 3) seen from ``sensor_origin`` (3,), m.

        Applies the ground filter (points with z < ``ground_tolerance`` only clear space).
        """
        pts = np.asarray(points_world, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ValueError(f"points_world must have shape (N, 3), got {pts.shape}")
        if self.config.filter_ground:
            ground = pts[:, 2] < self.config.ground_tolerance
            self.voxels.insert(pts, sensor_origin, free_only_mask=ground)
            self.elevation.insert(pts[~ground])
        else:
            self.voxels.insert(pts, sensor_origin)
            self.elevation.insert(pts)
        self.frames_inserted += 1
        self._map1 = None
        self._map2 = None
