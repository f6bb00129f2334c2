"""ScriptedGaitBatch gives, row for row and bit for bit, the targets of ScriptedGait on the same
commands and states, for any subset of its gaits and across resets of one of them."""

import gymnasium as gym
import numpy as np

import awesomedog_gym  # noqa: F401
from awesomedog_gym.gait import ScriptedGait, ScriptedGaitConfig
from awesomedog_gym.gait_batch import ScriptedGaitBatch


def _episode(seed: int, steps: int, track: str = "course"):
    """(command, state, the env's joint targets) per step of a Parkour-v0 episode under random commands
    that change every 8 steps (raised amplitudes, turns on the spot, standstills and backwards walks)."""
    env = gym.make("AwesomeDog/Parkour-v0", depth=False, track=track, start_jitter=(0.3, 0.5))
    u = env.unwrapped
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = []
    for k in range(steps):
        if k % 8 == 0:
            command = rng.uniform(u.action_space.low, u.action_space.high)
            if rng.uniform() < 0.2:
                command[:2] = 0.0  # standstill
        state = u._state
        _, _, terminated, truncated, _ = env.step(command)
        out.append((u._validate(command), state, u.data.ctrl.copy()))
        if terminated or truncated:
            break
    return out


def test_batch_rows_are_the_scalar_gaits_bit_for_bit():
    episodes = [_episode(seed, 90) for seed in range(4)] + [_episode(9, 40)]  # the last: a second episode of dog 1
    for e in episodes:
        assert len(e) >= 40  # long enough to cover swing, stance, searches and speed changes
    batch = ScriptedGaitBatch(4)
    late = 25  # dog 3 joins late: until then the batch steps a subset
    t = [0, 0, 0, 0]
    source = [0, 1, 2, 3]
    checked = 0
    for k in range(85):
        if k == 40:  # dog 1 starts its second episode
            batch.reset(1)
            source[1], t[1] = 4, 0
        active = [i for i in range(4) if not (i == 3 and k < late) and t[i] < len(episodes[source[i]])]
        rows = [episodes[source[i]][t[i]] for i in active]
        got = batch.targets(active, np.array([r[0] for r in rows]), [r[1] for r in rows])
        np.testing.assert_array_equal(got, np.array([r[2] for r in rows]), err_msg=f"step {k}")
        checked += len(active)
        for i in active:
            t[i] += 1
    assert checked > 300


def test_batch_of_a_configured_gait_matches_it():
    cfg = ScriptedGaitConfig(duty=0.5, step_height=0.06, kp_yaw=0.5)
    episode = _episode(3, 60)
    scalar, batch = ScriptedGait(cfg), ScriptedGaitBatch(2, cfg)
    for command, state, _ in episode:
        want = scalar.targets(command, state)
        got = batch.targets([0, 1], np.array([command, command]), [state, state])
        np.testing.assert_array_equal(got, np.array([want, want]))
