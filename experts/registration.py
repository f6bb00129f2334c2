"""Pose correction for drifting odometry: the floor's height, then the cones as landmarks.

The pose observation drifts (Parkour-v0's ``odometry_noise``, ``odometry_yaw_noise``,
``odometry_z_noise``): a cloud inserted at the drifted pose smears the cones and closes the
corridors. :class:`Registration` keeps a correction (offsets added to the odometry's x, y, z and
yaw) and refines it on every depth frame, before the frame is inserted into the voxel map:

- **z from the floor** (:func:`fit_floor_height`): the course's floor is flat at world z = 0, so
  the height of the lowest large horizontal plane in the frame's near field is the z error
  (octomap_server fits the ground plane rather than trusting the pose's z). Roll and pitch
  come from gravity, which the odometry does not drift, so only the plane's height is fitted.
  Where no floor is in view (on an obstacle's top), the frame's horizontal surfaces are
  compared with those seen before (:class:`HeightMap`).
- **x, y, yaw from the cones** (a 2D landmark scan matcher): the frame's points on steep
  surfaces (:func:`image_normals`) are grouped into blobs on a grid (:class:`BlobGrid`); a blob
  whose points lie on a traffic cone's surface (:func:`fit_cone`: the cone's known radius at
  each height, ``Track.cone_shape``) gives that cone's centre to a millimetre even from the half
  the camera sees. The centres are matched to the cones mapped before (:class:`ConeMap`) and
  the planar rigid motion that best aligns them (:func:`align_se2`, weighted least squares) is
  the frame's correction.
  A cone's fit does not depend on which side of it the camera sees (docs/experiments/drift-registration
  for the scan-to-map ICP measured against it).

Two estimates are kept: the *internal* one, updated on every frame (the cone map is built at
it), and the *published* one that the mapper and the controller use, moved to the internal one
only when they differ by more than a dead band derived from the map resolution (a cell; the
yaw that moves a point at the match range by a cell; for z half the ground filter's tolerance).
Below the dead band a correction would move a point by less than the map's quantisation; with
exact odometry the published correction stays zero (the registration's own drift stays inside
the dead band), and the expert's laps are the same, bit for bit. A sanity gate refuses a frame's correction larger
than the drift the odometry can have built up since the last accepted one
(``max_drift_rate`` times the distance travelled, plus the dead band).

The pure algorithms live apart from this stage: :mod:`~awesomedog_gym.experts.surfaces` (normals,
the floor fit, the height map), :mod:`~awesomedog_gym.experts.cone_landmarks` (the cone fits and
the cone map) and :mod:`~awesomedog_gym.experts.se2` (the planar alignment).

World frame: x east, y north, z up, metres; yaw rad, 0 along +x, counter-clockwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from awesomedog_gym.angles import wrap_angle
from awesomedog_gym.experts.cone_landmarks import ConeFit, ConeMap, fit_cones
from awesomedog_gym.experts.se2 import Se2Estimate, align_consistent, rotate_about
from awesomedog_gym.experts.surfaces import (
    HORIZONTAL_NORMAL_Z,
    LOWEST_OBSTACLE,
    STEEP_NORMAL_Z,
    HeightMap,
    fit_floor_height,
)
from awesomedog_gym.track import ConeShape

#: m: the farthest a fitted cone is matched to a mapped one: below half the 0.375 m between
#: neighbouring cones along a row (course.md), so a cone never matches its neighbour.
MAX_MATCH_DISTANCE = 0.15

#: m: the farthest the dog can walk on an obstacle's top: the generator's longest obstacle along
#: the route (``course_gen`` step and stair depths, at most 1.4 m) plus the trunk's 0.5 m length.
#: Without a floor fit for longer, the dog stands on the floor, the lowest plane in view.
LONGEST_ON_OBSTACLE = 1.9


@dataclass(frozen=True)
class RegistrationConfig:
    """The floor fit and the cone scan matcher (``method="none"``: trust the odometry, as before)."""

    method: Literal["cones", "none"] = "cones"
    """"cones": the floor fit corrects z and the cones x, y and yaw before each frame is inserted;
    "none": the odometry's pose goes to the map as it is (the original stack)."""
    max_drift_rate: float = 0.05
    """m per m travelled: the most position (and height) drift the gate lets a frame's correction
    explain. Above the 0.03 m/m the README measures the expert under, so a true correction passes;
    far below a wrong match (a cone matched to its neighbour 0.375 m along the row)."""
    max_yaw_drift_rate: float = 0.02
    """rad per m travelled: the most yaw drift the gate lets a frame's correction explain (about
    1 degree per metre: the yaw that moves a cone 2.5 m away by the 0.05 m/m position drift)."""
    dead_band_cells: float = 1.0
    """Map cells: the published x, y correction moves only when the internal one differs from it
    by more (one cell: a smaller move shifts a point by less than the map's own quantisation; the
    drift the cone registration itself builds up on exact poses, about 1 mm per metre, stays
    inside it over a lap, so exact odometry leaves the expert's laps as they were); the yaw dead
    band is the angle that moves a point at ``match_range`` by as much."""
    match_range: float = 2.5
    """m: cones farther from the trunk are not fitted. At the 120x90 image's 45 px focal length a
    cone 2.5 m away spans 2-3 columns and about 9 points on its side, the fewest a fit takes."""
    cluster_cells: float = 0.5
    """Map cells: the grid the frame's steep points are grouped on (2.5 cm): finer than the
    0.2 m between two cones' bases (0.375 m apart, 0.145 m wide), coarser than the 5.6 cm between
    a cone's points at the match range along the diagonal of two cells."""
    min_cone_points: int = 9
    """Fewest points of a blob for a cone fit (a cone at the match range, see ``match_range``)."""
    max_cone_rms: float = 0.005
    """m: a blob is a cone when its points lie this close to the cone's surface, rms: the model is
    the world's 16-sided cone and the ray-cast depth exact up to float32 rounding, so a cone fits
    to well under a millimetre where its base is known, a few with a fitted base; a box's face or
    a wall fits far worse."""
    max_correspondence_cells: float = 2.0
    """Map cells: a fitted cone matches a mapped one this close (0.1 m): more than the internal
    estimate's error and a frame's drift together, less than half the 0.375 m between
    neighbouring cones (growing with the drift possible while no frame registers, up to
    :data:`MAX_MATCH_DISTANCE`)."""
    cone_sigma: float = 0.003
    """m: the error of one cone's fitted centre at best (a cone's fit is no more precise than this
    whatever its points say; measured 1-4 mm against the true cones on train-medium, exact poses).
    A matched pair (a fit and its mapped cone) farther than 3 sigma of both from the frame's
    alignment is a mismatch, left out of it."""
    min_cones: int = 2
    """Fewest matched cones for a correction (two fix x, y and yaw; with one, a mis-fit blob alone
    would move the pose)."""
    floor_near_field: float = 2.0
    """m: floor points within this distance of the trunk are fitted (the floor the dog is about to
    walk on, seen densely: at 2 m a pixel row of the 90 deg camera is 4 cm of floor)."""
    floor_bin: float = 0.01
    """m: the height histogram's bin, the ground filter's tolerance (``MapperConfig.ground_tolerance``):
    the exact depth of the ray-cast camera puts all of a flat floor's points in one or two bins."""
    floor_min_points: int = 100
    """Fewest points in the floor's bin for a plane: a 0.3 x 0.3 m floor patch 1.5 m away (about
    9 x 9 px); a ramp (4 degrees and steeper) spreads over many bins and never fills one so."""
    floor_dead_band: float = 0.005
    """m: the published z correction moves only when the internal one differs by more: half the
    ground filter's 0.01 m tolerance, so floor points stay filtered as ground either way."""

    def __post_init__(self) -> None:
        for name in (
            "max_drift_rate",
            "max_yaw_drift_rate",
            "dead_band_cells",
            "match_range",
            "cluster_cells",
            "max_cone_rms",
            "cone_sigma",
            "max_correspondence_cells",
            "floor_near_field",
            "floor_bin",
            "floor_dead_band",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"registration.{name} must be a finite number >= 0, got {value}")
        for name in ("match_range", "cluster_cells", "cone_sigma", "max_correspondence_cells", "floor_near_field", "floor_bin"):
            if getattr(self, name) <= 0:
                raise ValueError(f"registration.{name} must be > 0, got {getattr(self, name)}")
        for name in ("min_cone_points", "min_cones", "floor_min_points"):
            value = getattr(self, name)
            if int(value) != value or value < 1:
                raise ValueError(f"registration.{name} must be a whole number >= 1, got {value}")


