"""Where a result came from: versions, git commit, command line, date and machine.

Every result JSON the package writes carries :func:`provenance` under ``meta.provenance``,
so a table can be traced to the code and the physics it was measured with.
"""

from __future__ import annotations

import datetime as _dt
import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

from awesomedog_gym.json_object import write_json_atomic

#: The distributions whose versions decide the physics, the learning and the numbers.
TRACKED_PACKAGES = ("awesomedog-gym", "mujoco", "gymnasium", "stable-baselines3", "torch", "numpy", "scipy")


def package_versions(packages: tuple[str, ...] = TRACKED_PACKAGES) -> dict[str, str | None]:
    """Installed version of each distribution (None where it is not installed)."""
    out: dict[str, str | None] = {}
    for name in packages:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def git_commit(path: str | Path | None = None) -> str | None:
    """The checkout's commit (with ``-dirty`` when it has uncommitted changes), None outside a checkout."""
    where = Path(path) if path is not None else Path(__file__).resolve().parent
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=where, capture_output=True, text=True, timeout=5, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=where,
            capture_output=True,
            text=True,
            timeout=5,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return f"{sha}-dirty" if dirty else sha


def machine() -> str:
    """A one-line description of this machine: OS, CPU architecture, usable cores."""
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return f"{platform.system()} {platform.machine()}, {cores} cores, Python {platform.python_version()}"


def provenance(command: list[str] | None = None) -> dict[str, Any]:
    """``{"versions", "commit", "command", "date", "machine"}`` for a result written now.

    ``command``: the command line (default ``sys.argv``); ``date``: UTC, ISO 8601.
    """
    argv = list(sys.argv if command is None else command)
    if argv:
        argv[0] = Path(argv[0]).name
    return {
        "versions": package_versions(),
        "commit": git_commit(),
        "command": " ".join(argv),
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "machine": machine(),
    }


def write_result_json(path: str | Path, payload: dict[str, Any], command: list[str] | None = None) -> Path:
    """Write ``payload`` (a JSON object) to ``path`` with :func:`provenance` under ``meta.provenance``.

    Atomic: a temporary file beside ``path`` replaces it, so a reader never sees half a file;
    parent folders are created. ``payload`` itself is not changed (its ``meta``, if any, is copied);
    ``command``: as for :func:`provenance`. Non-JSON numbers (numpy scalars) are written as floats."""
    path = Path(path)
    meta = payload.get("meta", {})
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: the result's 'meta' must be an object, got {type(meta).__name__}")
    return write_json_atomic(path, {**payload, "meta": {**meta, "provenance": provenance(command)}})
