"""Parse a JSON object (track files, training configs, CLI overrides) with errors that name the source."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def parse_json_object(text: str, source: str, error: type[Exception] = ValueError) -> dict[str, Any]:
    """``text`` parsed as a JSON object; ``error`` naming ``source`` if it is not valid JSON or not an object."""
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(f"{source}: not valid JSON ({exc})") from None
    if not isinstance(value, dict):
        raise error(f"{source}: the top level must be an object")
    return value


def write_json_atomic(path: str | Path, value: Any, indent: int | None = 2) -> Path:
    """Write ``value`` as JSON to ``path`` (parent folders created); atomic: a temporary file beside
    ``path`` replaces it, so a reader never sees half a file. Numpy scalars are written as floats."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(value, indent=indent, default=float) + "\n")
    tmp.replace(path)
    return path
