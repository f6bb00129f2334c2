"""The original stack's 7-state machine (stack.md section 6) with an explicit transition table.

World frame: x east, y north, metres; yaw in radians, 0 along +x,
counter-clockwise positive.

States and controller modes carry the original's names. ``TRANSITIONS`` maps
(state, condition) to a :class:`Transition`; it is the single source of truth
of the machine's behaviour. SET_YAW is entered with a target yaw and a pending
``next_state`` (the original's variable) that the table names in ``Transition.then``;
``(SET_YAW, YAW_REACHED)`` has ``to=None``: "continue with the pending next
state".

Per step the machine evaluates the conditions of its current state in
:class:`Condition` order (that order is the priority) and takes the first one
the table has an entry for; up to ``max_chain`` transitions are taken in one
step, so zero-length states (DOWN_STAIR with ``down_stair_distance=0``, a
SET_YAW already at its target) do not cost a control tick.

``climb_backwards=False`` uses ``TRANSITIONS_FORWARD_CLIMB`` (no turn-around:
UPSTAIR walks forwards with the raised amplitude, mode ``UPSTAIR_FORWARD``,
an addition to the original's 6 modes).

Detection: ``detection="original"`` counts detections of the original's occupancy rule
(``FsmInputs.obstacle_ahead``) and takes their kind from ``original_sequence`` by
order (the original: first = step, second = slope; later ones are ignored);
``detection="classify"`` uses ``FsmInputs.obstacle_kind`` (STEP / STAIR ->
climb, SLOPE -> slope). Detections count only in FOLLOW_PATH, when
``FsmInputs.detection_enabled`` (the original ran it only in the obstacle corridor)
and after ``detection_cooldown`` m of travel in FOLLOW_PATH (map 2 still shows
the step's top right after climbing it). ``detection="seed"`` and ``seed_sequence=`` are the
deprecated names of ``"original"`` and ``original_sequence=`` (warned about, for one release).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from enum import Enum, IntEnum
from typing import Literal

import numpy as np

from awesomedog_gym.angles import wrap_angle
from awesomedog_gym.experts.detection import ObstacleKind
from awesomedog_gym.experts.path_arc import arc_lengths
from awesomedog_gym.renamed import renamed_value, warn_renamed

DETECTIONS = ("original", "classify")


class State(IntEnum):
    """The original's states (the integer is what the original's waypoint carried in z)."""

    SET_YAW = 0
    END = 1
    INITIAL = 2
    FOLLOW_PATH = 3
    UPSTAIR = 4
    DOWN_STAIR = 5
    SLOPE = 6


class Mode(IntEnum):
    """Controller modes: the original's six, plus UPSTAIR_FORWARD (``climb_backwards=False``)."""

    DEFAULT = 0
    CLOCKWISE_TURN = 1
    COUNTERCLOCKWISE_TURN = 2
    UPSTAIR = 3
    SLOPE = 4
    STOP = 5
    UPSTAIR_FORWARD = 6


class Condition(Enum):
    """Transition conditions; declaration order = priority within a state."""

    NEAR_GOAL = "near_goal"  # distance to goal <= goal_radius
    YAW_REACHED = "yaw_reached"  # |wrap(target_yaw - yaw)| <= yaw_tolerance
    INITIAL_DONE = "initial_done"  # travelled >= initial_distance in INITIAL
    OBSTACLE_STEP = "obstacle_step"  # a step or stair detected ahead
    OBSTACLE_SLOPE = "obstacle_slope"  # a slope detected ahead
    PAST_OBSTACLE = "past_obstacle"  # UPSTAIR: travelled >= upstair_distance; SLOPE: >= slope_distance
    DOWN_DONE = "down_done"  # DOWN_STAIR: travelled >= down_stair_distance


class YawGoal(Enum):
    """How SET_YAW's target yaw is chosen when it is entered."""

    INITIAL = "initial"  # the configured initial heading
    FACE_AWAY = "face_away"  # the path's heading + pi (climb backwards)
    APPROACH = "approach"  # the heading saved when the obstacle was detected (turn back)


@dataclass(frozen=True)
class Transition:
    """Where a (state, condition) leads.

    ``to``: the new state; None only for SET_YAW's exit: the pending next state.
    ``then``: when ``to`` is SET_YAW, the state that follows the turn.
    ``yaw``: when ``to`` is SET_YAW, how its target yaw is chosen.
    """

    to: State | None
    then: State | None = None
    yaw: YawGoal | None = None


