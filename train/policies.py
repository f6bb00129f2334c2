"""Policies from a spec string: the one factory behind ``awesomedog evaluate``, ``compare`` and suite evaluation.

Specs on the parkour envs (Parkour-v0, ParkourJoint-v0):

- ``expert``: the classical stack (:class:`~awesomedog_gym.experts.expert_policy.ExpertPolicy`);
- ``expert:gait=PATH[,fallback=FIELD[+FIELD]]``: the expert driving a learned or residual gait saved
  at PATH (on Parkour-v0 the env's gait walks the dog, on ParkourJoint-v0 the expert drives it);
- ``scripted``: a constant forward command (speed 1, turn 0, amplitude 1) on Parkour-v0, a reference
  that needs no planner (it reads no observation: :func:`make_env_and_policy` builds its env without
  the depth camera unless ``env_kwargs`` ask for one);
- a path: a saved stable-baselines3 model (``.zip`` optional), checked against the env's spaces;
- the name of an agent shipped in the package (:mod:`awesomedog_gym.train.shipped`, e.g. ``ppo-scan``):
  that agent's model file.

A model trained on the parkour (``awesomedog train parkour``) records the observation keywords it was
trained with (``observation_kwargs`` in its metadata: depth image size, ``observe_scan``):
:func:`make_env_and_policy` builds its env with them, and it reads only the observation keys it was
trained on (:func:`awesomedog_gym.train.loading.load_sb3_policy`).

:func:`build_policy` turns a spec into a policy for an env that exists; :func:`make_env_and_policy`
builds the env the policy needs (the expert's camera, the gait in the env) and the policy. Any bad
spec raises one ``ValueError`` naming it: unknown spec, missing file, a file that is not a model.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from awesomedog_gym.json_object import parse_json_object

#: What a policy spec may be, for error messages and help texts.
SPEC_FORMS = (
    "'expert', 'expert:gait=PATH[,fallback=FIELD[+FIELD]]', 'scripted', the path of a saved SB3 model "
    "or the name of a shipped agent"
)
#: The parkour env whose gait walks the dog (commands in, a gait object inside the env).
COMMAND_ENV_ID = "AwesomeDog/Parkour-v0"
#: ``scripted``: full speed straight ahead at the trot's normal amplitude (Parkour-v0's command units).
SCRIPTED_COMMAND = (1.0, 0.0, 1.0)


@dataclass(frozen=True)
class PolicySpec:
    """A parsed spec: ``kind`` is ``expert``, ``scripted`` or ``model``; ``path`` the model file
    (``model``) or the expert's gait file; ``gait_fallback`` comma-separated command fields."""

    kind: str
    path: str | None = None
    gait_fallback: str = ""

    @classmethod
    def parse(cls, spec: str) -> "PolicySpec":
        if spec in ("expert", "scripted"):
            return cls(spec)
        if spec.startswith("expert:"):
            opts = dict(part.split("=", 1) for part in spec[len("expert:") :].split(",") if "=" in part)
            if "gait" not in opts or set(opts) - {"gait", "fallback"}:
                raise ValueError(f"policy {spec!r}: expected expert:gait=PATH[,fallback=FIELD[+FIELD]]")
            return cls("expert", opts["gait"], opts.get("fallback", "").replace("+", ","))
        from awesomedog_gym.train.shipped import describe_shipped, shipped_agent_path

        shipped = shipped_agent_path(spec)
        if shipped is not None and not Path(spec).exists():
            return cls("model", str(shipped))
        if _is_model_path(spec):
            return cls("model", spec)
        raise ValueError(f"policy {spec!r} is not {SPEC_FORMS} (no such file; shipped agents: {describe_shipped()})")


def _is_model_path(spec: str) -> bool:
    p = Path(spec)
    return p.exists() or p.with_name(p.name + ".zip").exists() or spec.endswith(".zip") or "/" in spec


def model_env_kwargs(spec: str) -> dict[str, Any]:
    """The env keywords that decide the observation of the model ``spec`` names (its metadata's
    ``observation_kwargs``, e.g. ``{"depth": [32, 24], "depth_every": 1, "observe_scan": false}``);
    ``{}`` for another spec or a model without them."""
    parsed = PolicySpec.parse(spec)
    if parsed.kind != "model":
        return {}
    from awesomedog_gym.train.metadata import read_metadata

    meta = read_metadata(parsed.path) or {}
    kw = dict(meta.get("observation_kwargs") or {})
    if isinstance(kw.get("depth"), list):
        kw["depth"] = tuple(kw["depth"])
    return kw


def check_policy_spec(spec: str) -> PolicySpec:
    """Parse ``spec`` and check that the files it names are model archives, without loading a model
    (so a run can refuse it before it builds anything); a ``ValueError`` names the problem."""
    from awesomedog_gym.train.metadata import read_metadata

    parsed = PolicySpec.parse(spec)
    if parsed.path is not None:
        read_metadata(parsed.path)  # a ModelFileError names a missing file or one that is not an SB3 archive
    return parsed


