"""The vector step's infos: fresh arrays each time, the per-robot entries, the step's rows scattered into them."""

from __future__ import annotations

import numpy as np

from swarmpqa import vector_env
from swarmpqa.vector_infos import PER_ROBOT, fresh_infos, live_actions, scatter_rows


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


def _scatter(slots, pairs, alive, in_space, E=2, N=3, D=2, T=4, sep=None):
    m = len(slots)
    rows = (np.arange(m * D, dtype=np.float32).reshape(m, D), np.arange(m) + 0.5, np.ones(m, bool), np.zeros(m, bool),
            np.ones((m, T)), np.full(m, 2, np.int8), np.full(m, 3, np.int8), np.array([True, False] * m)[:m],
            np.full(m, 7), np.full(m, 2.5), np.full(m, np.inf) if sep is None else np.asarray(sep, float))
    infos = fresh_infos(E, N, T, D, np.zeros(E, np.int64), metrics=False)
    out = (np.zeros((E * N, D), np.float32), np.zeros(E * N), np.zeros(E * N, bool), np.zeros(E * N, bool),
           *(infos[k] for k in PER_ROBOT), np.zeros(E, bool))
    scatter_rows(np.asarray(slots, np.int64), rows, np.asarray(pairs, np.int64).reshape(-1, 3), np.asarray(alive),
                 np.asarray(in_space), out)
    return rows, infos, out


def test_scatter_counts_contacts_of_robots_that_acted_by_partner_kind():
    alive = np.array([True, True, False, True, False, True])
    pairs = [[0, 1, 0], [0, 2, 4], [0, 2, 5], [2, 3, 1], [5, 3, 2], [4, 1, 0]]  # (slot, kind, id)
    _, infos, _ = _scatter([0, 1, 3, 5], pairs, alive, alive)
    want = np.zeros((2, 3, 3), np.int64)
    want[0, 0] = [1, 2, 0]
    want[1, 2] = [0, 0, 1]
    np.testing.assert_array_equal(infos["contacts"], want)


def test_scatter_writes_rows_at_their_slots_and_ended_periods_only():
    alive = np.array([False, True, True, False, False, True])
    in_space = np.array([False, True, False, False, False, False])  # world 1's last robot left
    rows, infos, out = _scatter([1, 2, 5], [], alive, in_space, sep=[1.5, np.inf, np.nan])
    obs, rewards, term, trunc, *_, finished = out
    np.testing.assert_array_equal(obs[[1, 2, 5]], rows[0])
    assert not obs[[0, 3, 4]].any() and rewards.tolist() == [0, 0.5, 1.5, 0, 0, 2.5]
    assert term.tolist() == alive.tolist() and not trunc.any()
    np.testing.assert_array_equal(infos["alive"], alive.reshape(2, 3))
    terms = infos["reward_terms"].reshape(6, 4)
    assert (terms[alive] == 1).all() and not terms[~alive].any()
    assert infos["outcome"].reshape(-1).tolist() == [0, 2, 2, 0, 0, 2]
    # rows 0 and 2 ended their periods (slots 1 and 5): an unfinite separation reads NaN
    assert infos["period_end"].reshape(-1).tolist() == [False, True, False, False, False, True]
    assert infos["period_steps"].reshape(-1).tolist() == [0, 7, 0, 0, 0, 7]
    sep = infos["period_min_separation"].reshape(-1)
    assert sep[1] == 1.5 and np.isnan(sep[[0, 2, 3, 4, 5]]).all()
    assert finished.tolist() == [False, True]  # world 0 still has robot 1; world 1 had robots and has none


def test_every_per_robot_entry_is_what_a_step_returns():
    venv = vector_env(2, 3, autoreset=False, obstacle_density=0.1)
    venv.reset(seed=4)
    *_, infos = venv.step(np.zeros((2, 3), np.int64))
    for k in PER_ROBOT:
        assert infos[k].shape[:2] == (2, 3)
    assert infos["alive"].all()


def test_live_actions_reads_the_acting_robots_and_names_the_first_bad_one():
    alive = np.array([True, False, True, True, False, True])
    slots, live, bad = live_actions(np.array([5, 9, 0, 3, -4, 2]), alive, 6)
    assert slots.tolist() == [0, 2, 3, 5] and live.tolist() == [5, 0, 3, 2] and bad == -1  # 9, -4: not acting
    assert live_actions(np.array([5, 9, 6, -1, 0, 2]), alive, 6)[2] == 2  # 6 is out of range; -1 comes later
    assert live_actions(np.array([1, 1, 1, -1, 1, 1]), alive, 6)[2] == 3
