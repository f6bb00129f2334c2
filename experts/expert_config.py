"""The expert's configuration: the composition of its four stages' configs, to and from JSON/YAML.

``ExpertConfig(perception=..., planning=..., behaviour=..., control=...)``; each stage's config
dataclass lives beside the stage (:mod:`~awesomedog_gym.experts.perception`,
:mod:`~awesomedog_gym.experts.planning`, :mod:`~awesomedog_gym.experts.behaviour`,
:mod:`~awesomedog_gym.experts.control_stage`) and holds the one default of each value.

Plain form (:meth:`ExpertConfig.to_dict`, JSON, YAML): one object per stage, nested as the
dataclasses are, e.g. ``{"control": {"speed_limits": {"corner_speed": [0.3, 1.0]},
"controller": {"max_speed": 1.0}}}``. Overrides (:meth:`ExpertConfig.with_overrides`,
:meth:`ExpertConfig.from_dict`, ``--expert-config``) give only what differs from the defaults and
merge key by key; an unknown key is refused naming the stage it was given in.

The flat form of before (``{"corner_speed": [0.3, 1.0], "controller": {"max_speed": 1.0},
"narrow_speed": [0.35, 0.4], "climb_exit_brake": true}``, as the result JSONs under
docs/experiments record it) still loads, mapped onto the stages by :data:`FLAT_FIELDS` and
:data:`FLAT_GROUPS`, with a ``DeprecationWarning``; :func:`staged_overrides` converts it.
"""

from __future__ import annotations

import copy
import json
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from awesomedog_gym.experts.behaviour import BehaviourConfig
from awesomedog_gym.experts.control_stage import ControlConfig
from awesomedog_gym.experts.perception import PerceptionConfig
from awesomedog_gym.experts.planning import PlanningConfig
from awesomedog_gym.experts.typed_config import to_plain, with_overrides
from awesomedog_gym.renamed import warn_renamed

#: The stages, in the order the policy runs them.
STAGES = ("perception", "planning", "behaviour", "control")

_STAGE_TYPES = {
    "perception": PerceptionConfig,
    "planning": PlanningConfig,
    "behaviour": BehaviourConfig,
    "control": ControlConfig,
}

#: The flat fields of before -> their place in the stages.
FLAT_FIELDS: dict[str, tuple[str, ...]] = {
    "depth_size": ("perception", "depth_size"),
    "map_every": ("perception", "map_every"),
    "map_resolution": ("perception", "resolution"),
    "map_max_range": ("perception", "max_range"),
    "map1_min_z": ("perception", "map1_min_z"),
    "map2_min_z": ("perception", "map2_min_z"),
    "max_z": ("perception", "max_z"),
    "backend": ("perception", "backend"),
    "goal_offset": ("planning", "route", "goal_offset"),
    "route_lookahead": ("planning", "route", "lookahead"),
    "inflation_radius": ("planning", "costmap", "inflation_radius"),
    "cost_scaling_factor": ("planning", "costmap", "cost_scaling_factor"),
    "inscribed_radius": ("planning", "costmap", "inscribed_radius"),
    "relaxed_inscribed_radius": ("planning", "costmap", "relaxed_inscribed_radius"),
    "plan_every": ("planning", "planner", "plan_every"),
    "allow_unknown": ("planning", "planner", "allow_unknown"),
    "plan_margin": ("planning", "planner", "plan_margin"),
    "detection_offset": ("behaviour", "detector", "offset"),
    "detection_region": ("behaviour", "detector", "region"),
    "clear_ahead": ("behaviour", "climb_exit", "clear_ahead"),
    "min_climb": ("behaviour", "climb_exit", "min_climb"),
    "detection": ("behaviour", "state_machine", "detection"),
    "climb_backwards": ("behaviour", "state_machine", "climb_backwards"),
    "heading_source": ("control", "controller", "heading_source"),
    "waypoint_ahead": ("control", "waypoint", "ahead"),
    "steer_climb": ("control", "climb_steering", "enabled"),
    "climb_max_turn": ("control", "climb_steering", "max_turn"),
    "corner_speed": ("control", "speed_limits", "corner_speed"),
    "corner_full_bend": ("control", "speed_limits", "corner_full_bend"),
    "corner_lookahead": ("control", "speed_limits", "lookahead"),
    "narrow_speed": ("control", "speed_limits", "narrow_speed"),
    "slew_rates": ("control", "slew", "rates"),
    "climb_exit_brake": ("control", "slew", "climb_exit_brake"),
    "stuck_time": ("control", "stuck", "stuck_time"),
    "backup_time": ("control", "stuck", "backup_time"),
}

