"""Property-based attacks on the batched env: construction from arbitrary sizes and options, and task sources
that return anything or raise. The contract under test: bad input is a ``ValueError`` before anything is
allocated or moves, and no world ever silently stops living."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

import swarmpqa
from swarmpqa.config import SCENARIOS, SENSOR_LAYOUTS

# sizes that must be refused before allocation (the limits are 2^16 worlds and 2^20 robots in all)
HUGE_WORLDS = (2**16 + 1, 10**6, 10**9, 2**63, 2**200)
NOT_INT = st.one_of(st.none(), st.booleans(), st.text(max_size=3), st.floats(allow_nan=True),
                    st.lists(st.integers(-2, 2), max_size=3))
ANY = st.one_of(NOT_INT, st.integers(-(2**70), 2**70))
# junk for a size: never a valid one (so an accepted batch is a small one), ints beyond the limits included
BAD_SIZE = st.one_of(NOT_INT, st.integers(-(2**70), 0), st.integers(2**16 + 1, 2**70))


VALID = {"obstacle_density": st.floats(0, 0.3), "max_steps": st.integers(1, 50), "scenario": st.sampled_from(SCENARIOS),
         "lifelong": st.booleans(), "sensor_layout": st.sampled_from(SENSOR_LAYOUTS)}
OPTIONS = st.fixed_dictionaries({}, optional=VALID)
SMALL = st.integers(1, 4)


def half_valid(bad: st.SearchStrategy) -> st.SearchStrategy:
    """A small valid size half the time, else one of ``bad`` (``one_of`` would weight its flattened branches
    alike, so valid sizes would be rare)."""
    return st.booleans().flatmap(lambda good: SMALL if good else bad)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(num_envs=half_valid(st.one_of(st.integers(-3, 0), st.sampled_from(HUGE_WORLDS), BAD_SIZE)),
       n_agents=half_valid(st.one_of(st.integers(-3, 0), st.sampled_from((2**16 + 1, 2**20, 2**40)), BAD_SIZE)),
       options=OPTIONS, spoilt=st.sampled_from((None, None, None, "no_such_option", *VALID)), junk=ANY)
def test_construction_either_works_or_names_a_field(num_envs, n_agents, options, spoilt, junk):
    if spoilt is not None:  # one option replaced by junk (which may happen to be valid) or misspelt
        options = {**options, spoilt: junk}
    try:
        venv = swarmpqa.vector_env(num_envs, n_agents, **options)
    except ValueError as err:
        assert str(err)  # a message, never a bare error
        event("refused")
        return
    event("accepted")
    # accepted: the sizes were small valid ints, and the batch runs
    assert isinstance(num_envs, int) and 1 <= num_envs <= 4 and isinstance(n_agents, int) and 1 <= n_agents <= 4
    assert "no_such_option" not in options
    assert not options.get("obstacle_density") or 0 <= options["obstacle_density"] <= 0.5
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        obs, _ = venv.reset(seed=0)
    assert obs.shape == (num_envs, n_agents, venv.obs_layout.size) and np.isfinite(obs).all()


def _task(kind: int, seed: int, rng: np.random.Generator):
    """One of the kinds of things a caller's task source might return (or do)."""
    if kind == 0:
        return seed, {}
    if kind == 1:
        return seed, {"keep_map": True}
    if kind == 2:  # starts anywhere in the arena: often on an obstacle of the new map, or overlapping
        return seed, {"starts": rng.uniform(0, 800, size=(2, 2))}
    if kind == 3:
        return [(-1, {}), ("7", {}), (1.5, {}), (None, None), (True, {}), seed][seed % 6]
    if kind == 4:
        return seed, [{"start_distance": -1.0}, {"nope": 1}, "options", {"starts": [[1, 2]]},
                      {"headings": [np.nan, 0.0]}][seed % 5]
    if kind == 5:
        raise [RuntimeError("source down"), KeyError("task"), ZeroDivisionError("0")][seed % 3]
    return seed, None


def _snapshot(venv):
    return venv.positions.copy(), venv.batch.num_steps.copy(), venv.alive.copy()


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kinds=st.lists(st.integers(0, 6), min_size=1, max_size=24), seed=st.integers(0, 2**16),
       num_envs=st.integers(1, 3), density=st.sampled_from((0.0, 0.1, 0.3)))
def test_no_task_source_strands_a_world_or_moves_a_refused_step(kinds, seed, num_envs, density):
    rng = np.random.default_rng(seed)
    calls = []

    def tasks(w):
        calls.append(w)
        return _task(kinds[len(calls) % len(kinds)], seed + len(calls), rng)

    venv = swarmpqa.vector_env(num_envs, n_agents=2, max_steps=3, obstacle_density=density, tasks=tasks)
    try:
        venv.reset()
    except Exception:  # the caller's own error (or a ValueError naming its task) before anything was made
        venv.reset(seed=seed)
    for _ in range(12):
        before = _snapshot(venv)
        try:
            obs, _, _, _, infos = venv.step(rng.integers(6, size=(num_envs, 2)))
        except ValueError as err:  # only a step with stranded worlds is refused, and nothing moved
            assert "autoreset failed" in str(err) and venv.stranded
            event("a step refused")
            after = _snapshot(venv)
            assert all(np.array_equal(a, b) for a, b in zip(before, after))
            stuck = sorted(venv.stranded)
            venv.reset_worlds(stuck, seed=[seed + w for w in stuck])  # an explicit seed: the source is not asked
            assert not venv.stranded and venv.alive.reshape(num_envs, 2)[stuck].any(axis=1).all()
            continue
        assert np.isfinite(obs).all()
        live = venv.batch.in_space.reshape(num_envs, 2).any(axis=1)
        event("a world stranded" if venv.stranded else "all worlds live")
        for w in range(num_envs):  # every world lives, or is known stranded and the step said why
            assert live[w] or (w in venv.stranded and "reset_error" in infos), w


def test_a_reset_rejected_on_the_map_during_autoreset_keeps_the_step_and_the_other_worlds():
    """World 0's next task puts a robot on an obstacle of its new map; world 1's is fine."""
    probe = swarmpqa.parallel_env(n_agents=2, obstacle_density=0.4)
    probe.reset(seed=11)
    on_rock = np.array([probe.world.obstacles[0].center, (-1.0, -1.0)])
    free = probe.positions[1]
    on_rock[1] = free  # robot_1 where that map put it: only robot_0's start is bad
    asked = []

    def tasks(w):
        asked.append(w)
        return (11, {"starts": on_rock}) if len(asked) > 2 and w == 0 else (100 + len(asked), {})

    venv = swarmpqa.vector_env(2, n_agents=2, max_steps=2, obstacle_density=0.4, tasks=tasks)
    venv.reset()
    zeros = np.zeros((2, 2), np.int64)
    out = venv.step(zeros)
    while "reset_error" not in out[4]:
        out = venv.step(zeros)
    assert out[4]["_final_obs"].all() and out[3].any()  # both finished in this step: its outputs came back
    assert "world 0" in out[4]["reset_error"] and "overlaps an obstacle" in out[4]["reset_error"]
    assert venv.stranded.keys() == {0} and venv.alive[1].all() and not venv.alive[0].any()
    with pytest.raises(ValueError, match=r"worlds \[0\] finished but their autoreset failed"):
        venv.step(zeros)
    venv.reset_worlds([0], seed=5)
    assert venv.alive.all() and not venv.stranded