S, C = State, Condition

#: The machine's start: turn to the initial heading, then INITIAL.
START = Transition(S.SET_YAW, then=S.INITIAL, yaw=YawGoal.INITIAL)

#: The original's machine (climbing the step backwards).
TRANSITIONS: dict[tuple[State, Condition], Transition] = {
    (S.SET_YAW, C.YAW_REACHED): Transition(None),  # -> the pending next_state
    (S.INITIAL, C.INITIAL_DONE): Transition(S.FOLLOW_PATH),
    (S.FOLLOW_PATH, C.NEAR_GOAL): Transition(S.END),
    (S.FOLLOW_PATH, C.OBSTACLE_STEP): Transition(S.SET_YAW, then=S.UPSTAIR, yaw=YawGoal.FACE_AWAY),
    (S.FOLLOW_PATH, C.OBSTACLE_SLOPE): Transition(S.SLOPE),
    (S.UPSTAIR, C.PAST_OBSTACLE): Transition(S.DOWN_STAIR),
    (S.DOWN_STAIR, C.DOWN_DONE): Transition(S.SET_YAW, then=S.FOLLOW_PATH, yaw=YawGoal.APPROACH),
    (S.SLOPE, C.PAST_OBSTACLE): Transition(S.FOLLOW_PATH),
}

#: ``climb_backwards=False``: climb forwards, no turn-around, no DOWN_STAIR.
TRANSITIONS_FORWARD_CLIMB: dict[tuple[State, Condition], Transition] = {
    **{k: v for k, v in TRANSITIONS.items() if k[0] is not S.DOWN_STAIR},
    (S.FOLLOW_PATH, C.OBSTACLE_STEP): Transition(S.UPSTAIR),
    (S.UPSTAIR, C.PAST_OBSTACLE): Transition(S.FOLLOW_PATH),
}

del S, C


def turn_mode(yaw_error: float) -> Mode:
    """Turn-on-the-spot mode for a yaw error (target - current, rad): positive -> counter-clockwise."""
    return Mode.COUNTERCLOCKWISE_TURN if yaw_error > 0 else Mode.CLOCKWISE_TURN


def path_heading(path: np.ndarray | None, lookahead: float = 0.5) -> float | None:
    """Heading (rad) from the path's first point to its point ``lookahead`` m along it (None without a path)."""
    if path is None or len(path) < 2:
        return None
    p = np.asarray(path, dtype=float)
    arc = arc_lengths(p)
    k = int(min(np.searchsorted(arc, lookahead), len(p) - 1))
    d = p[k] - p[0]
    if not np.any(d):
        return None
    return float(math.atan2(d[1], d[0]))


@dataclass
class FsmInputs:
    """One step's inputs (world frame, m, rad).

    ``distance_to_goal``: m (None: never near). ``travelled``: m since entering
    the current state (None: the machine measures the straight-line distance
    from where it entered). ``past_obstacle``: override of the distance rule
    for leaving UPSTAIR / SLOPE (None: distance rule).
    """

    x: float
    y: float
    yaw: float
    path: np.ndarray | None = None
    obstacle_ahead: bool = False  # the original's rule (detection="original")
    obstacle_kind: ObstacleKind = ObstacleKind.NONE  # the classifier (detection="classify")
    distance_to_goal: float | None = None
    travelled: float | None = None
    past_obstacle: bool | None = None
    detection_enabled: bool = True


@dataclass
class FsmOutput:
    """One step's result.

    ``target_yaw``: SET_YAW's target (rad), else None. ``next_state``: SET_YAW's
    pending state. ``target_xy``: INITIAL's target (m): ``initial_distance + 0.5`` m from
    where INITIAL was entered along ``initial_yaw``; else None.
    ``transitions``: (from, condition, to) taken this step.
    """

    state: State
    mode: Mode
    target_yaw: float | None = None
    next_state: State | None = None
    target_xy: np.ndarray | None = None
    travelled: float = 0.0
    transitions: list[tuple[State, Condition, State]] = field(default_factory=list)