#: The flat form's dicts of keywords -> the stage config they fill, key by key.
FLAT_GROUPS: dict[str, tuple[str, ...]] = {
    "controller": ("control", "controller"),
    "fsm": ("behaviour", "state_machine"),
}

#: Keys of the flat form's ``fsm`` dict renamed since.
_FSM_RENAMED = {"seed_sequence": "original_sequence"}


def _is_flat(key: Any) -> bool:
    return key in FLAT_FIELDS or key in FLAT_GROUPS


def _put(tree: dict[str, Any], path: tuple[str, ...], value: Any, key: str) -> None:
    node = tree
    for part in path[:-1]:
        child = node.setdefault(part, {})
        if not isinstance(child, dict):
            raise ValueError(f"expert config: {'.'.join(path[:-1])} given twice ({key!r} and a value)")
        node = child
    if path[-1] in node:
        raise ValueError(f"expert config: {'.'.join(path)} given twice (flat {key!r} and the stages' form)")
    node[path[-1]] = value


def staged_overrides(overrides: dict[str, Any]) -> dict[str, Any]:
    """Plain overrides in the stages' form: the flat keys of before (:data:`FLAT_FIELDS`, and the
    ``controller``/``fsm`` dicts) moved to their stage; stage keys kept. Unknown keys are kept too
    (:meth:`ExpertConfig.with_overrides` refuses them)."""
    out: dict[str, Any] = copy.deepcopy({k: v for k, v in overrides.items() if not _is_flat(k)})  # the caller's stays as it was
    for key, value in overrides.items():
        if key in FLAT_FIELDS:
            _put(out, FLAT_FIELDS[key], value, key)
        elif key in FLAT_GROUPS:
            if not isinstance(value, dict):
                raise ValueError(f"ExpertConfig.{key} overrides must be an object, got {value!r}")
            for name, v in value.items():
                if key == "fsm" and name in _FSM_RENAMED:
                    warn_renamed(f"fsm.{name}", f"fsm.{_FSM_RENAMED[name]}", stacklevel=4)
                    name = _FSM_RENAMED[name]
                _put(out, (*FLAT_GROUPS[key], name), v, f"{key}.{name}")
    return out


