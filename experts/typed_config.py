"""Typed config dataclasses to and from plain values (the objects, lists and numbers of JSON/YAML).

:func:`to_plain` turns a config into nested dicts: a nested dataclass becomes an object, a tuple a
list, an enum its name. :func:`with_overrides` lays plain overrides over a config, key by key into
nested dataclasses, checking every value against its field's type hint (``float``, ``int``,
``bool``, ``str``, ``Literal[...]``, ``tuple[...]``, an ``Enum``, ``X | None``, a nested dataclass)
and refusing unknown keys with one line that names where they were (``ExpertConfig.control.slew``)
and the keys known there. A field whose values need their own plain form (a dict of commands by
mode) names two functions in its metadata: ``TO_PLAIN`` (value -> plain) and ``FROM_PLAIN``
(current value, plain override, where -> value).
"""

from __future__ import annotations

import math
import types
from dataclasses import fields, is_dataclass, replace
from enum import Enum
from typing import Any, Literal, Union, get_args, get_origin, get_type_hints

from awesomedog_gym.renamed import RENAMED_VALUES, renamed_value

#: Field metadata keys: functions giving a field's own plain form (see the module docstring).
TO_PLAIN = "to_plain"
FROM_PLAIN = "from_plain"


def to_plain(value: Any) -> Any:
    """``value`` as plain JSON-able values: dataclasses as dicts, tuples as lists, enums by name."""
    if is_dataclass(value) and not isinstance(value, type):
        out = {}
        for f in fields(value):
            v = getattr(value, f.name)
            hook = f.metadata.get(TO_PLAIN)
            out[f.name] = hook(v) if hook is not None else to_plain(v)
        return out
    if isinstance(value, Enum):
        return value.name
    if isinstance(value, (tuple, list)):
        return [to_plain(v) for v in value]
    if isinstance(value, dict):
        return {(k.name if isinstance(k, Enum) else str(k)): to_plain(v) for k, v in value.items()}
    return value


def known_fields(config: Any) -> list[str]:
    """The names a plain override of ``config`` may carry, in declaration order."""
    return [f.name for f in fields(config) if f.init]


def with_overrides(config: Any, overrides: Any, where: str) -> Any:
    """A copy of the dataclass ``config`` with the plain ``overrides`` (a dict) laid over it.

    Nested dataclasses are merged key by key; other values replace the field's, converted to its
    type (lists to tuples, enum names to members, ints to floats). ``where`` names ``config`` in
    errors (``ExpertConfig.control``). Raises ``ValueError`` (one line) for a non-dict, an unknown
    key, a value of the wrong type, or one the config's own checks refuse."""
    if not isinstance(overrides, dict):
        raise ValueError(f"{where} must be an object of its fields ({', '.join(known_fields(config))}), got {overrides!r}")
    known = known_fields(config)
    bad = sorted(str(k) for k in overrides if k not in known)
    if bad:
        raise ValueError(f"unknown {where} field(s) {', '.join(bad)}; known: {', '.join(known)}")
    hints = get_type_hints(type(config))
    changes: dict[str, Any] = {}
    for f in fields(config):
        if f.name not in overrides:
            continue
        name = f"{where}.{f.name}"
        hook = f.metadata.get(FROM_PLAIN)
        current = getattr(config, f.name)
        value = overrides[f.name]
        changes[f.name] = hook(current, value, name) if hook is not None else convert(value, hints[f.name], current, name)
    try:
        return replace(config, **changes)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{where}: {exc}") from None


def convert(value: Any, tp: Any, current: Any, where: str) -> Any:
    """``value`` (plain) as the type ``tp``; ``current``: the field's value now (merged into for a
    nested dataclass); ``where``: the field's name for errors."""
    if is_dataclass(tp) and isinstance(tp, type):
        if isinstance(value, tp):
            return value
        return with_overrides(current if isinstance(current, tp) else tp(), value, where)
    origin, args = get_origin(tp), get_args(tp)
    if origin in (Union, types.UnionType):
        options = [a for a in args if a is not type(None)]
        if value is None and len(options) < len(args):
            return None
        if len(options) != 1:
            raise TypeError(f"{where}: unions of several types are not supported ({tp})")
        return convert(value, options[0], current, where)
    if origin is Literal:
        if isinstance(value, str) and value not in args and RENAMED_VALUES.get(value) in args:
            value = renamed_value(value, where, stacklevel=6)
        if value not in args:
            raise ValueError(f"{where} must be one of {', '.join(repr(a) for a in args)}, got {value!r}")
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ValueError(f"{where} must be a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(convert(v, args[0], None, f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ValueError(f"{where} must have {len(args)} entries, got {value!r}")
        return tuple(convert(v, a, None, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if tp is Any:
        return value
    if isinstance(tp, type) and issubclass(tp, Enum):
        if isinstance(value, tp):
            return value
        try:
            return tp[value]
        except (KeyError, TypeError):
            raise ValueError(f"{where} must be one of {', '.join(m.name for m in tp)}, got {value!r}") from None
    if tp is bool:
        if not isinstance(value, bool):
            raise ValueError(f"{where} must be true or false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{where} must be an integer, got {value!r}")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{where} must be a finite number, got {value!r}")
        return float(value)
    if tp is str:
        if not isinstance(value, str):
            raise ValueError(f"{where} must be a string, got {value!r}")
        return value
    raise TypeError(f"{where}: no plain form for the type {tp} (give the field {FROM_PLAIN!r} metadata)")
