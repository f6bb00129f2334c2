"""The track model: cones, obstacles, spawn, finish line and centre line.

A track lives in a JSON file (the default, ``course``, ships in
``awesomedog_gym/data/tracks/``). World frame: x east, y north, z up, metres;
yaw 0 along +x, counter-clockwise positive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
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


@dataclass(frozen=True)
class Box:
    """An axis-aligned block standing on the floor (a step or a stair tier)."""

    name: str
    x_min: float
    x_max: float
    y_min: float
    y_max: float
    height: float


@dataclass(frozen=True)
class Ramp:
    """A plane rising along y from ``height_start`` at ``y_start`` to ``height_end`` at ``y_end``."""

    name: str
    x_min: float
    x_max: float
    y_start: float
    y_end: float
    height_start: float
    height_end: float

    @property
    def angle(self) -> float:
        """Tilt about the x axis in radians (positive: rises towards +y)."""
        return math.atan2(self.height_end - self.height_start, self.y_end - self.y_start)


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


@dataclass(frozen=True)
class FinishLine:
    """A line at ``y`` between ``x_min`` and ``x_max``, crossed heading north."""

    x_min: float
    x_max: float
    y: float

    def crossed(self, prev_xy: np.ndarray, xy: np.ndarray) -> bool:
        """Whether the segment prev_xy -> xy crosses the line northwards inside its x span."""
        if not (prev_xy[1] < self.y <= xy[1]):
            return False
        t = (self.y - prev_xy[1]) / (xy[1] - prev_xy[1])
        x = prev_xy[0] + t * (xy[0] - prev_xy[0])
        return self.x_min <= x <= self.x_max


@dataclass(frozen=True)
class Bounds:
    x_min: float
    x_max: float
    y_min: float
    y_max: float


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
    def _parse(cls, text: str, source: str) -> "Track":
        raw = parse_json_object(text, source, TrackError)
        p = _Fields(raw, source)
        cones = p.array("cones", cols=3)
        centerline = p.array("centerline", cols=2)
        if len(centerline) < 2:
            raise TrackError(f"{source}: field 'centerline' needs at least 2 points")
        bounds = Bounds(**p.numbers("bounds", ("x_min", "x_max", "y_min", "y_max")))
        if not (bounds.x_min < bounds.x_max and bounds.y_min < bounds.y_max):
            raise TrackError(f"{source}: field 'bounds' must have x_min < x_max and y_min < y_max")
        spawn = Pose2D(**p.numbers("spawn", ("x", "y", "yaw")))
        finish = FinishLine(**p.numbers("finish", ("x_min", "x_max", "y")))
        boxes = tuple(
            Box(name=str(b.get("name", f"box{i}")), **p.numbers(f"boxes[{i}]", ("x_min", "x_max", "y_min", "y_max", "height"), b))
            for i, b in enumerate(p.list("boxes"))
        )
        ramps = tuple(
            Ramp(
                name=str(r.get("name", f"ramp{i}")),
                **p.numbers(f"ramps[{i}]", ("x_min", "x_max", "y_start", "y_end", "height_start", "height_end"), r),
            )
            for i, r in enumerate(p.list("ramps"))
        )
        for i, b in enumerate(boxes):
            if not (b.x_min < b.x_max and b.y_min < b.y_max and b.height > 0):
                raise TrackError(f"{source}: field 'boxes[{i}]' needs x_min < x_max, y_min < y_max, height > 0")
        cone_raw = raw.get("cone", {})
        cone_shape = ConeShape(**p.numbers("cone", ("base_diameter", "top_diameter", "height", "mass"), cone_raw)) if cone_raw else ConeShape()
        return cls(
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

    # ----------------------------------------------------------- geometry
    def ground_height(self, x: np.ndarray | float, y: np.ndarray | float) -> np.ndarray:
        """Height (m) of the track surface under world points (floor 0, boxes, ramps)."""
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        z = np.zeros(np.broadcast(x, y).shape)
        for b in self.boxes:
            inside = (x >= b.x_min) & (x <= b.x_max) & (y >= b.y_min) & (y <= b.y_max)
            z = np.where(inside, np.maximum(z, b.height), z)
        for r in self.ramps:
            lo, hi = sorted((r.y_start, r.y_end))
            inside = (x >= r.x_min) & (x <= r.x_max) & (y >= lo) & (y <= hi)
            t = (y - r.y_start) / (r.y_end - r.y_start)
            h = r.height_start + t * (r.height_end - r.height_start)
            z = np.where(inside, np.maximum(z, h), z)
        return z

    def ground_height_at(self, x: float, y: float) -> float:
        """Scalar :meth:`ground_height` for one point (no numpy: it runs every env step)."""
        z = 0.0
        for b in self.boxes:
            if b.x_min <= x <= b.x_max and b.y_min <= y <= b.y_max and b.height > z:
                z = b.height
        for r in self.ramps:
            if r.x_min <= x <= r.x_max and min(r.y_start, r.y_end) <= y <= max(r.y_start, r.y_end):
                h = r.height_start + (y - r.y_start) / (r.y_end - r.y_start) * (r.height_end - r.height_start)
                z = max(z, h)
        return z

    @property
    def centerline_length(self) -> float:
        return float(np.sum(np.linalg.norm(np.diff(self.centerline, axis=0), axis=1)))

    @property
    def finish_point(self) -> np.ndarray:
        """Middle of the finish line, world (x, y)."""
        return np.array([(self.finish.x_min + self.finish.x_max) / 2, self.finish.y])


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

    def numbers(self, field: str, keys: tuple[str, ...], obj: dict[str, Any] | None = None) -> dict[str, float]:
        if obj is None:
            obj = self._get(field)
        if not isinstance(obj, dict):
            raise TrackError(f"{self.source}: field {field!r} must be an object with {', '.join(keys)}")
        out = {}
        for k in keys:
            if k not in obj:
                raise TrackError(f"{self.source}: missing field '{field}.{k}'")
            v = obj[k]
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise TrackError(f"{self.source}: field '{field}.{k}' must be a finite number, got {v!r}")
            out[k] = float(v)
        return out
