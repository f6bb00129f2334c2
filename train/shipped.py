"""Agents shipped in the package, by name: ``awesomedog_gym/data/agents/<name>.zip`` is agent ``<name>``.

``awesomedog compare NAME`` and ``--policy NAME`` take these names beside paths
(:class:`awesomedog_gym.train.policies.PolicySpec`). Nothing is downloaded: a name that is not
shipped is an error listing the names that are.
"""

from __future__ import annotations

import re
from importlib import resources
from pathlib import Path

#: What a shipped agent's name may be: lower-case words joined by '-' (``ppo-scan``, ``dagger-depth``).
NAME_PATTERN = re.compile(r"^[a-z0-9]+(-[a-z0-9]+)*$")


def agents_dir() -> Path:
    """The folder of the shipped agents (in the installed package)."""
    return Path(str(resources.files("awesomedog_gym") / "data" / "agents"))


def shipped_agents() -> dict[str, Path]:
    """Name -> model file of every shipped agent, sorted by name."""
    folder = agents_dir()
    if not folder.is_dir():
        return {}
    return {p.stem: p for p in sorted(folder.glob("*.zip")) if NAME_PATTERN.match(p.stem)}


def shipped_agent_path(name: str) -> Path | None:
    """The model file of the shipped agent ``name``, or None if there is none by that name."""
    if not NAME_PATTERN.match(name):
        return None
    return shipped_agents().get(name)


def describe_shipped() -> str:
    """The shipped agents' names for an error message (``none`` when nothing is shipped)."""
    names = list(shipped_agents())
    return ", ".join(names) if names else "none"