_STATE_MODES: dict[State, Mode] = {
    State.END: Mode.STOP,
    State.INITIAL: Mode.DEFAULT,
    State.FOLLOW_PATH: Mode.DEFAULT,
    State.UPSTAIR: Mode.UPSTAIR,
    State.DOWN_STAIR: Mode.UPSTAIR,
    State.SLOPE: Mode.SLOPE,
}


@dataclass(frozen=True)
class StateMachineConfig:
    """The state machine's settings (distances m, angles rad); one default each, the expert's.
    :data:`ORIGINAL_STATE_MACHINE` is the original's machine."""

    detection: Literal["original", "classify"] = "classify"
    """How a detection's kind is known: "original" by order (``original_sequence``: the original's
    first = step, second = slope), "classify" from ``FsmInputs.obstacle_kind`` (the height profile:
    a generated course has its obstacles in any order)."""
    climb_backwards: bool = False
    """The original's trick: turn round and climb the step backwards (UPSTAIR, then DOWN_STAIR and a
    turn back). False: climb forwards (UPSTAIR_FORWARD): the scripted trot climbs forwards."""
    yaw_tolerance: float = 0.05
    """rad: SET_YAW ends within this yaw error (the original's 0.05 rad)."""
    initial_distance: float = 0.3
    """m: INITIAL's straight walk before FOLLOW_PATH (the original's short walk forward, 0.3 m)."""
    upstair_distance: float = 2.0
    """m: the most UPSTAIR lasts, measured from where detection fired (about 0.55 m before the
    obstacle): the approach, the original course's 1.2 m step and stair, and the trunk past
    their far edge (a course's length, not the robot's: the climb exit test, map 2 clear, usually
    ends the climb sooner)."""
    down_stair_distance: float = 0.0
    """m: DOWN_STAIR's walk (backwards climbing only; 0: it only turns back, as the original)."""
    slope_distance: float = 1.6
    """m: the most SLOPE lasts, from where detection fired: the approach (about 0.55 m) and the
    original course's 1.0 m hump (the original's 1.2 m counted from the ramp's foot)."""
    goal_radius: float = 0.3
    """m: FOLLOW_PATH ends (END) this close to the goal: the original's reached radius (0.3 m)."""
    detection_cooldown: float = 0.0
    """m of FOLLOW_PATH travel before a detection counts (map 2 still shows a climbed block's top);
    0: detection looks ``ExpertConfig.behaviour.detector.offset`` m ahead on the path, beyond the
    block just climbed, so no cooldown is needed (a cooldown would miss obstacles close together)."""
    original_sequence: tuple[ObstacleKind, ...] = (ObstacleKind.STEP, ObstacleKind.SLOPE)
    """``detection="original"``: the kinds of the first, second, ... detection (the original's
    course: the step, then the slope; later detections are ignored). Names allowed (``["STEP"]``)."""
    max_chain: int = 4
    """Transitions taken in one step at most, so zero-length states cost no control tick (4: the
    longest chain, DOWN_STAIR -> SET_YAW -> FOLLOW_PATH -> ..., has 3)."""

    def __post_init__(self) -> None:
        detection = renamed_value(self.detection, "detection", stacklevel=5)
        if detection not in DETECTIONS:
            raise ValueError(f"detection must be 'original' or 'classify', got {detection!r}")
        object.__setattr__(self, "detection", detection)
        # kinds by enum or by name (a JSON config gives names: ["STEP", "SLOPE"])
        object.__setattr__(
            self,
            "original_sequence",
            tuple(ObstacleKind[k] if isinstance(k, str) else ObstacleKind(k) for k in self.original_sequence),
        )
        if int(self.max_chain) != self.max_chain or self.max_chain < 1:
            raise ValueError(f"max_chain must be a positive integer, got {self.max_chain!r}")


#: The original's machine (stack.md section 6): kinds by order, climbing the step backwards, 1.2 m
#: of SLOPE; its UPSTAIR ran "until past the step" (1.0 m here) with a 0.5 m detection cooldown.
ORIGINAL_STATE_MACHINE = StateMachineConfig(
    detection="original", climb_backwards=True, upstair_distance=1.0, slope_distance=1.2, detection_cooldown=0.5
)


