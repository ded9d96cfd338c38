"""PQA's ranking (paper section II.B, all four cases) and the prior tables of the hot path."""

import math

import numpy as np
import pytest

from swarmpqa.config import SwarmConfig
from swarmpqa.learning.priors import (
    FORCED_PENALTY,
    PriorTable,
    goal_logits,
    pqa_case,
    pqa_logits,
    pqa_ranking,
    predicted_direction,
    rank_by_direction,
    straight_action,
    turnaround_action,
)

TURNS = np.asarray(SwarmConfig().robot.turn_angles)  # 0, -20, -40, +20, +40, -180 degrees
A0, AM20, AM40, AP20, AP40, A180 = range(6)


def rad(deg: float) -> float:
    return math.radians(deg)


def test_forced_actions_of_the_paper_table():
    assert straight_action(TURNS) == A0
    assert turnaround_action(TURNS) == A180


def test_case_1_nothing_in_view_goes_straight():
    assert pqa_case(0.0, clear=True) == 1
    order = pqa_ranking(0.0, TURNS, clear=True)
    assert order[0] == A0
    assert sorted(order) == list(range(6))


@pytest.mark.parametrize("deg", [165.0, 170.0, 180.0, 190.0, 195.0, -165.0, -180.0])
def test_case_2_repulsion_straight_back_turns_around(deg):
    assert pqa_case(rad(deg)) == 2
    assert pqa_ranking(rad(deg), TURNS)[0] == A180


# case 3: obstacle front right, left turns first; case 4: front left, right turns first (the mirror image)
SIDE_CASES = [(3, deg, (AP40, AP20), (A0, AM20, AM40)) for deg in (90.0, 100.0, 120.0, 140.0, 164.0)] + \
             [(4, deg, (AM40, AM20), (A0, AP20, AP40)) for deg in (196.0, 220.0, 240.0, 260.0, 270.0)]


@pytest.mark.parametrize(("case", "deg", "first", "then"), SIDE_CASES)
def test_cases_3_and_4_obstacle_to_one_side_prefer_turns_to_the_other(case, deg, first, then):
    assert pqa_case(rad(deg)) == case
    order = pqa_ranking(rad(deg), TURNS)
    assert order[:2] == list(first)
    assert order.index(then[0]) < order.index(then[1]) < order.index(then[2])


def test_cases_3_and_4_full_rank_at_their_centres():
    # alpha = 120 deg: beta = 60 deg -> +40, +20, 0, -20, -40, -180 by angular distance
    assert pqa_ranking(rad(120), TURNS) == [AP40, AP20, A0, AM20, AM40, A180]
    assert pqa_ranking(rad(240), TURNS) == [AM40, AM20, A0, AP20, AP40, A180]


def test_predicted_direction_is_the_bisector():
    assert predicted_direction(rad(120)) == pytest.approx(rad(60))
    assert predicted_direction(rad(-120)) == pytest.approx(rad(-60))
    assert predicted_direction(math.pi) == pytest.approx(math.pi / 2)


def test_rank_ties_go_to_the_lower_index():
    ranks = rank_by_direction(TURNS, 0.0)
    assert ranks.tolist() == [0, 1, 3, 2, 4, 5]  # -20 (index 1) before +20 (index 3)


def test_logits_follow_rank_and_forced_cases():
    decay = 0.5
    alpha = np.array([rad(120), rad(180), 0.0])
    clear = np.array([False, False, True])
    lg = pqa_logits(alpha, clear, TURNS, decay)
    order = pqa_ranking(rad(120), TURNS)
    ranks = np.argsort(order)
    assert np.allclose(lg[0], ranks * math.log(decay))
    assert lg[1, A180] == 0.0 and (np.delete(lg[1], A180) == FORCED_PENALTY).all()
    assert lg[2, A0] == 0.0 and (np.delete(lg[2], A0) == FORCED_PENALTY).all()


def test_goal_prior_ranks_by_the_bearing_itself():
    lg = goal_logits(np.array([rad(35.0), rad(-170.0)]), TURNS, 0.5)
    assert int(np.argmax(lg[0])) == AP40
    assert int(np.argmax(lg[1])) == A180


def test_table_matches_the_exact_logits_away_from_bin_edges():
    rng = np.random.default_rng(0)
    alpha = rng.uniform(-math.pi, math.pi, 2000)
    # keep away from the case boundaries and the exact ties of the rank (quantisation of 0.1 degree)
    deg = np.degrees(alpha) % 360
    ok = (np.abs(deg - 165) > 0.2) & (np.abs(deg - 195) > 0.2)
    alpha = alpha[ok]
    clear = rng.random(len(alpha)) < 0.1
    table = PriorTable("pqa", TURNS, 0.5)
    got = table(alpha, clear)
    want = pqa_logits(alpha, clear, TURNS, 0.5)
    agree = (np.argsort(-got, axis=1, kind="stable") == np.argsort(-want, axis=1, kind="stable")).all(axis=1)
    assert agree.mean() > 0.99  # rank ties within a bin's width may flip
    g = PriorTable("goal", TURNS, 0.5)
    assert (np.argmax(g(alpha), axis=1) == np.argmax(goal_logits(alpha, TURNS, 0.5), axis=1)).mean() > 0.99


def test_unknown_table_kind_is_rejected():
    with pytest.raises(ValueError, match="prior kind"):
        PriorTable("magnet", TURNS, 0.5)
