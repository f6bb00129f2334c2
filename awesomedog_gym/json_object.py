"""Parse a JSON object (track files, training configs, CLI overrides) with errors that name the source."""

from __future__ import annotations

import json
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
