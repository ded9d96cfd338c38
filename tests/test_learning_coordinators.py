"""Fixed-priority (subsumption) and learned coordination."""

import numpy as np

from swarmpqa.learning.config import LayeredQConfig
from swarmpqa.learning.coordinators import FixedPriorityCoordinator, LearnedCoordinator
from swarmpqa.learning.discretize import CoordinatorDiscretiser
from swarmpqa.learning.strategies import make_strategy

CFG = LayeredQConfig()
DISC = CoordinatorDiscretiser(CFG)
B = CFG.behaviours  # static, dynamic, goal


def state(static_level, robot_level, goal_sector=0):
    return np.array([(static_level * DISC.n_dynamic + robot_level) * DISC.n_goal + goal_sector])


def test_fixed_priority_by_danger():
    c = FixedPriorityCoordinator(B, CFG, DISC)
    static, robot = np.array([0, 1, 2, 0, 1, 2, 1]), np.array([0, 0, 0, 2, 2, 1, 1])
    assert [B[i] for i in c.choose_from_levels(static, robot)] == [
        "goal", "static", "static", "dynamic", "dynamic", "static", "static"]
    # the lookup by state agrees with the rule
    st, rb = DISC.state_levels()
    assert (c.choose(np.arange(DISC.n_states), np.zeros(DISC.n_states, int), True)
            == c.choose_from_levels(st, rb)).all()


def test_fixed_priority_threshold_and_disabled_behaviours():
    c = FixedPriorityCoordinator(B, CFG.replace(fixed_static_level=2), DISC)
    assert B[c.choose_from_levels(np.array([1]), np.array([0]))[0]] == "goal"
    only = ("static", "goal")
    c2 = FixedPriorityCoordinator(only, CFG.replace(behaviours=only), DISC)
    assert only[c2.choose_from_levels(np.array([0]), np.array([2]))[0]] == "goal"


def _learned(**kw):
    cfg = CFG.replace(**kw)
    return LearnedCoordinator(cfg.behaviours, cfg, DISC, 2,
                              make_strategy(cfg.coordinator_strategy, 0, k=cfg.coordinator_k))


def test_untrained_learned_coordinator_evaluates_as_the_fixed_rule():
    c = _learned()
    s = np.arange(DISC.n_states)
    assert (c.choose(s, np.zeros_like(s), training=False) == c.choice_table[s]).all()


def test_masked_behaviours_are_never_chosen():
    c = _learned()
    s = np.repeat(state(0, 0, 1), 4000)  # no danger at all: only goal approach applies
    assert (c.choose(s, np.zeros_like(s), training=True) == B.index("goal")).all()
    s = np.repeat(state(1, 0), 4000)  # static danger only: static or goal, never dynamic
    got = c.choose(s, np.zeros_like(s), training=True)
    assert B.index("dynamic") not in got and {0, 2} <= set(got.tolist())
    # without the mask every behaviour competes
    free = _learned(coordinator_mask=False).choose(s, np.zeros_like(s), training=True)
    assert B.index("dynamic") in free


def test_override_hands_imminent_danger_to_its_avoidance_behaviour():
    c = _learned()  # override_level 2 by default
    for static_level, robot_level, winner in ((2, 0, "static"), (2, 1, "static"), (0, 2, "dynamic"),
                                              (1, 2, "dynamic"), (2, 2, "static")):
        s = np.repeat(state(static_level, robot_level), 200)
        got = c.choose(s, np.zeros_like(s), training=True)
        assert set(got.tolist()) == {B.index(winner)}, (static_level, robot_level)
    off = _learned(override_level=0).choose(np.repeat(state(2, 0), 2000), np.zeros(2000, int), training=True)
    assert {0, 2} <= set(off.tolist())


def test_goal_approach_without_a_safe_action_is_not_applicable():
    c = _learned()
    s = np.repeat(state(0, 0), 3)
    mask = c.applicable(s, goal_safe=np.array([True, False, True]))
    assert mask[:, B.index("goal")].tolist() == [True, False, True]
    assert mask[1].any()  # someone else drives instead
    assert (c.choose(s, np.zeros_like(s), True, mask)[1] != B.index("goal"))


def test_learning_moves_the_choice_and_bootstraps_over_applicable_behaviours():
    c = _learned(coordinator_prior=0.5)
    s = state(1, 0)
    tables = np.zeros(1, int)
    nxt_mask = c.applicable(state(0, 0))
    for _ in range(20):  # static avoidance in danger always ends in a collision
        c.learn(tables, s, np.array([B.index("static")]), np.array([-1.0]), s, np.array([True]),
                c.applicable(s), True)
        c.learn(tables, s, np.array([B.index("goal")]), np.array([0.0]), state(0, 0), np.array([False]),
                nxt_mask, True)
    assert B[c.choose(s, tables, training=False)[0]] == "goal"
    # the next state (no danger) only allows goal approach, whose Q is 0: the bootstrap ignores the others
    c.qtable.q[0, state(0, 0)[0], B.index("static")] = 5.0  # an inapplicable entry must not leak in
    before = c.qtable.q[0, s[0], B.index("goal")]
    c.learn(tables, s, np.array([B.index("goal")]), np.array([0.0]), state(0, 0), np.array([False]),
            nxt_mask, True)
    n = c.qtable.n[0, s[0], B.index("goal")]
    assert c.qtable.q[0, s[0], B.index("goal")] == before + (0.0 - before) / (n + 1)
