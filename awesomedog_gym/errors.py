"""Bad input, told apart from bugs: what the CLI answers with one line and exit code 2.

:class:`UsageError` is what argument and keyword validation raises (an env keyword out of range,
a CLI flag that names nothing). :func:`usage_message` decides what the ``awesomedog`` command line
reports as one line instead of a traceback:

- a :class:`UsageError`;
- any other ``ValueError`` raised by a ``raise`` statement in this package's own code
  (``awesomedog_gym.*``: :class:`~awesomedog_gym.track.TrackError`, the model-file errors,
  config and keyword validation): the package raises ``ValueError`` only with a message
  written for the caller;
- an ``OSError`` about a named file (missing, not writable, a directory).

Everything else, including a ``ValueError`` raised inside numpy, MuJoCo or torch, is a bug
(or a check missing here) and keeps its traceback.

:func:`check_number` and :func:`check_pair` are the keyword checks the envs share: they refuse
NaN, infinities, non-numbers and values below a minimum with one message naming the keyword.
"""

from __future__ import annotations

import dis
import math
import numbers
from types import TracebackType
from typing import Any

PACKAGE = "awesomedog_gym"
_RAISE = dis.opmap["RAISE_VARARGS"]


class UsageError(ValueError):
    """Bad input a user can fix (an argument, a keyword, a file); the message names it."""


def _raised_in_package(tb: TracebackType | None) -> bool:
    """Whether the exception of ``tb`` came from a ``raise`` statement in this package's code (its
    innermost frame is an ``awesomedog_gym`` module, stopped at a ``RAISE_VARARGS`` instruction), not
    from a call into C there (``np.zeros(-1)``, ``int(nan)``: a bug or a missing check)."""
    if tb is None:
        return False
    while tb.tb_next is not None:
        tb = tb.tb_next
    module = str(tb.tb_frame.f_globals.get("__name__", ""))
    if not (module == PACKAGE or module.startswith(PACKAGE + ".")):
        return False
    code = tb.tb_frame.f_code.co_code
    return 0 <= tb.tb_lasti < len(code) and code[tb.tb_lasti] == _RAISE


def usage_message(exc: BaseException) -> str | None:
    """The one-line message for ``exc`` if it is bad input (see the module docstring), else None."""
    if isinstance(exc, UsageError) or (isinstance(exc, ValueError) and _raised_in_package(exc.__traceback__)):
        return " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, OSError) and exc.filename is not None:
        return f"{exc.filename}: {exc.strerror or exc}"
    return None


def check_number(
    name: str,
    value: Any,
    minimum: float | None = None,
    *,
    above: bool = False,
    maximum: float | None = None,
    integer: bool = False,
) -> float:
    """``value`` as a float, or a :class:`UsageError` naming ``name``: it must be a finite real number
    (a bool is not one), ``>= minimum`` (``> minimum`` with ``above``), ``<= maximum``, and whole
    with ``integer``."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise UsageError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise UsageError(f"{name} must be a finite number, got {v}")
    if integer and v != int(v):
        raise UsageError(f"{name} must be a whole number, got {value!r}")
    if minimum is not None and (v <= minimum if above else v < minimum):
        raise UsageError(f"{name} must be {'>' if above else '>='} {minimum:g}, got {value!r}")
    if maximum is not None and v > maximum:
        raise UsageError(f"{name} must be <= {maximum:g}, got {value!r}")
    return v


def check_pair(name: str, value: Any, minimum: float | None = None) -> tuple[float, float]:
    """``value`` as two floats (each as :func:`check_number`), or a :class:`UsageError` naming ``name``."""
    try:
        items = tuple(value)
    except TypeError:
        raise UsageError(f"{name} must be a pair of numbers, got {value!r}") from None
    if len(items) != 2:
        raise UsageError(f"{name} must be a pair of numbers, got {value!r}")
    a, b = (check_number(f"{name}[{i}]", v, minimum) for i, v in enumerate(items))
    return a, b
