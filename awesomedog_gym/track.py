"""The track model: cones, obstacles, spawn, finish line and centre line.

A track lives in a JSON file (the default, ``course``, ships in
``awesomedog_gym/data/tracks/``). World frame: x east, y north, z up, metres;
yaw 0 along +x, counter-clockwise positive.

Format versions (the ``version`` field; absent means 1):

- **1**: boxes and ramps axis-aligned; the finish is ``{"x_min", "x_max", "y"}``, a line
  across x crossed heading north.
- **2**: boxes and ramps may carry ``yaw`` (rad, counter-clockwise about the block's
  centre in the x-y plane; at 0 a ramp rises along +y as in version 1); the finish is a
  segment ``{"start": [x, y], "end": [x, y], "heading": rad}`` crossed in the direction
  ``heading``. Version 1 files load unchanged; :meth:`Track.to_dict` writes version 2.

A track is refused (:class:`TrackError` naming the file and the field) when a field is
malformed, when its spawn or finish lies outside its bounds, or when its route (the centre
line) passes through a cone (within a cone's base radius of its centre).
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from awesomedog_gym.json_object import parse_json_object


def _tracks_dir():
    """The packaged track folder (works from a wheel and from an editable install)."""
    return resources.files("awesomedog_gym") / "data" / "tracks"


class TrackError(ValueError):
    """A track file is missing or malformed; the message names the file and the field."""


TRACK_FORMAT_VERSION = 2


def _to_local(x: np.ndarray, y: np.ndarray, cx: float, cy: float, yaw: float) -> tuple[np.ndarray, np.ndarray]:
    """World points expressed in a frame turned by ``yaw`` about (cx, cy), back in world units around (cx, cy)."""
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = x - cx, y - cy
    return cx + c * dx + s * dy, cy - s * dx + c * dy


def _corners(x_lo: float, x_hi: float, y_lo: float, y_hi: float, cx: float, cy: float, yaw: float) -> np.ndarray:
    """(4, 2) world corners of the local rectangle [x_lo, x_hi] x [y_lo, y_hi] turned by ``yaw`` about (cx, cy)."""
    local = np.array([[x_lo, y_lo], [x_hi, y_lo], [x_hi, y_hi], [x_lo, y_hi]]) - (cx, cy)
    c, s = math.cos(yaw), math.sin(yaw)
    return local @ np.array([[c, s], [-s, c]]) + (cx, cy)


@dataclass(frozen=True)
class Box:
    """A block standing on the floor (a step or a stair tier), ``height`` m tall.

    ``x_min .. x_max`` x ``y_min .. y_max`` is its footprint before the turn by ``yaw`` (rad,
    counter-clockwise) about the footprint's centre; ``yaw`` 0 is the version-1 axis-aligned block.
    """

    name: str
    x_min: float
    x_max: float
    y_min: float
    y_max: float
    height: float
    yaw: float = 0.0

    @property
    def center(self) -> tuple[float, float]:
        return ((self.x_min + self.x_max) / 2, (self.y_min + self.y_max) / 2)

    def corners(self) -> np.ndarray:
        """(4, 2) world (x, y) corners of the footprint, counter-clockwise."""
        return _corners(self.x_min, self.x_max, self.y_min, self.y_max, *self.center, self.yaw)

    def height_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The block's top height under world points, 0 outside its footprint."""
        if self.yaw != 0.0:
            x, y = _to_local(x, y, *self.center, self.yaw)
        inside = (x >= self.x_min) & (x <= self.x_max) & (y >= self.y_min) & (y <= self.y_max)
        return np.where(inside, self.height, 0.0)


