"""Agents shipped in the package, by name: ``awesomedog_gym/data/agents/<name>.zip`` is agent ``<name>``.

``awesomedog compare NAME`` and ``--policy NAME`` take these names beside paths
(:class:`awesomedog_gym.train.policies.PolicySpec`); a shipped gait's name goes where a gait's path
does (``--gait residual-ab2``, ``expert:gait=residual-ab2``: :func:`awesomedog_gym.train.metadata.resolve_model_path`). Nothing is downloaded: a name that is not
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
    return {p.stem: p for p in sorted(folder.glob("*.zip"), key=lambda p: p.stem) if NAME_PATTERN.match(p.stem)}


def shipped_agent_path(name: str) -> Path | None:
    """The model file of the shipped agent ``name``, or None if there is none by that name."""
    if not NAME_PATTERN.match(name):
        return None
    return shipped_agents().get(name)


def describe_shipped() -> str:
    """The shipped agents' names for an error message (``none`` when nothing is shipped)."""
    names = list(shipped_agents())
    return ", ".join(names) if names else "none"


def _runs_model(policy: str, model: Path) -> bool:
    """Whether the leaderboard policy ``policy`` runs the model file ``model``: as the agent itself, or as
    the gait of ``expert:gait=PATH[,...]``."""
    from awesomedog_gym.train.metadata import ModelFileError, resolve_model_path

    if policy.startswith("expert:gait="):
        policy = policy[len("expert:gait=") :].split(",")[0]
    try:
        return resolve_model_path(policy).resolve() == model.resolve()
    except ModelFileError:
        return False


def ship(model_path: str | Path, name: str, leaderboards: list[str | Path], folder: Path | None = None) -> Path:
    """Copy the trained model ``model_path`` into the package as agent ``name`` with its leaderboard
    results inside (the optimizer state stays: SB3's ``load`` insists on every saved member): the metadata gains
    ``evaluation``, one entry per ``leaderboards`` JSON (``awesomedog compare --suite ... --json``) that
    names the model as an agent (suite, courses, seed, and that agent's rates and lap times).
    Returns the new file; a ``ValueError`` names a bad name, a missing model or a leaderboard
    without the model."""
    import json
    import shutil
    import tempfile

    from awesomedog_gym.train.metadata import read_metadata, resolve_model_path, write_metadata

    if not NAME_PATTERN.match(name):
        raise ValueError(f"agent name {name!r} must be lower-case words joined by '-' (ppo-scan, dagger-depth)")
    source = resolve_model_path(model_path)
    meta = read_metadata(source) or {}
    keys = (
        "agent",
        "episodes",
        "success_rate",
        "success_rate_ci95",
        "clean_rate",
        "fall_rate",
        "mean_lap_time",
        "lap_time_vs_expert",
        "both_finished",
    )
    evaluation = []
    for board in leaderboards:
        data = json.loads(Path(board).read_text(encoding="utf-8"))
        entry = next((a for a in data.get("agents", []) if _runs_model(str(a.get("policy", "")), source)), None)
        if entry is None:
            raise ValueError(f"{board} has no agent run from {source}")
        evaluation.append(
            {
                "suite": data.get("suite"),
                "courses": data.get("courses"),
                "seed": data.get("seed"),
                **{k: entry.get(k) for k in keys},
            }
        )
    target_dir = folder or agents_dir()
    target = target_dir / f"{name}.zip"
    with tempfile.TemporaryDirectory() as tmp:
        staged = Path(tmp) / target.name
        shutil.copyfile(source, staged)
        write_metadata(  # replaces the copy's metadata member
            staged,
            {**{k: v for k, v in meta.items() if k not in ("format", "version")}, "shipped_as": name, "evaluation": evaluation},
        )
        target_dir.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(staged, target)
    return target