class StateMachine:
    """The original's state machine; see the module docstring.

    ``config``: a :class:`StateMachineConfig` (None: its defaults, the expert's); keyword arguments
    replace some of its fields (``StateMachine(ORIGINAL_STATE_MACHINE, max_chain=1)``).
    ``initial_yaw``: rad, the heading SET_YAW turns to at the start (the spawn's; the course's
    faces north). Distances in metres, angles in radians (world yaw).
    """

    def __init__(
        self,
        config: StateMachineConfig | None = None,
        initial_yaw: float = math.pi / 2,
        seed_sequence: tuple[ObstacleKind, ...] | None = None,  # deprecated name of original_sequence
        **overrides,
    ) -> None:
        if seed_sequence is not None:
            warn_renamed("StateMachine(seed_sequence=...)", "StateMachine(original_sequence=...)")
            overrides["original_sequence"] = seed_sequence
        config = config if config is not None else StateMachineConfig()
        if overrides:
            config = replace(config, **overrides)
        self.config = config
        self.detection = config.detection
        self.climb_backwards = config.climb_backwards
        self.transitions = TRANSITIONS if config.climb_backwards else TRANSITIONS_FORWARD_CLIMB
        self.initial_yaw = float(initial_yaw)
        self.yaw_tolerance = float(config.yaw_tolerance)
        self.initial_distance = float(config.initial_distance)
        self.upstair_distance = float(config.upstair_distance)
        self.down_stair_distance = float(config.down_stair_distance)
        self.slope_distance = float(config.slope_distance)
        self.goal_radius = float(config.goal_radius)
        self.detection_cooldown = float(config.detection_cooldown)
        self.original_sequence = config.original_sequence
        self.max_chain = int(config.max_chain)
        self.reset()

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Back to the start: SET_YAW to the initial heading, then INITIAL (entered on the next step's pose)."""
        self.state: State = State.SET_YAW
        self.next_state: State | None = None
        self.target_yaw: float | None = None
        self.approach_yaw: float | None = None
        self.detections = 0
        self._entry_xy: np.ndarray | None = None
        self._entry_yaw: float = 0.0
        self._pending_start = True

    def force(
        self,
        state: State,
        x: float,
        y: float,
        yaw: float,
        next_state: State | None = None,
        target_yaw: float | None = None,
    ) -> None:
        """Put the machine into ``state`` as if it had just entered it at pose (x, y, yaw) (tests, resuming).

        SET_YAW needs ``next_state`` and ``target_yaw``.
        """
        if state is State.SET_YAW and (next_state is None or target_yaw is None):
            raise ValueError("SET_YAW needs next_state and target_yaw")
        self._pending_start = False
        self.state = state
        self.next_state = next_state if state is State.SET_YAW else None
        self.target_yaw = wrap_angle(target_yaw) if state is State.SET_YAW and target_yaw is not None else None
        self._entry_xy = np.array([x, y], dtype=float)
        self._entry_yaw = float(yaw)

    def _enter(self, tr: Transition, inp: FsmInputs) -> State:
        to = tr.to if tr.to is not None else self.next_state
        if to is None:
            raise RuntimeError("SET_YAW left without a pending next state")
        if to is State.SET_YAW:
            if tr.then is None or tr.yaw is None:
                raise ValueError(f"transition into SET_YAW needs 'then' and 'yaw': {tr}")
            self.next_state = tr.then
            self.target_yaw = self._yaw_for(tr.yaw, inp)
        else:
            self.next_state = None
            self.target_yaw = None
        self.state = to
        self._entry_xy = np.array([inp.x, inp.y], dtype=float)
        self._entry_yaw = float(inp.yaw)
        return to

    def _yaw_for(self, goal: YawGoal, inp: FsmInputs) -> float:
        if goal is YawGoal.INITIAL:
            return wrap_angle(self.initial_yaw)
        heading = path_heading(inp.path)
        heading = float(inp.yaw) if heading is None else heading
        if goal is YawGoal.FACE_AWAY:
            self.approach_yaw = heading
            return wrap_angle(heading + math.pi)
        if goal is YawGoal.APPROACH:
            return wrap_angle(self.approach_yaw if self.approach_yaw is not None else heading)
        raise ValueError(goal)

    def distance_in_state(self, inp: FsmInputs) -> float:
        """Metres travelled since the current state was entered: ``inp.travelled`` when the caller
        measures it (odometry), else the straight-line distance from the entry point (world frame)."""
        if inp.travelled is not None:
            return float(inp.travelled)
        if self._entry_xy is None:
            return 0.0
        return float(math.hypot(inp.x - self._entry_xy[0], inp.y - self._entry_xy[1]))

    # ------------------------------------------------------------- conditions
    def _detected_kind(self, inp: FsmInputs) -> ObstacleKind:
        if self.detection == "original":
            if not inp.obstacle_ahead or self.detections >= len(self.original_sequence):
                return ObstacleKind.NONE
            return self.original_sequence[self.detections]
        return inp.obstacle_kind

    def conditions(self, inp: FsmInputs, travelled: float) -> set[Condition]:
        """Conditions true for the current state and these inputs."""
        st = self.state
        out: set[Condition] = set()
        if inp.distance_to_goal is not None and inp.distance_to_goal <= self.goal_radius:
            out.add(Condition.NEAR_GOAL)
        if st is State.SET_YAW and self.target_yaw is not None:
            if abs(wrap_angle(self.target_yaw - inp.yaw)) <= self.yaw_tolerance:
                out.add(Condition.YAW_REACHED)
        if st is State.INITIAL and travelled >= self.initial_distance:
            out.add(Condition.INITIAL_DONE)
        if st is State.FOLLOW_PATH and inp.detection_enabled and travelled >= self.detection_cooldown:
            kind = self._detected_kind(inp)
            if kind in (ObstacleKind.STEP, ObstacleKind.STAIR):
                out.add(Condition.OBSTACLE_STEP)
            elif kind is ObstacleKind.SLOPE:
                out.add(Condition.OBSTACLE_SLOPE)
        if st in (State.UPSTAIR, State.SLOPE):
            if inp.past_obstacle is not None:
                past = bool(inp.past_obstacle)
            else:
                past = travelled >= (self.upstair_distance if st is State.UPSTAIR else self.slope_distance)
            if past:
                out.add(Condition.PAST_OBSTACLE)
        if st is State.DOWN_STAIR and travelled >= self.down_stair_distance:
            out.add(Condition.DOWN_DONE)
        return out

    # ------------------------------------------------------------------- step
    def step(self, inp: FsmInputs) -> FsmOutput:
        """Advance the machine by one control tick."""
        taken: list[tuple[State, Condition, State]] = []
        if self._pending_start:
            self._pending_start = False
            self._enter(START, inp)
        for _ in range(self.max_chain):
            travelled = self.distance_in_state(inp)
            conds = self.conditions(inp, travelled)
            # The first condition (in Condition's order) with a transition from here; none true on most ticks.
            tr_cond = next((c for c in Condition if c in conds and (self.state, c) in self.transitions), None) if conds else None
            if tr_cond is None:
                break
            before = self.state
            if tr_cond in (Condition.OBSTACLE_STEP, Condition.OBSTACLE_SLOPE):
                self.detections += 1
            after = self._enter(self.transitions[(before, tr_cond)], inp)
            if inp.travelled is not None:  # it measured the old state: the new one starts at 0 (entry pose)
                inp = replace(inp, travelled=None)
            taken.append((before, tr_cond, after))
        return self._output(inp, taken)

    def _output(self, inp: FsmInputs, taken: list[tuple[State, Condition, State]]) -> FsmOutput:
        st = self.state
        travelled = self.distance_in_state(inp)
        target_xy = None
        if st is State.SET_YAW:
            assert self.target_yaw is not None
            mode = turn_mode(wrap_angle(self.target_yaw - inp.yaw))
        elif st is State.FOLLOW_PATH and (inp.path is None or len(inp.path) == 0):
            mode = Mode.STOP  # no path: hold still until the planner has one
        elif st in (State.UPSTAIR, State.DOWN_STAIR) and not self.climb_backwards:
            mode = Mode.UPSTAIR_FORWARD
        else:
            mode = _STATE_MODES[st]
        if st is State.INITIAL:
            h = self.initial_yaw  # the heading SET_YAW turned to
            assert self._entry_xy is not None
            target_xy = self._entry_xy + (self.initial_distance + 0.5) * np.array([math.cos(h), math.sin(h)])
        return FsmOutput(
            state=st,
            mode=mode,
            target_yaw=self.target_yaw if st is State.SET_YAW else None,
            next_state=self.next_state if st is State.SET_YAW else None,
            target_xy=target_xy,
            travelled=travelled,
            transitions=taken,
        )
