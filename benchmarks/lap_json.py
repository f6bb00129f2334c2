"""Reading the lap JSONs that ``awesomedog evaluate --json`` writes (shared by the lap benchmarks)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def read_laps(path: str, tool: str) -> tuple[dict[str, Any], list[dict[str, Any]]] | None:
    """(meta, episodes) of a lap JSON; None for a JSON that holds no laps (e.g. a training
    evaluation). An unreadable file exits naming ``tool`` and the file."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise SystemExit(f"{tool}: cannot read {path}: {exc}") from None
    episodes = data.get("episodes") if isinstance(data, dict) else None
    if not isinstance(episodes, list):
        return None
    return data.get("meta", {}), episodes
