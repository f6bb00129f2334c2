"""Argument checking for the ``awesomedog`` command line: bad input is one line on stderr, exit code 2.

:class:`OneLineParser` is argparse with its errors shortened to one line
(``awesomedog evaluate: argument --episodes: must be a whole number >= 1, got '0' (see awesomedog evaluate --help)``);
the ``type=`` functions here refuse meaningless values while the arguments are parsed, before
any model is built; :func:`report_usage_error`, the one handler ``main`` calls, turns a bad-input
exception raised while a verb runs (:func:`awesomedog_gym.errors.usage_message`) into the same kind of line.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

from awesomedog_gym.errors import usage_message


class OneLineParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose errors are one line on stderr (exit code 2); its subparsers are one too."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: {message} (see {self.prog} --help)\n")


def report_usage_error(prog: str, exc: BaseException) -> int | None:
    """If ``exc`` is bad input (:func:`~awesomedog_gym.errors.usage_message`): print it as ``<prog>: <message>``
    on stderr and return the exit code 2; else None (a bug, for the caller to re-raise)."""
    message = usage_message(exc)
    if message is None:
        return None
    print(f"{prog}: {message}", file=sys.stderr)
    return 2


def number(minimum: float | None = None, *, above: bool = False, whole: bool = False) -> Callable[[str], Any]:
    """An argparse ``type``: a finite float (an int with ``whole``) ``>= minimum`` (``> minimum`` with ``above``)."""
    kind = "whole number" if whole else "finite number"
    bound = "" if minimum is None else f" {'>' if above else '>='} {minimum:g}"

    def parse(text: str) -> Any:
        try:
            value = int(text) if whole else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be a {kind}{bound}, got {text!r}") from None
        if not math.isfinite(value) or (minimum is not None and (value <= minimum if above else value < minimum)):
            raise argparse.ArgumentTypeError(f"must be a {kind}{bound}, got {text!r}")
        return value

    parse.__name__ = kind.replace(" ", "_")
    return parse


SEED = number(0, whole=True)  # numpy takes random seeds >= 0 (also indices: >= 0)
COUNT = number(1, whole=True)  # episodes, steps, envs, threads
COUNT_OR_ZERO = number(0, whole=True)  # allowances that may be none (extra falls)
NON_NEGATIVE = number(0)  # seconds, metres, noise rates: finite and >= 0


def _writable_ancestor(path: Path) -> None:
    """Refuse ``path`` unless its nearest existing ancestor is a directory this process may write in."""
    parent = path.absolute().parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"cannot create {path}: {parent} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"cannot write {path}: {parent} is not writable")


def output_file(text: str) -> str:
    """An argparse ``type``: a file path that can be written (not a directory; its folder exists or can be made)."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a directory, not a file")
    _writable_ancestor(path)
    return text


def output_dir(text: str) -> str:
    """An argparse ``type``: a directory that exists or can be made (not an existing file)."""
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a file, not a directory")
    if not path.exists():
        _writable_ancestor(path)
    elif not os.access(path, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"cannot write in {text}: it is not writable")
    return text


def existing_dir(text: str) -> str:
    """An argparse ``type``: a directory that exists."""
    if not Path(text).is_dir():
        raise argparse.ArgumentTypeError(f"directory {text} does not exist")
    return text