class ConstantCommand:
    """A policy that sends one fixed action (the ``scripted`` spec on Parkour-v0)."""

    def __init__(self, command: Any) -> None:
        self.command = np.asarray(command, dtype=np.float32)

    def reset(self) -> None:
        pass

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        return self.command.copy(), state


def expert_config(overrides: str | dict[str, Any] | None = None) -> Any:
    """The expert's configuration: defaults, with field overrides on top (a dict, or a JSON object
    as given to ``--expert-config``); a ``ValueError`` names a bad field or bad JSON."""
    from awesomedog_gym.experts.expert_policy import ExpertConfig

    if overrides is None:
        return ExpertConfig()
    if isinstance(overrides, str):
        overrides = parse_json_object(overrides, "--expert-config")
    return ExpertConfig().with_overrides(overrides)


def build_policy(spec: str, env: Any, gait: Any = None, expert_config: Any = None) -> Any:
    """The policy ``spec`` names, for ``env`` (built already).

    ``gait``: a gait object the expert drives (the joint-action envs; on Parkour-v0 the gait belongs
    to the env); ``expert_config``: an ExpertConfig (None: the defaults). An ``expert:gait=PATH`` spec
    needs the env built with its gait: use :func:`make_env_and_policy`.
    """
    parsed = PolicySpec.parse(spec)
    if parsed.kind != "expert" and (gait is not None or expert_config is not None):
        raise ValueError(f"policy {spec!r}: a gait and an expert config go with the expert")
    if parsed.kind == "expert":
        if parsed.path is not None:
            raise ValueError(
                f"policy {spec!r}: its gait walks inside the env, which must be built with it "
                "(make_env_and_policy; on the command line: --policy expert --gait PATH)"
            )
        from awesomedog_gym.experts.expert_policy import ExpertPolicy

        return ExpertPolicy.for_env(env, gait=gait, config=expert_config)
    if parsed.kind == "scripted":
        if env.action_space.shape != (len(SCRIPTED_COMMAND),):
            raise ValueError(
                f"policy 'scripted' needs the command interface ({COMMAND_ENV_ID}), this env takes "
                f"actions of shape {env.action_space.shape}"
            )
        return ConstantCommand(SCRIPTED_COMMAND)
    from awesomedog_gym.train.loading import load_sb3_policy

    return load_sb3_policy(parsed.path, env)


def make_env_and_policy(
    spec: str,
    env_id: str = COMMAND_ENV_ID,
    env_kwargs: dict[str, Any] | None = None,
    gait: Any = None,
    gait_fallback: str = "",
    expert_config: Any = None,
    max_steps: int | None = None,
) -> tuple[Any, Any]:
    """The env (built for this policy) and the policy.

    The expert gets the camera it is tuned for (``ExpertPolicy.env_kwargs``, under ``env_kwargs``);
    its gait (``gait``: a gait object or a saved model's path, with ``gait_fallback`` command fields;
    or the spec's ``expert:gait=PATH,fallback=...``) goes to the env on Parkour-v0 and to the expert on
    ParkourJoint-v0; ``scripted`` gets ``depth=False`` under ``env_kwargs``. ``max_steps``: cap each
    episode (gymnasium's ``max_episode_steps``).
    """
    import gymnasium as gym

    import awesomedog_gym  # noqa: F401  (registers the envs)

    parsed = PolicySpec.parse(spec)
    kw = dict(env_kwargs or {})
    limit = {"max_episode_steps": int(max_steps)} if max_steps else {}
    if parsed.kind != "expert":
        if gait is not None or gait_fallback or expert_config is not None:
            raise ValueError(f"policy {spec!r}: a gait, a gait fallback and an expert config go with the expert")
        if parsed.kind == "scripted":
            kw = {"depth": False, **kw}  # it reads no observation: no depth image to render
        kw = {**kw, **model_env_kwargs(spec)}  # a parkour model's camera and scan: what it was trained to read
        env = gym.make(env_id, **kw, **limit)
        return env, build_policy(spec, env)
    if parsed.path is not None:
        if gait is not None:
            raise ValueError(f"policy {spec!r} names its gait; give no second one")
        gait, gait_fallback = parsed.path, parsed.gait_fallback
    elif gait_fallback and gait is None:
        raise ValueError("a gait fallback goes with a gait")
    from awesomedog_gym.experts.expert_policy import ExpertPolicy

    kw = {**ExpertPolicy.env_kwargs(expert_config), **kw}
    if isinstance(gait, (str, Path)):
        from awesomedog_gym.train.gaits import load_gait

        gait = load_gait(gait, fallback=gait_fallback)  # a clear error before anything is built
    if gait is None:
        env = gym.make(env_id, **kw, **limit)
        return env, build_policy("expert", env, expert_config=expert_config)
    env = gym.make(env_id, **kw, **limit) if env_id != COMMAND_ENV_ID else None
    if env is None or env.unwrapped.action_kind == "command":
        env = gym.make(env_id, **kw, gait=gait, **limit)  # the env's gait walks the dog
        return env, build_policy("expert", env, expert_config=expert_config)
    return env, build_policy("expert", env, gait=gait, expert_config=expert_config)