@dataclass(frozen=True)
class Ramp:
    """A plane rising along its local y from ``height_start`` at ``y_start`` to ``height_end`` at ``y_end``.

    ``x_min .. x_max`` is its width; the whole ramp is turned by ``yaw`` (rad, counter-clockwise)
    about its centre, so at ``yaw`` 0 it rises along +y (version 1), at ``yaw = -pi/2`` along +x.
    """

    name: str
    x_min: float
    x_max: float
    y_start: float
    y_end: float
    height_start: float
    height_end: float
    yaw: float = 0.0

    @property
    def angle(self) -> float:
        """Tilt about the local x axis in radians (positive: rises towards local +y)."""
        return math.atan2(self.height_end - self.height_start, self.y_end - self.y_start)

    @property
    def center(self) -> tuple[float, float]:
        return ((self.x_min + self.x_max) / 2, (self.y_start + self.y_end) / 2)

    def corners(self) -> np.ndarray:
        """(4, 2) world (x, y) corners of the footprint."""
        lo, hi = sorted((self.y_start, self.y_end))
        return _corners(self.x_min, self.x_max, lo, hi, *self.center, self.yaw)

    def height_at(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """The ramp plane's height under world points, 0 outside its footprint."""
        if self.yaw != 0.0:
            x, y = _to_local(x, y, *self.center, self.yaw)
        lo, hi = sorted((self.y_start, self.y_end))
        inside = (x >= self.x_min) & (x <= self.x_max) & (y >= lo) & (y <= hi)
        t = (y - self.y_start) / (self.y_end - self.y_start)
        return np.where(inside, self.height_start + t * (self.height_end - self.height_start), 0.0)


@dataclass(frozen=True)
class ConeShape:
    """A traffic cone: truncated cone of the given diameters and height (m), mass (kg)."""

    base_diameter: float = 0.145
    top_diameter: float = 0.03
    height: float = 0.187
    mass: float = 1.0


@dataclass(frozen=True)
class Pose2D:
    x: float
    y: float
    yaw: float


def _unit(heading: float) -> tuple[float, float]:
    """(cos, sin) of ``heading`` with components below 1e-12 set to 0 (north is exactly (0, 1))."""
    c, s = math.cos(heading), math.sin(heading)
    return (0.0 if abs(c) < 1e-12 else c, 0.0 if abs(s) < 1e-12 else s)


@dataclass(frozen=True)
class FinishLine:
    """The segment ``start`` -> ``end`` (world x, y, m), crossed in the direction ``heading`` (rad)."""

    start: tuple[float, float]
    end: tuple[float, float]
    heading: float

    @classmethod
    def northward(cls, x_min: float, x_max: float, y: float) -> "FinishLine":
        """The version-1 finish: the line at ``y`` from ``x_min`` to ``x_max``, crossed heading north."""
        return cls((x_min, y), (x_max, y), math.pi / 2)

    @functools.cached_property
    def direction(self) -> tuple[float, float]:
        """Unit vector (x, y) of the crossing direction (computed once: :meth:`crossed` runs every env step)."""
        return _unit(self.heading)

    @property
    def midpoint(self) -> np.ndarray:
        return np.array([(self.start[0] + self.end[0]) / 2, (self.start[1] + self.end[1]) / 2])

    def crossed(self, prev_xy: np.ndarray, xy: np.ndarray) -> bool:
        """Whether the move prev_xy -> xy crosses the segment in its direction (from behind to on or ahead)."""
        dx, dy = self.direction
        ax, ay = self.start
        s_prev = dx * (prev_xy[0] - ax) + dy * (prev_xy[1] - ay)
        s_now = dx * (xy[0] - ax) + dy * (xy[1] - ay)
        if not (s_prev < 0.0 <= s_now):
            return False
        t = s_prev / (s_prev - s_now)
        px = prev_xy[0] + t * (xy[0] - prev_xy[0])
        py = prev_xy[1] + t * (xy[1] - prev_xy[1])
        ex, ey = self.end[0] - ax, self.end[1] - ay
        along = ((px - ax) * ex + (py - ay) * ey) / (ex * ex + ey * ey)
        return -1e-9 <= along <= 1.0 + 1e-9


@dataclass(frozen=True)
class Bounds:
    x_min: float
    x_max: float
    y_min: float
    y_max: float

    def contains(self, x: float, y: float) -> bool:
        return self.x_min <= x <= self.x_max and self.y_min <= y <= self.y_max


@dataclass(frozen=True)
class Track:
    """A parkour track. Build a MuJoCo world from it with :func:`awesomedog_gym.world.build_world`."""

    name: str
    cones: np.ndarray  # (N, 3): x, y of the cone's centre and z of the surface it stands on
    boxes: tuple[Box, ...]
    ramps: tuple[Ramp, ...]
    spawn: Pose2D
    finish: FinishLine
    bounds: Bounds
    centerline: np.ndarray  # (M, 2) polyline from the spawn past the finish
    cone_shape: ConeShape = ConeShape()
    description: str = ""

    # ------------------------------------------------------------ loading
    @staticmethod
    def available() -> list[str]:
        """Names of the packaged tracks."""
        files = _tracks_dir().iterdir()
        return sorted(f.name[: -len(".json")] for f in files if f.name.endswith(".json"))

    @classmethod
    def load(cls, name: str = "course") -> "Track":
        """A packaged track by name, or a path to a track file."""
        if name.endswith(".json") or "/" in name:
            return cls.from_file(name)
        known = cls.available()
        if name not in known:
            raise TrackError(f"unknown track {name!r}; known tracks: {', '.join(known)} (or pass a path to a .json file)")
        ref = _tracks_dir() / f"{name}.json"
        return cls._parse(ref.read_text(encoding="utf-8"), source=f"packaged track {name!r}")

    @classmethod
    def from_file(cls, path: str | Path) -> "Track":
        """Load a user's track file (same JSON layout as ``data/tracks/course.json``)."""
        path = Path(path)
        if not path.is_file():
            raise TrackError(f"track file {path} does not exist")
        return cls._parse(path.read_text(encoding="utf-8"), source=str(path))

    @classmethod
    def from_json(cls, text: str, source: str = "track JSON") -> "Track":
        """A track from JSON text (versions 1 and 2); ``source`` names it in errors."""
        return cls._parse(text, source)

    @classmethod
    def _parse(cls, text: str, source: str) -> "Track":
        raw = parse_json_object(text, source, TrackError)
        p = _Fields(raw, source)
        version = raw.get("version", 1)
        if version not in (1, 2) or isinstance(version, bool):
            raise TrackError(f"{source}: field 'version' must be 1 or 2, got {version!r}")
        cones = p.array("cones", cols=3)
        centerline = p.array("centerline", cols=2)
        if len(centerline) < 2:
            raise TrackError(f"{source}: field 'centerline' needs at least 2 points")
        bounds = Bounds(**p.numbers("bounds", ("x_min", "x_max", "y_min", "y_max")))
        if not (bounds.x_min < bounds.x_max and bounds.y_min < bounds.y_max):
            raise TrackError(f"{source}: field 'bounds' must have x_min < x_max and y_min < y_max")
        spawn = Pose2D(**p.numbers("spawn", ("x", "y", "yaw")))
        finish = p.finish(version)
        yaw_key = ("yaw",) if version >= 2 else ()
        boxes = tuple(
            Box(
                name=str(b.get("name", f"box{i}")),
                **p.numbers(f"boxes[{i}]", ("x_min", "x_max", "y_min", "y_max", "height"), b),
                **p.numbers(f"boxes[{i}]", yaw_key, b, optional=True),
            )
            for i, b in enumerate(p.list("boxes"))
        )
        ramps = tuple(
            Ramp(
                name=str(r.get("name", f"ramp{i}")),
                **p.numbers(f"ramps[{i}]", ("x_min", "x_max", "y_start", "y_end", "height_start", "height_end"), r),
                **p.numbers(f"ramps[{i}]", yaw_key, r, optional=True),
            )
            for i, r in enumerate(p.list("ramps"))
        )
        for i, b in enumerate(boxes):
            if not (b.x_min < b.x_max and b.y_min < b.y_max and b.height > 0):
                raise TrackError(f"{source}: field 'boxes[{i}]' needs x_min < x_max, y_min < y_max, height > 0")
        for i, r in enumerate(ramps):
            if not (r.x_min < r.x_max and r.y_start != r.y_end and min(r.height_start, r.height_end) >= 0):
                raise TrackError(f"{source}: field 'ramps[{i}]' needs x_min < x_max, y_start != y_end, heights >= 0")
        cone_raw = raw.get("cone", {})
        cone_shape = (
            ConeShape(**p.numbers("cone", ("base_diameter", "top_diameter", "height", "mass"), cone_raw))
            if cone_raw
            else ConeShape()
        )
        track = cls(
            name=str(raw.get("name", Path(source).stem)),
            cones=cones,
            boxes=boxes,
            ramps=ramps,
            spawn=spawn,
            finish=finish,
            bounds=bounds,
            centerline=centerline,
            cone_shape=cone_shape,
            description=str(raw.get("description", "")),
        )
        problem = track.layout_problem()
        if problem is not None:
            raise TrackError(f"{source}: {problem}")
        return track

    def layout_problem(self) -> str | None:
        """Why the layout cannot be driven (naming the field), or None: the spawn and the finish's
        ends inside the bounds, the route (centre line) clear of every cone's base."""
        b = self.bounds
        if not b.contains(self.spawn.x, self.spawn.y):
            return f"field 'spawn' ({self.spawn.x}, {self.spawn.y}) lies outside the bounds"
        for end in ("start", "end"):
            x, y = getattr(self.finish, end)
            if not b.contains(x, y):
                return f"field 'finish.{end}' ({x}, {y}) lies outside the bounds"
        if len(self.cones):
            gap = route_clearance(self.centerline, self.cones[:, :2])
            radius = self.cone_shape.base_diameter / 2
            if gap.min() < radius:
                i = int(np.argmin(gap))
                x, y = self.cones[i, :2]
                return (
                    f"field 'centerline' passes through cone {i} at ({x:.3f}, {y:.3f}) "
                    f"({gap[i]:.3f} m from its centre, base radius {radius:.3f} m)"
                )
        return None

    # ------------------------------------------------------------- saving
    def to_dict(self) -> dict[str, Any]:
        """The track as a version-2 JSON object (:meth:`from_json` reads it back to an equal track)."""
        f = self.finish
        return {
            "version": TRACK_FORMAT_VERSION,
            "name": self.name,
            "description": self.description,
            "bounds": asdict(self.bounds),
            "spawn": asdict(self.spawn),
            "finish": {"start": [float(v) for v in f.start], "end": [float(v) for v in f.end], "heading": float(f.heading)},
            "centerline": self.centerline.tolist(),
            "boxes": [asdict(b) for b in self.boxes],
            "ramps": [asdict(r) for r in self.ramps],
            "cone": asdict(self.cone_shape),
            "cones": self.cones.tolist(),
        }

    def to_json(self) -> str:
        """:meth:`to_dict` as JSON text (floats written exactly, so it reads back bit for bit)."""
        return json.dumps(self.to_dict(), indent=1)

    # ----------------------------------------------------------- geometry
    def ground_height(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Height (m) of the track surface under world points (floor 0, boxes, ramps)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        z = np.zeros(np.broadcast(x, y).shape)
        for block in (*self.boxes, *self.ramps):
            z = np.maximum(z, block.height_at(x, y))
        return z

    def ground_height_at(self, x: float, y: float) -> float:
        """Scalar :meth:`ground_height` for one point (no numpy: it runs every env step)."""
        z = 0.0
        for b in self.boxes:
            bx, by = (x, y) if b.yaw == 0.0 else _to_local_scalar(x, y, b.center, b.yaw)
            if b.x_min <= bx <= b.x_max and b.y_min <= by <= b.y_max and b.height > z:
                z = b.height
        for r in self.ramps:
            rx, ry = (x, y) if r.yaw == 0.0 else _to_local_scalar(x, y, r.center, r.yaw)
            if r.x_min <= rx <= r.x_max and min(r.y_start, r.y_end) <= ry <= max(r.y_start, r.y_end):
                h = r.height_start + (ry - r.y_start) / (r.y_end - r.y_start) * (r.height_end - r.height_start)
                z = max(z, h)
        return z

    @property
    def centerline_length(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.centerline, axis=0), axis=1)))

    def centerline_poses(self, n: int, start: float = 0.3, stop: float | None = None) -> list[tuple[float, float, float]]:
        """``n`` poses (x, y, yaw) m, rad evenly spaced along the centre line from ``start`` to ``stop`` m
        of it (None: 0.8 m before its end), each facing along its segment (for views along the course)."""
        cl = self.centerline
        seg = np.diff(cl, axis=0)
        length = np.linalg.norm(seg, axis=1)
        cum = np.concatenate([[0.0], np.cumsum(length)])
        poses = []
        for s in np.linspace(start, stop if stop is not None else cum[-1] - 0.8, n):
            i = min(int(np.searchsorted(cum, s, side="right")) - 1, len(seg) - 1)
            xy = cl[i] + (s - cum[i]) / length[i] * seg[i]
            poses.append((float(xy[0]), float(xy[1]), math.atan2(seg[i, 1], seg[i, 0])))
        return poses

    @property
    def finish_point(self) -> np.ndarray:
        """Middle of the finish line, world (x, y)."""
        return self.finish.midpoint


