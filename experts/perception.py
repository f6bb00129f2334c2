"""The expert's perception stage: depth image -> world point cloud -> voxel map -> map 1 and map 2.

:class:`Perception` keeps the :class:`~awesomedog_gym.experts.mapper.Mapper` of one course and the
latest point cloud (the detector reads its height profile). World frame: x east, y north, z up, m.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from awesomedog_gym.experts.mapper import Mapper, MapperConfig
from awesomedog_gym.experts.occupancy_grid import OccupancyGrid
from awesomedog_gym.experts.pointcloud import CameraMount, depth_to_world, valid_depth_mask
from awesomedog_gym.experts.registration import Registration, RegistrationConfig
from awesomedog_gym.experts.surfaces import image_normals
from awesomedog_gym.experts.voxel_map import BoundsLike
from awesomedog_gym.sensors import CameraIntrinsics
from awesomedog_gym.track import ConeShape

_MAPPER = MapperConfig()  # the mapper's own defaults (octomap_server's, as the original launched it)


@dataclass(frozen=True)
class PerceptionConfig:
    """Camera rate and resolution, and the voxel map and its two projections.

    Where the expert uses the mapper's value, the default is read from
    :class:`~awesomedog_gym.experts.mapper.MapperConfig` (the original's octomap_server settings).
    """

    depth_size: tuple[int, int] = (120, 90)
    """(width, height) px of the depth image the expert asks the env for. With the camera's 90 degree
    vertical field of view the focal length is 45 px: a 0.05 m map cell gets a ray out to about
    2.2 m, beyond which the planner reads cones from earlier frames; ray casting is the lap's
    largest cost, so the image stays small."""
    map_every: int = 10
    """Control steps between inserted depth frames (10 = 5 Hz at the 50 Hz control rate; the env
    casts depth at this rate too: ``ExpertPolicy.env_kwargs``)."""
    resolution: float = _MAPPER.resolution
    """m: voxel and map cell edge (octomap_server's 0.05 m in the original)."""
    max_range: float = _MAPPER.max_range
    """m: points farther away only clear space (octomap_server's max_range, the original's 15 m)."""
    map1_rule: Literal["relative", "original"] = "relative"
    """How map 1 (planning) is made. "relative": the cells of map 2 rising more than ``obstacle_rise``
    above the lowest surface within ``ground_radius`` (:mod:`~awesomedog_gym.experts.elevation`), so
    a cone is an obstacle on any tier and no climbable tier is one. "original": the original's
    absolute band z in [``map1_min_z``, ``max_z``]."""
    obstacle_rise: float = _MAPPER.obstacle_rise
    """m: a cell rising more than this over its local ground is an obstacle (the mapper's 0.14). Midway between the
    highest rise the scripted gait climbs (``course_gen.CLIMB_LIMIT``, 0.10 m) and a cone's 0.187 m,
    leaving 4 cm either side for pose and depth error."""
    ground_radius: float = _MAPPER.ground_radius
    """m: how far around a cell its local ground is looked for (the mapper's 0.15). A cone's base radius (0.0725 m) plus
    about two cells, so a cone's tip cell reaches the surface beside its foot; below the stairs' 0.2 m
    upper-tier inset (``course_gen.STAIR_UPPER_INSET``), so an upper tier's cells are measured
    against the lower tier, not the floor."""
    map1_min_z: float = _MAPPER.map1_z[0]
    """m: map 1's band floor under the "original" rule (octomap_server's 0.15 m in the original, which
    leaves only the top 3.7 cm of a cone in the band: a 120x90 image misses it beyond about 2 m; and
    any climbable tier above it is a wall)."""
    map2_min_z: float = _MAPPER.map2_z[0]
    """m: map 2's (detection's) band floor: the floor, ground points filtered (the original's 0)."""
    max_z: float = _MAPPER.map1_z[1]
    """m: both bands' ceiling (the original's 5 m: everything the camera sees)."""
    backend: Literal["numpy", "octomap"] = "numpy"
    """The voxel map: "numpy" (ours, vectorised) or "octomap" (OctoMap's own, the ``octomap`` extra)."""
    registration: RegistrationConfig = field(default_factory=RegistrationConfig)
    """The pose correction before each frame is inserted (floor fit and the cones as landmarks,
    :mod:`~awesomedog_gym.experts.registration`; ``method="none"``: the odometry's pose as it is)."""


class Perception:
    """Depth frames into the voxel map of one course; ``map1``, ``map2`` and the last cloud out.

    ``bounds``: the mapped x-y area (``Track.bounds``); ``intrinsics``, ``mount``: the camera's;
    ``cone_shape``: the track's traffic cone (``Track.cone_shape``), the registration's landmark.
    """

    def __init__(
        self,
        config: PerceptionConfig,
        intrinsics: CameraIntrinsics,
        mount: CameraMount,
        bounds: BoundsLike,
        cone_shape: ConeShape = ConeShape(),
    ) -> None:
        self.config = config
        self.intrinsics = intrinsics
        self.mount = mount
        c = config
        self.mapper = Mapper(
            bounds=bounds,
            resolution=c.resolution,
            backend=c.backend,
            map1_z=(c.map1_min_z, c.max_z),
            map2_z=(c.map2_min_z, c.max_z),
            max_range=c.max_range,
            mount=mount,
            map1_rule=c.map1_rule,
            obstacle_rise=c.obstacle_rise,
            ground_radius=c.ground_radius,
        )
        self.registration = Registration(c.registration, c.resolution, _MAPPER.ground_tolerance, cone_shape)
        self.last_points: np.ndarray | None = None  # world (N, 3) m: the latest inserted cloud
        self.last_pose: np.ndarray | None = None  # (x, y, z, yaw) m, rad: the trunk pose of the latest inserted cloud

    def reset(self) -> None:
        """Forget the map, the pose correction and the last cloud."""
        self.mapper.reset()
        self.registration.reset()
        self.last_points = None
        self.last_pose = None

    def due(self, step: int) -> bool:
        """Whether control step ``step`` inserts a frame (every ``map_every`` steps, from 0)."""
        return step % self.config.map_every == 0

    def observe(self, depth: np.ndarray, body_position: np.ndarray, body_rotation: np.ndarray) -> None:
        """Insert one depth frame (H, W) m seen from the trunk at ``body_position`` (3,) m with
        ``body_rotation`` (3, 3) trunk -> world, both the odometry's: the registration corrects them
        first (:meth:`corrected_pose` gives the corrected pose after)."""
        depth = np.asarray(depth)
        position, rotation, seen = self._register(depth, body_position, body_rotation)
        if seen is None:
            points, origin = depth_to_world(depth, self.intrinsics, position, rotation, self.mount)
        else:  # the registration saw the frame from this very pose: the same cloud
            points, origin = seen
        self.mapper.insert_points(points, origin)
        self.last_points = points
        self.last_pose = np.array([*position, np.arctan2(rotation[1, 0], rotation[0, 0])])

    def _register(
        self, depth: np.ndarray, position: np.ndarray, rotation: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, tuple[np.ndarray, np.ndarray] | None]:
        """The trunk pose (position, rotation) to insert the frame at (the odometry's, corrected),
        and the frame's cloud and sensor origin (world, m) where the registration saw it from that
        same pose (None where it saw it from another, or did not run)."""
        if not self.registration.enabled:
            return position, rotation, None
        seen_position, seen_rotation = self.registration.corrected_body(position, rotation, internal=True)
        seen, origin = depth_to_world(depth, self.intrinsics, seen_position, seen_rotation, self.mount)
        # The cloud back on its pixels (rows of an (H * W, 3) grid: integer indexing is faster than a mask's).
        pixels = np.flatnonzero(valid_depth_mask(depth, self.intrinsics))
        grid = np.full((depth.size, 3), np.nan)
        grid[pixels] = seen
        normals = image_normals(grid.reshape(*depth.shape, 3), depth, self.intrinsics.fx).reshape(-1, 3)[pixels]
        self.registration.register(seen, normals, position)
        position, rotation = self.registration.corrected_body(position, rotation)
        same = np.array_equal(position, seen_position) and np.array_equal(rotation, seen_rotation)
        return position, rotation, (seen, origin) if same else None

    def corrected_pose(self, x: float, y: float, z: float, yaw: float) -> tuple[float, float, float, float]:
        """The odometry's pose (m, rad) in the map's frame: with the registration's correction."""
        return self.registration.corrected_pose(x, y, z, yaw)

    @property
    def frames_inserted(self) -> int:
        return self.mapper.frames_inserted

    @property
    def map1(self) -> OccupancyGrid:
        """The planning map (cones and walls; not what the dog climbs)."""
        return self.mapper.map1

    @property
    def map2(self) -> OccupancyGrid:
        """The detection map (ground filtered: steps, tiers, ramps, and everything taller)."""
        return self.mapper.map2