@dataclass(frozen=True)
class PoseCorrection:
    """Offsets added to the odometry's pose: position (m, world frame) and yaw (rad)."""

    dx: float = 0.0
    dy: float = 0.0
    dz: float = 0.0
    dyaw: float = 0.0

    @property
    def is_zero(self) -> bool:
        return self.dx == 0.0 and self.dy == 0.0 and self.dz == 0.0 and self.dyaw == 0.0

    def as_array(self) -> np.ndarray:
        """(dx, dy, dz, dyaw)."""
        return np.array([self.dx, self.dy, self.dz, self.dyaw])


# ------------------------------------------------------------------- the stage part
class Registration:
    """Keeps the pose correction of one lap (see the module docstring).

    ``resolution``: the map's cell (m), from which the dead bands and distances follow;
    ``ground_tolerance``: the ground filter's (m): points higher above the fitted floor are
    not floor; ``cone``: the track's traffic cone (``Track.cone_shape``).
    """

    def __init__(
        self, config: RegistrationConfig, resolution: float, ground_tolerance: float, cone: ConeShape = ConeShape()
    ) -> None:
        self.config = config
        self.resolution = float(resolution)
        self.ground_tolerance = float(ground_tolerance)
        self.cone = cone
        c = config
        self.dead_band = c.dead_band_cells * self.resolution
        self.yaw_dead_band = self.dead_band / c.match_range
        self.max_distance = c.max_correspondence_cells * self.resolution
        self.cones = ConeMap()
        self.heights = HeightMap(self.resolution, c.floor_bin)
        self.reset()

    @property
    def enabled(self) -> bool:
        return self.config.method != "none"

    def reset(self) -> None:
        """Forget the correction, the cone map and the distances travelled."""
        self.cones.reset()
        self.heights.reset()
        self.correction = PoseCorrection()  # published: what the mapper and the controller use
        self._internal = np.zeros(4)  # dx, dy, dz, dyaw: the best estimate, updated every frame
        self._last_xy: np.ndarray | None = None  # odometry x, y at the last frame
        self._since_xy = 0.0  # m travelled (odometry) since the last accepted x, y, yaw correction
        self._since_floor = 0.0  # m travelled since the last accepted floor fit
        self.frames = 0
        self.rejected = 0  # frames whose correction the gate refused
        self.last_estimate: Se2Estimate | None = None
        self.last_fit: ConeFit | None = None
        self.last_floor: float | None = None  # m: the last frame's fitted floor (its own frame), None if none

    # ---------------------------------------------------------------- poses
    @property
    def internal(self) -> PoseCorrection:
        """The best estimate of the correction (updated on every frame; the cone map is built at it)."""
        return PoseCorrection(*(float(v) for v in self._internal))

    def corrected_pose(self, x: float, y: float, z: float, yaw: float) -> tuple[float, float, float, float]:
        """The odometry pose with the published correction added (unchanged, bit for bit, when it is zero)."""
        c = self.correction
        if c.is_zero:
            return x, y, z, yaw
        return x + c.dx, y + c.dy, z + c.dz, wrap_angle(yaw + c.dyaw)

    def corrected_body(self, position: np.ndarray, rotation: np.ndarray, internal: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Trunk position (3,) and rotation (3, 3) with the published (or ``internal``) correction
        (the inputs themselves when it is zero)."""
        d = self._internal if internal else self.correction.as_array()
        if not np.any(d):
            return position, rotation
        c, s = math.cos(d[3]), math.sin(d[3])
        rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return np.asarray(position, dtype=float) + d[:3], rz @ rotation

    # ------------------------------------------------------------ per frame
    def register(self, points: np.ndarray, normals: np.ndarray, odom_position: np.ndarray) -> PoseCorrection:
        """Refine the correction with one frame; returns the published correction (moved to the
        internal estimate where they differ by more than the dead band).

        ``points`` (N, 3): the frame seen from the odometry pose with the *internal* correction
        (:meth:`corrected_body` with ``internal=True``), ``normals`` (N, 3) their surface normals
        (:func:`image_normals`; NaN: none); ``odom_position`` (3,): the odometry's trunk position, m."""
        c = self.config
        self.frames += 1
        odom_xy = np.asarray(odom_position, dtype=float)[:2]
        if self._last_xy is not None:
            step = float(np.linalg.norm(odom_xy - self._last_xy))
            self._since_xy += step
            self._since_floor += step
        self._last_xy = odom_xy.copy()
        centre = odom_xy + self._internal[:2]  # the trunk, as the internal estimate has it
        pts = np.asarray(points, dtype=float)

        nz = np.asarray(normals, dtype=float)[:, 2]
        with np.errstate(invalid="ignore"):
            flat = np.abs(nz) >= HORIZONTAL_NORMAL_Z
            steep = np.abs(nz) < STEEP_NORMAL_Z
        floor = self._fit_floor(pts[flat], centre)
        if floor is None:  # no floor in view (on an obstacle): the surfaces seen before, then
            floor = self._fit_heights(pts[flat], centre)
        if floor is not None:
            self._internal[2] -= floor
            self._since_floor = 0.0
            pts = pts - np.array([0.0, 0.0, floor])
        self.heights.insert(pts[flat & self._near(pts, centre, c.floor_near_field)])

        rel = pts[:, :2] - centre
        steep &= (pts[:, 2] > self.ground_tolerance) & (np.einsum("ij,ij->i", rel, rel) <= c.match_range * c.match_range)
        cell = c.cluster_cells * self.resolution
        fit = fit_cones(pts[steep], centre, self.cone, cell, c.min_cone_points, c.max_cone_rms, sigma=c.cone_sigma)
        self.last_fit = fit
        self.last_estimate = None
        # The match distance grows with the drift possible since the last registered frame, up to
        # below half the 0.375 m between neighbouring cones.
        reach = min(self.max_distance + c.max_drift_rate * self._since_xy, MAX_MATCH_DISTANCE)
        matched = self.cones.match(fit.centres, reach)
        centres = fit.centres
        ok = matched >= 0
        refused = False
        if int(ok.sum()) >= c.min_cones:
            tolerance = 3.0 * math.sqrt(2.0) * c.cone_sigma  # 3 sigma of a fit and of its mapped cone
            # The yaw only where the cones fix it to a third of its dead band (else x, y alone).
            est = align_consistent(
                centres[ok], self.cones.centres[matched[ok]], fit.weights[ok], centre, tolerance, self.yaw_dead_band / 3.0
            )
            self.last_estimate = est
            if est is not None and est.matches < c.min_cones:
                est = None
            if est is not None and self._passes_gate(est):
                # The motion rotates about the trunk, so the trunk moves by (dx, dy) only.
                self._internal[:2] += (est.dx, est.dy)
                self._internal[3] = wrap_angle(self._internal[3] + est.dyaw)
                centres = rotate_about(centres, centre, est.dyaw) + (est.dx, est.dy)
                self._since_xy = 0.0
            elif est is not None:
                self.rejected += 1
                refused = True
        # The frame's cones go into the map at the pose it has (registered, or the odometry's where
        # too few cones matched: new ground); a refused frame's may be misplaced: left out.
        if not refused:
            self.cones.update(centres, fit.weights, self.cones.match(centres, reach), 2 * reach)
        self._publish()
        return self.correction

    def _fit_floor(self, points: np.ndarray, centre_xy: np.ndarray) -> float | None:
        """The frame's floor height (m, about 0 when the internal z is right) among its points on
        horizontal surfaces ``points`` (N, 3) (:data:`HORIZONTAL_NORMAL_Z`), searched from the
        drift possible since the last fit below, and above up to below the lowest obstacle (nothing
        lies below the floor; an obstacle's top is not taken for it), or as far as below once the
        dog has walked farther than it can on an obstacle (:data:`LONGEST_ON_OBSTACLE`)."""
        c = self.config
        drift = c.floor_dead_band + c.floor_bin + c.max_drift_rate * self._since_floor
        up = drift if self._since_floor > LONGEST_ON_OBSTACLE else min(drift, LOWEST_OBSTACLE - c.floor_bin)
        # fit_floor_height's window is symmetric about its expected height: centre it between the bounds.
        floor = fit_floor_height(
            points, centre_xy, (up - drift) / 2.0, (up + drift) / 2.0, c.floor_near_field, c.floor_bin, c.floor_min_points
        )
        self.last_floor = floor
        return floor

    def _fit_heights(self, points: np.ndarray, centre_xy: np.ndarray) -> float | None:
        """The frame's height offset (m) against the horizontal surfaces mapped before (the median
        difference over its points on them within the near field), if enough of them were seen
        before and the offset fits the drift possible since the last fit; else None."""
        c = self.config
        near = points[self._near(points, centre_xy, c.floor_near_field)]
        diff = near[:, 2] - self.heights.heights(near)
        diff = diff[np.isfinite(diff)]
        if len(diff) < c.floor_min_points:
            return None
        offset = float(np.median(diff))
        bound = c.floor_dead_band + c.floor_bin + c.max_drift_rate * self._since_floor
        return offset if abs(offset) <= bound else None

    @staticmethod
    def _near(points: np.ndarray, centre_xy: np.ndarray, radius: float) -> np.ndarray:
        rel = points[:, :2] - centre_xy
        return np.einsum("ij,ij->i", rel, rel) <= radius * radius

    def _passes_gate(self, est: Se2Estimate) -> bool:
        """Whether the frame's correction fits the drift possible since the last accepted one."""
        c = self.config
        bound_xy = self.dead_band + c.max_drift_rate * self._since_xy
        bound_yaw = self.yaw_dead_band + c.max_yaw_drift_rate * self._since_xy
        return math.hypot(est.dx, est.dy) <= bound_xy and abs(est.dyaw) <= bound_yaw

    def _publish(self) -> None:
        """Move the published correction to the internal one where they differ by more than the dead band."""
        p, i = self.correction, self._internal
        xy_off = math.hypot(i[0] - p.dx, i[1] - p.dy) > self.dead_band or abs(wrap_angle(i[3] - p.dyaw)) > self.yaw_dead_band
        z_off = abs(i[2] - p.dz) > self.config.floor_dead_band
        if not (xy_off or z_off):
            return
        self.correction = PoseCorrection(
            dx=float(i[0]) if xy_off else p.dx,
            dy=float(i[1]) if xy_off else p.dy,
            dz=float(i[2]) if z_off else p.dz,
            dyaw=float(i[3]) if xy_off else p.dyaw,
        )
