"""Learned and residual gaits as drop-in replacements for the scripted gait.

Both have the scripted gait's interface (:class:`awesomedog_gym.gait.Gait`)::

    gait = load_gait("runs/residual_ppo_s0/model.zip")   # LearnedGait or ResidualGait
    gait.reset()
    targets = gait.targets(command, state)             # (8,) joint targets, rad

so they plug in wherever a gait does: ``gym.make("AwesomeDog/Parkour-v0", gait=gait)``,
``ExpertPolicy(gait=...)``, :func:`awesomedog_gym.gait_sim.simulate`. Each call builds the
Walk-v0 observation (:func:`awesomedog_gym.envs.walk.build_observation`) from the
:class:`~awesomedog_gym.robot.RobotState`, the command (clipped like the scripted gait
clips it), the gait's own phase clock (one control step of 0.02 s per call, the training
env's phase period), its previous action and, for a model trained with
``observe_foot_contact=True``, the state's foot contacts, for one trained with
``observe_height_scan=True``, the state's height scan, for one trained with
``observe_yaw_rate_cycle=True``, the mean of the state's body yaw rate over its own last gait
period of calls, and runs the SB3 policy deterministically.
A gait that reads the height scan says so by its ``height_scan_pattern`` (None otherwise):
Parkour-v0 and :func:`~awesomedog_gym.gait_sim.simulate` then fill ``RobotState.height_scan``
from the track (:mod:`awesomedog_gym.height_scan`).

- :class:`LearnedGait` (``task="gait"``): ``targets = DEFAULT_POSE + action_scale * action``;
- :class:`ResidualGait` (``task="residual"``): a :class:`~awesomedog_gym.gait.ScriptedGait`
  built with the configuration stored at training time gives the base targets;
  ``targets = base + residual_scale * action``. With ``fallback`` (command fields, e.g.
  ``("amplitude",)``) it walks the scripted base alone (a zero residual) while the command's
  field is outside the range training drew it from (``command_ranges`` in the metadata; for
  models saved before it was stored, the training env's keywords or Walk-v0's defaults):
  the expert climbs the stair at amplitude 1.4 and a residual trained on 1.0-1.3 fell there.

Targets are clipped to the joint ranges. The model file must carry the metadata written
by ``awesomedog train`` (:mod:`awesomedog_gym.train.metadata`); a missing or corrupt file,
a model without that metadata, or a model whose observation layout differs from this
version's Walk-v0 raise :class:`~awesomedog_gym.train.metadata.ModelFileError` naming the
file and the mismatch. Everything is local: nothing is downloaded.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from awesomedog_gym.control import COMMAND_FIELDS, CONTROL_DT, clip_command
from awesomedog_gym.envs.walk import DEFAULT_ACTION_SCALE, DEFAULT_RESIDUAL_SCALE, command_ranges
from awesomedog_gym.envs.walk_observation import (
    PeriodMean,
    build_observation,
    gait_period_steps,
    observation_dim,
    observation_layout,
    observed_options,
)
from awesomedog_gym.height_scan import HeightScanPattern
from awesomedog_gym.robot import DEFAULT_POSE, RobotState
from awesomedog_gym.train.metadata import ModelFileError, describe_space, load_sb3_model

_JOINT_RANGE: tuple[np.ndarray, np.ndarray] | None = None


def joint_ranges() -> tuple[np.ndarray, np.ndarray]:
    """Actuator control ranges (rad) of the robot model, in actuator order."""
    global _JOINT_RANGE
    if _JOINT_RANGE is None:
        from awesomedog_gym.world import robot_spec

        model = robot_spec().compile()
        lo, hi = model.actuator_ctrlrange.T
        _JOINT_RANGE = (lo.copy(), hi.copy())
    return _JOINT_RANGE


class _PolicyGait:
    task = ""

    def __init__(self, model: Any, meta: dict[str, Any], path: Path | None = None) -> None:
        self.model = model
        self.meta = meta
        self.path = path
        self.residual = self.task == "residual"
        self.action_scale = float(meta.get("action_scale", DEFAULT_ACTION_SCALE))
        self.residual_scale = float(meta.get("residual_scale", DEFAULT_RESIDUAL_SCALE))
        self.phase_period = float(meta["phase_period"])  # the clock the policy was trained with (checked at load)
        self.dt = float(meta.get("dt", CONTROL_DT))
        options = observed_options(meta.get("observation_layout", []))
        self.foot_contact = options["observe_foot_contact"]
        self.height_scan = options["observe_height_scan"]
        self.height_scan_pattern: HeightScanPattern | None = HeightScanPattern() if self.height_scan else None
        self.yaw_rate_cycle = (
            PeriodMean(gait_period_steps(self.phase_period, self.dt))  # as Walk-v0 counts a period
            if options["observe_yaw_rate_cycle"]
            else None
        )
        self.low, self.high = joint_ranges()
        self._obs = np.zeros(observation_dim(self.residual, *options.values()), dtype=np.float32)
        self.reset()

    def reset(self) -> None:
        self.steps = 0
        self.prev_action = np.zeros(8, dtype=np.float32)
        self.last_action = self.prev_action
        if self.yaw_rate_cycle is not None:
            self.yaw_rate_cycle.reset()

    def _seen_yaw_rate_cycle(self, state: RobotState) -> float | None:
        """The period-mean yaw rate (rad/s) with this call's reading in, for models that observe it (None otherwise)."""
        return None if self.yaw_rate_cycle is None else self.yaw_rate_cycle.push(float(state.ang_vel[2]))

    def _phase(self) -> float:
        return ((self.steps + 1) * self.dt / self.phase_period) % 1.0

    def _act(self, obs: np.ndarray) -> np.ndarray:
        action, _ = self.model.predict(obs, deterministic=True)
        a = np.clip(np.asarray(action, dtype=np.float32).reshape(8), -1.0, 1.0)
        self.prev_action = a
        self.last_action = a
        self.steps += 1
        return a

    @classmethod
    def load(cls, path: str | Path, **kwargs: Any):
        """Load a gait saved by ``awesomedog train`` (errors name the file and the mismatch);
        ``kwargs`` go to the constructor (``fallback=`` for a :class:`ResidualGait`)."""
        model, meta, p = load_sb3_model(path)
        _check_gait_meta(p, model, meta, cls.task)
        return cls(model, meta, p, **kwargs)


