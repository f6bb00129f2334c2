"""Angles: radians, counter-clockwise positive (world yaw: 0 along +x)."""

from __future__ import annotations

import math


def wrap_angle(angle: float) -> float:
    """``angle`` (rad) in [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi
