"""swarmpqa.masks: the shield as an action mask any policy flies behind."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import swarmpqa
from policies.common import rollout, summarise
from swarmpqa.learning.features import SensorGeometry
from swarmpqa.learning.shield import Shield
from swarmpqa.masks import Masked, ShieldMask, make_mask
from swarmpqa.policy import make_policy


def _env(**kw):
    kw.setdefault("n_agents", 6)
    kw.setdefault("obstacle_density", 0.2)
    kw.setdefault("max_steps", 120)
    return swarmpqa.parallel_env(**kw)


def _observations(env, steps=40, seed=0):
    """Observation rows of a random swarm, many of them next to walls, obstacles and each other."""
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    rows = []
    for _ in range(steps):
        if not env.agents:
            obs, _ = env.reset(seed=int(rng.integers(1000)))
        rows += [obs[a] for a in env.agents]
        obs, *_ = env.step({a: int(rng.integers(6)) for a in env.agents})
    return np.stack(rows).astype(float)


def test_the_mask_is_the_learners_shield_giving_way_where_nothing_is_safe():
    env = _env()
    x = _observations(env)
    mask = make_mask("shield", env.config)
    safe = Shield(SensorGeometry.from_config(env.config)).safe(x)
    allowed = mask.allowed(x)
    some = safe.any(axis=1)
    assert np.array_equal(allowed[some], safe[some]) and allowed[~some].all()
    assert (~safe).any() and not allowed.all()  # the attack data does meet unsafe actions
    with pytest.raises(ValueError, match=r"observation rows \[1\] contain NaN"):
        mask.allowed(np.vstack([x[:1], np.full_like(x[:1], np.nan)]))
    with pytest.raises(ValueError, match="mask must be one of"):
        make_mask("helmet", env.config)


@settings(max_examples=200, deadline=None)
@given(chosen=st.integers(0, 5), allowed=st.lists(st.booleans(), min_size=6, max_size=6).filter(any))
def test_a_forbidden_action_becomes_the_allowed_one_with_the_nearest_turn(chosen, allowed):
    env = _env(n_agents=1)
    mask = ShieldMask(env.config)
    allowed = np.array(allowed)
    got = int(mask.nearest_allowed(np.array([chosen]), allowed[None])[0])
    turns = mask.turn_angles
    gap = np.abs((turns - turns[chosen] + np.pi) % (2 * np.pi) - np.pi)
    assert allowed[got]
    if allowed[chosen]:
        assert got == chosen
    best = gap[allowed].min()
    assert np.isclose(gap[got], best)
    ties = np.flatnonzero(allowed & np.isclose(gap, best))
    assert abs(turns[got]) == min(abs(turns[ties]))  # a tie goes to the smaller turn


def test_a_masked_policy_keeps_every_allowed_action_and_replaces_only_the_others():
    env, twin_env = _env(), _env()
    bare, masked = make_policy("random", env, seed=3), make_policy("random", twin_env, seed=3, mask="shield")
    assert isinstance(masked, Masked)
    mask = masked.mask
    obs, _ = env.reset(seed=7)
    twin_env.reset(seed=7)
    changed = 0
    for _ in range(60):
        if not env.agents:
            break
        want = bare.act(obs)
        got = masked.act(obs)
        x = np.stack([obs[a] for a in want]).astype(float)
        allowed = mask.allowed(x)
        for k, a in enumerate(want):
            assert allowed[k, got[a]]
            if allowed[k, want[a]]:
                assert got[a] == want[a]
            else:
                changed += 1
        obs, *_ = env.step(got)
        twin_env.step(got)
    assert changed > 0 and masked.interventions == changed and masked.decisions > changed


def test_the_shield_makes_a_random_swarm_safer_and_rollouts_stay_reproducible():
    env = _env(n_agents=8, obstacle_density=0.1, max_steps=200)
    bare = summarise(rollout(env, make_policy("random", env, seed=0), 6, seed=100))
    runs = [summarise(rollout(env, make_policy("random", env, seed=0, mask="shield"), 6, seed=100))
            for _ in range(2)]
    for r in runs:
        r.pop("steps_per_s")  # a timing
    assert runs[0] == runs[1]
    assert runs[0]["collision"] <= bare["collision"] / 2  # measured: 0.125 against 0.875 of the robots
    assert runs[0]["return"] > bare["return"]


def test_what_cannot_be_masked_is_refused():
    env = _env(n_agents=2)
    with pytest.raises(ValueError, match="the layered learner has its own shield"):
        make_policy("layered", env, seed=0, mask="shield")
    with pytest.raises(ValueError, match="already flies behind a mask"):
        Masked(make_policy("apf", env, mask="shield"), env)
    with pytest.raises(ValueError, match=r"mask must be one of \('shield',\)"):
        make_policy("apf", env, mask="helmet")


def test_a_policy_with_scores_gets_its_best_allowed_action(tmp_path):
    pytest.importorskip("torch")
    env = _env()
    masked = make_policy("dqn", env, seed=0, mask="shield")
    masked.train(False)
    obs, _ = env.reset(seed=2)
    for _ in range(40):
        if not env.agents:
            break
        got = masked.act(obs)
        q = masked.policy.q_values(obs)
        x = np.stack([obs[a] for a in got]).astype(float)
        allowed = masked.mask.allowed(x)
        for k, a in enumerate(got):
            assert got[a] == int(np.where(allowed[k], q[a], -np.inf).argmax())
        obs, *_ = env.step(got)
    masked.save(tmp_path / "p")  # the wrapped policy's checkpoint: loadable bare or masked
    again = make_policy("dqn", env, path=tmp_path / "p", mask="shield")
    again.train(False)
    obs, _ = env.reset(seed=2)
    assert again.act(obs) == masked.act(obs)