def _to_local_scalar(x: float, y: float, center: tuple[float, float], yaw: float) -> tuple[float, float]:
    """Scalar :func:`_to_local`."""
    c, s = math.cos(yaw), math.sin(yaw)
    dx, dy = x - center[0], y - center[1]
    return center[0] + c * dx + s * dy, center[1] - s * dx + c * dy


def route_clearance(route: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N,) distance (m) from each of ``points`` (N, 2) to the polyline ``route`` (M, 2)."""
    a = route[:-1][None, :, :]
    ab = (route[1:] - route[:-1])[None, :, :]
    ap = points[:, None, :] - a
    t = np.clip(np.sum(ap * ab, axis=2) / np.maximum(np.sum(ab * ab, axis=2), 1e-18), 0.0, 1.0)
    d = ap - t[..., None] * ab
    return np.sqrt(np.min(np.sum(d * d, axis=2), axis=1))


class _Fields:
    """Typed field access with errors naming the file and the field."""

    def __init__(self, raw: dict[str, Any], source: str) -> None:
        self.raw = raw
        self.source = source

    def _get(self, field: str, within: dict[str, Any] | None = None) -> Any:
        container = self.raw if within is None else within
        if field not in container:
            raise TrackError(f"{self.source}: missing field {field!r}")
        return container[field]

    def array(self, field: str, cols: int) -> np.ndarray:
        value = self._get(field)
        try:
            arr = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise TrackError(f"{self.source}: field {field!r} must be a list of [{cols} numbers]") from None
        if arr.ndim != 2 or arr.shape[1] != cols:
            raise TrackError(f"{self.source}: field {field!r} must be a list of [{cols} numbers], got shape {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise TrackError(f"{self.source}: field {field!r} has non-finite numbers")
        return arr

    def list(self, field: str) -> list[dict[str, Any]]:
        value = self.raw.get(field, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise TrackError(f"{self.source}: field {field!r} must be a list of objects")
        return value

    def finish(self, version: int) -> FinishLine:
        """Version 1: ``{x_min, x_max, y}`` crossed northwards; version 2: ``{start, end, heading}``."""
        if version == 1:
            return FinishLine.northward(**self.numbers("finish", ("x_min", "x_max", "y")))
        raw = self._get("finish")
        if not isinstance(raw, dict):
            raise TrackError(f"{self.source}: field 'finish' must be an object with start, end, heading")
        ends = {}
        for k in ("start", "end"):
            v = raw.get(k)
            if not (
                isinstance(v, list)
                and len(v) == 2
                and all(isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in v)
            ):
                raise TrackError(f"{self.source}: field 'finish.{k}' must be [x, y] (finite numbers), got {v!r}")
            ends[k] = (float(v[0]), float(v[1]))
        if ends["start"] == ends["end"]:
            raise TrackError(f"{self.source}: field 'finish' needs start != end")
        return FinishLine(ends["start"], ends["end"], **self.numbers("finish", ("heading",), raw))

    def numbers(
        self, field: str, keys: tuple[str, ...], obj: dict[str, Any] | None = None, optional: bool = False
    ) -> dict[str, float]:
        """``keys`` of ``field`` (or of ``obj``) as finite floats; with ``optional``, absent keys are left out."""
        if obj is None:
            obj = self._get(field)
        if not isinstance(obj, dict):
            raise TrackError(f"{self.source}: field {field!r} must be an object with {', '.join(keys)}")
        out = {}
        for k in keys:
            if k not in obj:
                if optional:
                    continue
                raise TrackError(f"{self.source}: missing field '{field}.{k}'")
            v = obj[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise TrackError(f"{self.source}: field '{field}.{k}' must be a finite number, got {v!r}")
            out[k] = float(v)
        return out