class LearnedGait(_PolicyGait):
    """A gait learned from scratch: 8 joint-target offsets from DEFAULT_POSE (see the module docstring)."""

    task = "gait"

    def targets(self, command: np.ndarray, state: RobotState) -> np.ndarray:
        cmd = clip_command(command)
        obs = build_observation(
            state,
            cmd,
            self._phase(),
            self.prev_action,
            None,
            self._obs,
            self.foot_contact,
            self.height_scan,
            self._seen_yaw_rate_cycle(state),
        )
        a = self._act(obs)
        return np.clip(DEFAULT_POSE + self.action_scale * a, self.low, self.high)


class ResidualGait(_PolicyGait):
    """The scripted gait plus a learned residual (see the module docstring)."""

    task = "residual"

    def __init__(
        self, model: Any, meta: dict[str, Any], path: Path | None = None, base: Any = None, fallback: Sequence[str] | str = ()
    ) -> None:
        """``fallback``: the command fields (of ``COMMAND_FIELDS``; or one comma-separated string)
        outside whose training range the scripted base walks alone; empty (the default): the
        residual acts on every command."""
        self.base = base if base is not None else base_gait_from_meta(meta, path)
        self.command_ranges = training_command_ranges(meta, path)
        self.fallback = check_fallback(fallback)
        super().__init__(model, meta, path)

    def reset(self) -> None:
        super().reset()
        self.base.reset()
        self.fallback_steps = 0  # control steps since reset on the scripted base alone

    def covers(self, command: np.ndarray) -> bool:
        """Whether the residual acts on ``command`` (clipped like the gait clips it): every
        ``fallback`` field within the range training drew it from."""
        return self._covers_clipped(clip_command(command))

    def _covers_clipped(self, cmd: np.ndarray) -> bool:
        return all(
            self.command_ranges[f][0] - 1e-9 <= cmd[COMMAND_FIELDS.index(f)] <= self.command_ranges[f][1] + 1e-9
            for f in self.fallback
        )

    def targets(self, command: np.ndarray, state: RobotState) -> np.ndarray:
        base = np.asarray(self.base.targets(command, state), dtype=float)
        cmd = clip_command(command)
        seen_yaw_rate = self._seen_yaw_rate_cycle(state)  # the period mean runs on while the base walks alone
        if self.fallback and not self._covers_clipped(cmd):
            self.prev_action = self.last_action = np.zeros(8, dtype=np.float32)  # what was applied, as the policy sees it
            self.steps += 1
            self.fallback_steps += 1
            return np.clip(base, self.low, self.high)
        obs = build_observation(
            state, cmd, self._phase(), self.prev_action, base, self._obs, self.foot_contact, self.height_scan, seen_yaw_rate
        )
        a = self._act(obs)
        return np.clip(base + self.residual_scale * a, self.low, self.high)


