"""Hypothesis fuzz of every input the env takes: config options and reset options.

A bad value gets a ``ValueError`` (never another exception, never a crash later at reset), and a
rejected reset leaves the env exactly as its twin, built and reset the same way, that never saw the
bad call: same robots, goals, step count and random stream, and the same next episode.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from swarmpqa import parallel_env
from swarmpqa.config import FLAT_OPTIONS, SwarmConfig, config_from_kwargs
from swarmpqa.learning.config import FLAT_FIELDS, LayeredQConfig
from swarmpqa.world.geometry import obstacle_clearance

_DEFAULTS = SwarmConfig()


def _default(key: str):
    sec, name = FLAT_OPTIONS[key]
    return getattr(_DEFAULTS if sec is None else getattr(_DEFAULTS, sec), name)


numbers = st.one_of(st.integers(-10**12, 10**12), st.floats(allow_nan=True, allow_infinity=True),
                    st.floats(0.01, 1000.0), st.integers(0, 64))
numpy_numbers = numbers.map(lambda x: np.int64(x) if isinstance(x, int) else np.float64(x))
not_numbers = st.one_of(st.none(), st.booleans(), st.text(max_size=4), st.lists(st.floats(0, 50), max_size=3),
                        st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))
plausible = st.sampled_from([1, 2, 3, 4, 8, 0.05, 0.1, 0.2, 5.0, 10.0, 30.0, 100.0, 300.0])
values = st.one_of(numbers, numpy_numbers, not_numbers, plausible, plausible.map(np.float32),
                   st.integers(1, 8).map(np.int64), st.sampled_from(["random", "doorway", "rect", "circle"]),
                   st.lists(st.sampled_from(["rect", "circle", "polygon"]), max_size=4).map(tuple))


def _plain(x) -> bool:
    if isinstance(x, dict):
        return all(isinstance(k, str) and _plain(v) for k, v in x.items())
    if isinstance(x, list):
        return all(_plain(v) for v in x)
    return x is None or type(x) in (bool, int, float, str)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(changes=st.dictionaries(st.sampled_from(sorted(FLAT_OPTIONS)), values, min_size=1, max_size=3))
def test_config_options_are_validated_up_front(changes):
    try:
        cfg = config_from_kwargs(**changes)
    except ValueError as err:
        event("config rejected")
        msg = str(err)
        if len(changes) == 1:
            key, value = next(iter(changes.items()))
            default = _default(key)
            numeric = type(default) in (int, float) and not isinstance(default, bool)
            if numeric and not (isinstance(value, (int, float, np.integer, np.floating))
                                and not isinstance(value, bool)):
                assert FLAT_OPTIONS[key][1] in msg, (changes, msg)  # a type error names its own field
        return
    d = cfg.to_dict()
    assert _plain(d) and SwarmConfig.from_dict(d) == cfg  # numpy scalars came in as plain numbers
    w = cfg.world
    if w.width * w.height / (2 * w.grid_cell) ** 2 <= 60_000 and cfg.scenario.n_agents <= 12:
        env = parallel_env(**{**changes, "max_steps": min(cfg.max_steps, 5)})
        event("config accepted, env stepped")
        try:  # a valid config builds and resets, or says why the map cannot be built
            env.reset(seed=0)
        except ValueError as err:
            assert "could not" in str(err) or "obstacle_density" in str(err), str(err)
            return
        while env.agents:
            env.step({a: 0 for a in env.agents})


learner_values = st.one_of(values, st.floats(0.0, 1.0), st.lists(st.floats(1.0, 100.0), max_size=10))


@settings(max_examples=100, deadline=None)
@given(changes=st.dictionaries(st.sampled_from(FLAT_FIELDS), learner_values,
                               min_size=1, max_size=3))
def test_learner_config_is_validated_up_front(changes):
    try:
        cfg = LayeredQConfig(**changes)
    except ValueError as err:
        assert "LayeredQConfig." in str(err)
        return
    assert _plain(cfg.to_dict()) and LayeredQConfig.from_dict(cfg.to_dict()) == cfg


# ------------------------------------------------------------------------------------------ reset options
N, W, H, R = 3, 600.0, 400.0, 5.0


def _points(shape):
    coord = st.one_of(st.floats(-50, 650), st.floats(0, 400), st.sampled_from([math.nan, math.inf, 1e6, 0.0, 5.0]))
    return st.one_of(
        st.lists(st.lists(coord, min_size=shape[1], max_size=shape[1]), min_size=shape[0], max_size=shape[0]),
        st.lists(st.lists(coord, min_size=2, max_size=2), min_size=1, max_size=4),  # often the wrong shape
        st.sampled_from([None, "here", [[1.0, 2.0]] * N, [[True, False]] * N, np.full((N, 2), 300.0)]))


reset_options = st.fixed_dictionaries({}, optional={
    "keep_map": st.one_of(st.booleans(), st.sampled_from(["no", 1, 0, None, np.bool_(True)])),
    "start_distance": st.one_of(st.floats(-10, 300), st.sampled_from([math.nan, True, "5", None, np.int64(40)])),
    "starts": _points((N, 2)),
    "goals": _points((N, 2)),
    "headings": st.one_of(st.lists(st.one_of(st.floats(-7, 7), st.just(math.nan)), min_size=N, max_size=N),
                          st.sampled_from([None, [0.0], "up"])),
})
seeds = st.one_of(st.none(), st.integers(0, 2**31 - 1), st.sampled_from([-1, True, 2.5, "7", np.int64(5)]))


def _state(env):
    return (list(env.agents), env.positions.copy(), env.headings.copy(), env.goals.copy(), env.num_steps,
            env.world.obstacles, env._rng.bit_generator.state)


def _same(a, b):
    sa, sb = _state(a), _state(b)
    assert sa[0] == sb[0] and sa[4] == sb[4] and sa[5] == sb[5] and sa[6] == sb[6]
    for x, y in zip(sa[1:4], sb[1:4]):
        np.testing.assert_array_equal(x, y)


@pytest.fixture(scope="module")
def twins():
    def make():
        return parallel_env(n_agents=N, obstacle_density=0.15, max_steps=30)
    return make


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 1000), reset_seed=seeds, options=reset_options, steps=st.integers(0, 5))
def test_reset_options_are_checked_and_a_rejected_reset_changes_nothing(twins, seed, reset_seed, options, steps):
    a, b = twins(), twins()
    for env in (a, b):
        env.reset(seed=seed)
        for _ in range(steps):
            if env.agents:
                env.step({x: 1 for x in env.agents})
    try:
        a.reset(seed=reset_seed, options=options)
    except ValueError:
        event("reset rejected")
        _same(a, b)  # the rejected call changed nothing: the twins go on identically
        for env in (a, b):
            env.reset(options={"keep_map": True})
            env.step({x: 2 for x in env.agents})
        _same(a, b)
        return
    event("reset accepted")
    b.reset(seed=reset_seed, options=options)
    _same(a, b)  # an accepted reset is deterministic
    pos, goals = a.positions, a.goals
    assert np.isfinite(pos).all() and (pos >= R).all() and (pos[:, 0] <= W - R).all() and (pos[:, 1] <= H - R).all()
    assert (goals >= 0).all() and (goals[:, 0] <= W).all() and (goals[:, 1] <= H).all()
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1) + np.eye(N) * 1e9
    assert d.min() >= 2 * R - 1e-9
    assert (obstacle_clearance(a.world.obstacles, pos) >= R - 1e-9).all()
    assert (obstacle_clearance(a.world.obstacles, goals) >= 0).all()


def test_the_reported_reset_attacks_are_rejected():
    env = parallel_env(n_agents=N, obstacle_density=0.15)
    env.reset(seed=0)
    free = env.positions.copy()
    bad = [
        ({"starts": [[-50.0, 100.0], [100, 100], [200, 200]]}, "outside the arena"),
        ({"starts": [[100.0, 100.0]] * N}, "two radii"),
        ({"goals": [[1e6, 1e6]] * N}, "outside the arena"),
        ({"start_distance": True}, "start_distance"),
        ({"keep_map": "no"}, "keep_map"),
        ({"headings": "up"}, "headings"),
    ]
    occupied = np.asarray(env.world.obstacles[0].center, float)
    bad.append(({"keep_map": True, "starts": np.vstack([occupied, free[1:]])}, "overlaps an obstacle"))
    bad.append(({"keep_map": True, "goals": np.vstack([occupied, free[1:]])}, "inside an obstacle"))
    for options, match in bad:
        with pytest.raises(ValueError, match=match):
            env.reset(options=options)
    np.testing.assert_array_equal(env.positions, free)
