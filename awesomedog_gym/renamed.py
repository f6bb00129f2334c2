"""Old names kept for one release: accepted, with a ``DeprecationWarning`` naming the new one.

"seed" names only random seeds. The original ROS project's rules, once named after it as
"the seed", are now ``original``: ``detection="original"``, ``law="original"``,
``original_obstacle_ahead``, ``ORIGINAL_FIXED_COMMANDS``, ``ORIGINAL_FOOTPRINT``, ... The old
names and values still work until the next release, each with a warning.
"""

from __future__ import annotations

import warnings
from typing import Any, Callable

#: Option values renamed: the old value -> the new one (for ``detection`` and ``law``).
RENAMED_VALUES = {"seed": "original"}


def renamed_value(value: Any, option: str, stacklevel: int = 4) -> Any:
    """``value`` with a renamed option value replaced by its new name (warned about, naming the
    line that called the function calling this one): ``"seed"`` -> ``"original"``."""
    if isinstance(value, str) and value in RENAMED_VALUES:
        new = RENAMED_VALUES[value]
        warn_renamed(f"{option}={value!r}", f"{option}={new!r}", stacklevel=stacklevel + 1)
        return new
    return value


def warn_renamed(old: str, new: str, stacklevel: int = 4) -> None:
    """Warn that ``old`` (a name as the caller wrote it) is deprecated in favour of ``new``; the
    warning names the line that called the function calling this one (``stacklevel`` 4)."""
    warnings.warn(
        f"{old} is deprecated and will be removed in the next release: use {new}", DeprecationWarning, stacklevel=stacklevel
    )


def module_getattr(module: str, renames: dict[str, str], namespace: dict[str, Any]) -> Callable[[str], Any]:
    """A module ``__getattr__`` that serves each old name of ``renames`` (old -> new) as the new
    one, with a warning; other unknown names raise ``AttributeError`` as usual."""

    def __getattr__(name: str) -> Any:
        if name in renames:
            new = renames[name]
            warn_renamed(f"{module}.{name}", f"{module}.{new}", stacklevel=3)
            return namespace[new]
        raise AttributeError(f"module {module!r} has no attribute {name!r}")

    return __getattr__