@dataclass(frozen=True, init=False)
class ExpertConfig:
    """The expert's configuration: one config per stage (None: that stage's defaults).

    The flat keywords of before (``ExpertConfig(backend="octomap")``) still work, mapped onto the
    stages with a ``DeprecationWarning``, and so do reads of them (``config.goal_offset``).
    """

    perception: PerceptionConfig
    planning: PlanningConfig
    behaviour: BehaviourConfig
    control: ControlConfig

    def __init__(
        self,
        perception: PerceptionConfig | None = None,
        planning: PlanningConfig | None = None,
        behaviour: BehaviourConfig | None = None,
        control: ControlConfig | None = None,
        **flat: Any,
    ) -> None:
        object.__setattr__(self, "perception", perception if perception is not None else PerceptionConfig())
        object.__setattr__(self, "planning", planning if planning is not None else PlanningConfig())
        object.__setattr__(self, "behaviour", behaviour if behaviour is not None else BehaviourConfig())
        object.__setattr__(self, "control", control if control is not None else ControlConfig())
        for name, value in (("perception", perception), ("planning", planning), ("behaviour", behaviour), ("control", control)):
            if value is not None and not isinstance(value, _STAGE_TYPES[name]):
                raise TypeError(f"ExpertConfig.{name} must be a {_STAGE_TYPES[name].__name__}, got {type(value).__name__}")
        if flat:
            bad = sorted(k for k in flat if not _is_flat(k))
            if bad:
                raise TypeError(f"ExpertConfig() got unknown keyword(s) {', '.join(bad)}; the stages: {', '.join(STAGES)}")
            staged = self._with_staged(staged_overrides(flat))
            for name in STAGES:
                object.__setattr__(self, name, getattr(staged, name))
            _warn_flat(flat)

    # ------------------------------------------------------------ overrides
    def with_overrides(self, overrides: dict[str, Any]) -> "ExpertConfig":
        """A copy with plain ``overrides`` (e.g. parsed from JSON) laid over it, key by key into the
        stages; the flat form of before is mapped onto them (warned about). A ``ValueError`` names an
        unknown key and the stage it was given in, or a bad value."""
        if not isinstance(overrides, dict):
            raise ValueError(f"expert config overrides must be an object/dict, got {type(overrides).__name__}")
        unknown = sorted(str(k) for k in overrides if k not in STAGES and not _is_flat(k))
        if unknown:
            raise ValueError(
                f"unknown ExpertConfig field(s) {', '.join(unknown)}; known: the stages {', '.join(STAGES)} "
                f"(or the flat fields of before: {', '.join(sorted([*FLAT_FIELDS, *FLAT_GROUPS]))})"
            )
        config = self._with_staged(staged_overrides(overrides))
        flat = [k for k in overrides if _is_flat(k)]
        if flat:  # warned once it loaded: a bad value is an error, not also a warning
            _warn_flat(flat)
        return config

    def _with_staged(self, staged: dict[str, Any]) -> "ExpertConfig":
        return with_overrides(self, staged, "ExpertConfig")

    # ------------------------------------------------------------- plain form
    def to_dict(self) -> dict[str, Any]:
        """Every value, in the stages' plain form (JSON-able: lists, numbers, strings, names)."""
        return to_plain(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "ExpertConfig":
        """The defaults with ``data`` (a whole :meth:`to_dict`, or only some values) laid over them."""
        return cls().with_overrides(data)

    def to_json(self, indent: int | None = 2) -> str:
        return json.dumps(self.to_dict(), indent=indent)

    @classmethod
    def from_json(cls, text: str) -> "ExpertConfig":
        """From a JSON object's text (a ``ValueError`` names bad JSON in one line)."""
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"expert config: not valid JSON ({exc})") from None
        return cls.from_dict(data)

    def to_yaml(self) -> str:
        """YAML text (needs PyYAML, which the ``zoo``, ``distributed`` and ``train`` extras bring)."""
        return _yaml().safe_dump(self.to_dict(), sort_keys=False, default_flow_style=None)

    @classmethod
    def from_yaml(cls, text: str) -> "ExpertConfig":
        yaml = _yaml()
        try:
            data = yaml.safe_load(text)
        except yaml.YAMLError as exc:
            raise ValueError(f"expert config: not valid YAML ({str(exc).splitlines()[0]})") from None
        return cls.from_dict(data if data is not None else {})

    def save(self, path: str | Path) -> Path:
        """Write to ``path`` as JSON, or YAML for a ``.yaml``/``.yml`` name; atomic (a temporary file
        beside it replaces it)."""
        path = Path(path)
        text = self.to_yaml() if path.suffix in (".yaml", ".yml") else self.to_json() + "\n"
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(text)
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "ExpertConfig":
        """Read a file :meth:`save` wrote (YAML for ``.yaml``/``.yml``, else JSON); values left out keep their defaults."""
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as exc:
            raise ValueError(f"expert config {path}: {exc.strerror or exc}") from None
        try:
            return cls.from_yaml(text) if path.suffix in (".yaml", ".yml") else cls.from_json(text)
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None

    # ----------------------------------------------------- flat reads (deprecated)
    def __getattr__(self, name: str) -> Any:
        if name in FLAT_FIELDS:
            path = FLAT_FIELDS[name]
            warn_renamed(f"ExpertConfig.{name}", f"ExpertConfig.{'.'.join(path)}", stacklevel=3)
            value: Any = self
            for part in path:
                value = getattr(value, part)
            return value
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")


def _warn_flat(keys) -> None:
    keys = sorted(keys)
    example = ", ".join(f"{k} -> {'.'.join(FLAT_FIELDS.get(k) or FLAT_GROUPS[k])}" for k in keys)
    warnings.warn(
        f"ExpertConfig's flat fields are deprecated and will be removed in the next release: use the "
        f"stages ({example}; ExpertConfig.to_dict() shows the whole form)",
        DeprecationWarning,
        stacklevel=3,
    )


def _yaml():
    try:
        import yaml
    except ImportError:
        raise ImportError("YAML expert configs need PyYAML (pip install pyyaml); JSON needs nothing") from None
    return yaml
