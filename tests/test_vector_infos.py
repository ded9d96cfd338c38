"""The vector step's infos: fresh arrays each time, the per-robot entries, contact tallies by kind."""

from __future__ import annotations

import numpy as np

from swarmpqa import vector_env
from swarmpqa.vector_infos import PER_ROBOT, count_contacts, fresh_infos


def test_fresh_infos_are_new_empty_arrays_of_the_documented_shapes():
    steps = np.array([3, 5])
    a, b = fresh_infos(2, 4, 5, 11, steps, metrics=True), fresh_infos(2, 4, 5, 11, steps, metrics=False)
    assert "period_metrics" in a and "period_metrics" not in b
    for k in PER_ROBOT:
        assert a[k].shape[:2] == (2, 4) and a[k] is not b[k]
    assert a["reward_terms"].shape == (2, 4, 5) and a["final_obs"].shape == (2, 4, 11)
    assert np.isnan(a["period_min_separation"]).all() and not a["alive"].any() and not a["_final_obs"].any()
    a["episode_steps"][0] = 99
    assert steps[0] == 3  # a copy


def test_contacts_count_only_robots_that_acted_by_partner_kind():
    out = np.zeros((2, 3, 3), np.int64)
    alive = np.array([True, True, False, True, False, True])
    pairs = np.array([[0, 1], [0, 2], [0, 2], [2, 3], [5, 3], [4, 1]])  # (slot, kind)
    count_contacts(pairs, out, alive)
    want = np.zeros((2, 3, 3), np.int64)
    want[0, 0] = [1, 2, 0]
    want[1, 2] = [0, 0, 1]
    np.testing.assert_array_equal(out, want)


def test_every_per_robot_entry_is_what_a_step_returns():
    venv = vector_env(2, 3, autoreset=False, obstacle_density=0.1)
    venv.reset(seed=4)
    *_, infos = venv.step(np.zeros((2, 3), np.int64))
    for k in PER_ROBOT:
        assert infos[k].shape[:2] == (2, 3)
    assert infos["alive"].all()