def load_gait(path: str | Path, fallback: Sequence[str] | str = ()) -> LearnedGait | ResidualGait:
    """A :class:`LearnedGait` or :class:`ResidualGait`, whichever the saved model's metadata says it is;
    ``fallback`` as :class:`ResidualGait` (a learned gait has no scripted base to fall back to)."""
    model, meta, p = load_sb3_model(path)
    if meta is None:
        raise ModelFileError(
            f"model file {p} has no awesomedog gait metadata (saved by plain SB3, not by `awesomedog train`), "
            "so it cannot be used as a gait"
        )
    task = meta.get("task")
    classes = {"gait": LearnedGait, "residual": ResidualGait}
    if task not in classes:
        raise ModelFileError(f"model file {p} is a {task!r} model, not a gait (expected task 'gait' or 'residual')")
    _check_gait_meta(p, model, meta, task)
    fallback = check_fallback(fallback)
    if task == "gait":
        if fallback:
            raise ValueError(
                f"fallback {', '.join(fallback)} needs a residual gait; model file {p} is a gait learned from "
                "scratch, which has no scripted base to fall back to"
            )
        return LearnedGait(model, meta, p)
    return ResidualGait(model, meta, p, fallback=fallback)


def check_fallback(fallback: Sequence[str] | str) -> tuple[str, ...]:
    """``fallback`` as a tuple of command fields; a comma-separated string is split. Unknown
    fields raise ``ValueError`` naming them and the known ones."""
    fields = [f.strip() for f in fallback.split(",") if f.strip()] if isinstance(fallback, str) else list(fallback)
    bad = [f for f in fields if f not in COMMAND_FIELDS]
    if bad:
        raise ValueError(f"unknown fallback command field(s) {', '.join(map(repr, bad))}; known: {', '.join(COMMAND_FIELDS)}")
    return tuple(dict.fromkeys(fields))


def training_command_ranges(meta: dict[str, Any], path: Path | None = None) -> dict[str, tuple[float, float]]:
    """The (low, high) ranges training drew commands from, by field: the metadata's
    ``command_ranges``, else (models saved before it was stored) from its ``env_kwargs``."""
    stored = meta.get("command_ranges")
    if stored is None:
        return command_ranges(meta.get("env_kwargs", {}))
    try:
        ranges = {f: (float(stored[f][0]), float(stored[f][1])) for f in COMMAND_FIELDS}
    except (KeyError, IndexError, TypeError, ValueError) as e:
        raise ModelFileError(
            f"model file {path}: command_ranges {stored!r} is not a (low, high) per field of {', '.join(COMMAND_FIELDS)} ({e})"
        ) from e
    if any(not lo <= hi for lo, hi in ranges.values()):
        raise ModelFileError(f"model file {path}: command_ranges {stored!r} has a range with low > high")
    return ranges


