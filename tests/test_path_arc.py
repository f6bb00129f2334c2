"""The path's arc lengths: kept for read-only paths, never stale."""

import numpy as np

from awesomedog_gym.experts.path_arc import arc_lengths


def _direct(path):
    return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])


def test_arc_lengths_of_alternating_read_only_paths_are_each_their_own():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(40, 2)), rng.normal(size=(40, 2))
    for p in (a, b):
        p.setflags(write=False)
    for p in (a, b, a, b[:30], a.reshape(-1, 2)):
        assert np.array_equal(arc_lengths(p), _direct(p))
    assert np.array_equal(arc_lengths(a, 7), _direct(a[7:]))  # from a later point: the same values as its own


def test_a_writable_path_changed_in_place_is_measured_again():
    path = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    assert arc_lengths(path)[-1] == 2.0
    path[2] = (1.0, 3.0)
    assert arc_lengths(path)[-1] == 4.0
