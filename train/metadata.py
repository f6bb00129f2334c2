"""Metadata stored inside a saved SB3 model zip, and loading with clear errors.

A model saved by ``awesomedog train`` is a plain stable-baselines3 ``.zip`` with one extra
member, ``awesomedog_meta.json`` (SB3 ignores members it does not know)::

    {"format": "awesomedog-policy", "version": 1,
     "task": "gait" | "residual" | "parkour", "algo": "ppo" | "sac" | ...,
     "env_id": "AwesomeDog/Walk-v0", "env_kwargs": {...},
     "observation_layout": [[name, size, scale], ...], "obs_dim": 38,
     "action_dim": 8, "action_scale": 0.6, "residual_scale": 0.15,
     "phase_period": 0.45, "dt": 0.02, "yaw_rate_per_turn": 0.2,
     "command_ranges": {"speed": [-0.5, 1.0], "turn": [-4.0, 4.0], "amplitude": [1.0, 1.3]},
     "base_gait": {"class": "ScriptedGait", "config": {...}},
     "provenance": {"versions": {...}, "commit": ..., "command": ..., "date": ..., "machine": ...}}

(``provenance``: what trained it, :func:`awesomedog_gym.provenance.provenance`; models saved
before it existed lack it.)

Errors (:class:`ModelFileError`, a ``ValueError``) name the file and what is wrong.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

META_MEMBER = "awesomedog_meta.json"
META_FORMAT = "awesomedog-policy"
ALGOS = ("ppo", "sac", "td3", "a2c", "ddpg")


class ModelFileError(ValueError):
    """A saved model is missing, corrupt, or does not fit; the message names the file."""


def resolve_model_path(path: str | Path) -> Path:
    """The existing file for ``path`` (SB3 adds ``.zip`` when saving), else the agent or gait shipped in
    the package under that name (:mod:`awesomedog_gym.train.shipped`, e.g. ``residual-ab2``), or a clear error."""
    from awesomedog_gym.train.shipped import shipped_agent_path

    p = Path(path)
    if p.is_file():
        return p
    if p.suffix != ".zip" and p.with_name(p.name + ".zip").is_file():
        return p.with_name(p.name + ".zip")
    shipped = shipped_agent_path(str(path))
    if shipped is not None:
        return shipped
    raise ModelFileError(f"model file {p} does not exist")


def check_zip(path: Path) -> None:
    """Raise :class:`ModelFileError` unless ``path`` looks like an SB3 model archive."""
    try:
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            bad = z.testzip()
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise ModelFileError(f"model file {path} is not a stable-baselines3 model (not a readable zip archive: {exc})") from None
    if bad is not None:
        raise ModelFileError(f"model file {path} is corrupt (member {bad!r} fails its checksum)")
    if "data" not in names or "policy.pth" not in names:
        raise ModelFileError(
            f"model file {path} is not a stable-baselines3 model (it lacks 'data' or 'policy.pth'; members: {names[:6]})"
        )


def write_metadata(path: str | Path, meta: dict[str, Any]) -> None:
    """Add (or replace) the metadata member of a saved model zip."""
    path = Path(path)
    payload = json.dumps({"format": META_FORMAT, "version": 1, **meta}, indent=2, default=_jsonable)
    with zipfile.ZipFile(path) as z:
        has = META_MEMBER in z.namelist()
    if not has:
        with zipfile.ZipFile(path, "a", compression=zipfile.ZIP_DEFLATED) as z:
            z.writestr(META_MEMBER, payload)
        return
    # Rewrite without the old member.
    tmp = path.with_name(path.name + ".tmp")
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            if item.filename != META_MEMBER:
                dst.writestr(item, src.read(item.filename))
        dst.writestr(META_MEMBER, payload)
    tmp.replace(path)


def read_metadata(path: str | Path) -> dict[str, Any] | None:
    """The metadata of a saved model, or None for a model saved by plain SB3."""
    path = resolve_model_path(path)
    check_zip(path)
    with zipfile.ZipFile(path) as z:
        if META_MEMBER not in z.namelist():
            return None
        try:
            meta = json.loads(z.read(META_MEMBER).decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ModelFileError(f"model file {path}: its {META_MEMBER} is not valid JSON ({exc})") from None
    if not isinstance(meta, dict) or meta.get("format") != META_FORMAT:
        raise ModelFileError(f"model file {path}: {META_MEMBER} is not awesomedog metadata")
    return meta


def detect_algo(path: Path) -> str:
    """The SB3 algorithm of a saved model, from its metadata or its policy class."""
    meta = read_metadata(path)
    if meta and meta.get("algo") in ALGOS:
        return meta["algo"]
    with zipfile.ZipFile(path) as z:
        try:
            data = json.loads(z.read("data").decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ModelFileError(f"model file {path}: its 'data' member is not valid JSON ({exc})") from None
    module = str(data.get("policy_class", {}).get("__module__", ""))
    for algo in ALGOS:
        if f"stable_baselines3.{algo}." in module:
            return algo
    if "stable_baselines3.common.policies" in module:  # ActorCriticPolicy: PPO or A2C; PPO has clip_range
        return "ppo" if "clip_range" in data else "a2c"
    raise ModelFileError(f"model file {path}: cannot tell the SB3 algorithm (policy class module {module!r})")


def load_sb3_model(path: str | Path, algo: str | None = None):
    """Load a saved SB3 model on the CPU with clear errors; returns ``(model, meta_or_None, path)``."""
    p = resolve_model_path(path)
    check_zip(p)
    meta = read_metadata(p)
    algo = (algo or detect_algo(p)).lower()
    import stable_baselines3 as sb3

    classes = {"ppo": sb3.PPO, "sac": sb3.SAC, "td3": sb3.TD3, "a2c": sb3.A2C, "ddpg": sb3.DDPG}
    if algo not in classes:
        raise ModelFileError(f"model file {p}: unknown algorithm {algo!r} (known: {', '.join(classes)})")
    try:
        model = classes[algo].load(p, device="cpu")
    except ModelFileError:
        raise
    except Exception as exc:  # SB3 raises many kinds on a damaged archive
        raise ModelFileError(
            f"model file {p} could not be loaded as an SB3 {algo.upper()} model: {type(exc).__name__}: {exc}"
        ) from None
    return model, meta, p


def describe_space(space: Any) -> str:
    from gymnasium import spaces

    if isinstance(space, spaces.Dict):
        return "Dict(" + ", ".join(f"{k}: {describe_space(v)}" for k, v in space.spaces.items()) + ")"
    if isinstance(space, spaces.Box):
        return f"Box{tuple(space.shape)}"
    return repr(space)


def spaces_match(a: Any, b: Any) -> bool:
    """Same kind and shapes (bounds are not compared: SB3 stores them as saved)."""
    from gymnasium import spaces

    if isinstance(a, spaces.Dict) or isinstance(b, spaces.Dict):
        if not (isinstance(a, spaces.Dict) and isinstance(b, spaces.Dict)) or set(a.spaces) != set(b.spaces):
            return False
        return all(spaces_match(a.spaces[k], b.spaces[k]) for k in a.spaces)
    if isinstance(a, spaces.Box) and isinstance(b, spaces.Box):
        return tuple(a.shape) == tuple(b.shape)
    return type(a) is type(b) and getattr(a, "n", None) == getattr(b, "n", None)


def _jsonable(o: Any) -> Any:
    import numpy as np

    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, tuple):
        return list(o)
    return str(o)