def _check_gait_meta(path: Path, model: Any, meta: dict[str, Any] | None, task: str) -> None:
    if meta is None:
        raise ModelFileError(f"model file {path} has no awesomedog gait metadata (saved by plain SB3, not by `awesomedog train`)")
    if meta.get("task") != task:
        raise ModelFileError(
            f"model file {path} is a {meta.get('task')!r} model, not a {task!r} gait"
            + (" (use load_gait to pick the right class)" if meta.get("task") in ("gait", "residual") else "")
        )
    residual = task == "residual"
    period = meta.get("phase_period")
    if not (isinstance(period, (int, float)) and not isinstance(period, bool) and math.isfinite(period) and period > 0):
        raise ModelFileError(
            f"model file {path}: its metadata has no valid phase_period (the gait clock's period in s the "
            f"policy was trained with; got {period!r}), so its phase input cannot be rebuilt"
        )
    stored = [list(f) for f in meta.get("observation_layout", [])]
    options = observed_options(stored)
    scan = options["observe_height_scan"]
    expected = [list(f) for f in observation_layout(residual, *options.values())]
    if stored != expected:
        raise ModelFileError(
            f"model file {path}: observation layout {_layout_str(stored)} does not match this version's "
            f"Walk-v0 {task} layout {_layout_str(expected)}"
        )
    if scan:
        try:
            pattern = HeightScanPattern.from_dict(meta.get("height_scan_pattern"))
        except (TypeError, ValueError) as e:
            raise ModelFileError(
                f"model file {path}: the model reads a height scan but its stored pattern is unreadable ({e})"
            ) from e
        if pattern != HeightScanPattern():
            raise ModelFileError(
                f"model file {path}: height scan pattern {pattern.to_dict()} differs from this version's "
                f"{HeightScanPattern().to_dict()}"
            )
    n = sum(f[1] for f in expected)
    shape = getattr(model.observation_space, "shape", None)
    if shape != (n,):
        raise ModelFileError(
            f"model file {path}: the policy takes observations {describe_space(model.observation_space)}, "
            f"but a {task} gait builds Box({n},)"
        )
    ashape = getattr(model.action_space, "shape", None)
    if ashape != (8,):
        raise ModelFileError(f"model file {path}: the policy outputs {describe_space(model.action_space)}, a gait needs Box(8,)")


def _layout_str(layout: list) -> str:
    return "[" + ", ".join(f"{f[0]}:{f[1]}" for f in layout) + "]" if layout else "(none)"


def base_gait_from_meta(meta: dict[str, Any], path: Path | None = None) -> Any:
    """The ScriptedGait a residual was trained on, rebuilt from its stored configuration (warns when the gait changed)."""
    from awesomedog_gym.gait import ScriptedGait, ScriptedGaitConfig

    base = meta.get("base_gait", {"class": "ScriptedGait", "config": {}})
    if base.get("class") != "ScriptedGait":
        raise ModelFileError(f"model file {path}: unknown base gait {base.get('class')!r}")
    known = {f.name: f for f in dataclasses.fields(ScriptedGaitConfig)}
    cfg = {}
    for k, v in dict(base.get("config", {})).items():
        if k not in known:
            warnings.warn(f"model file {path}: base gait parameter {k!r} is unknown to this ScriptedGait; ignored", stacklevel=3)
            continue
        default = getattr(ScriptedGaitConfig(), k)
        cfg[k] = tuple(v) if isinstance(default, tuple) and isinstance(v, list) else v
    new = sorted(set(known) - set(base.get("config", {})))
    if new:
        warnings.warn(
            f"model file {path}: the scripted gait has parameters the residual was not trained with "
            f"({', '.join(new)}; their defaults are used): retrain the residual on this gait",
            stacklevel=3,
        )
    return ScriptedGait(**cfg)
