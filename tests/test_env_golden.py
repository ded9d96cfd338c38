"""Whole-trajectory golden digests of the env: observations, rewards, flags and infos of seeded rollouts.

The digests were recorded before the step's bookkeeping and the reset were made cheaper (on x86-64 with
the pinned numpy and pymunk), and must not move: every step's observation bytes, rewards, terminations,
truncations, reward terms, outcomes, events and period metrics of random-action rollouts (resets
included) in the single env and the batched env, through SHA-256. ``_digest_single`` and
``_digest_vector`` give a case's value for inspection.
"""

from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest

import swarmpqa
from swarmpqa.sensors import SonarModel


def _update(h, value) -> None:
    if isinstance(value, np.ndarray):
        h.update(np.ascontiguousarray(value).tobytes())
    else:
        h.update(json.dumps(value, sort_keys=True, default=repr).encode())


def _digest_single(options: dict, seed: int, steps: int) -> str:
    env = swarmpqa.parallel_env(**options)
    rng = np.random.default_rng(seed + 1000)
    h = hashlib.sha256()
    obs, infos = env.reset(seed=seed)
    for a in obs:
        _update(h, obs[a])
    _update(h, infos)
    for _ in range(steps):
        if not env.agents:
            obs, infos = env.reset(options={"keep_map": True} if rng.random() < 0.3 else None)
            for a in obs:
                _update(h, obs[a])
            _update(h, infos)
            continue
        obs, rew, term, trunc, infos = env.step({a: int(rng.integers(6)) for a in env.agents})
        for a in obs:
            _update(h, obs[a])
        _update(h, [rew, term, trunc, infos])
    return h.hexdigest()[:16]


# the infos the digests were recorded with (later entries, e.g. ``contacts``, are checked against the single
# env in tests/test_vector_env.py and do not move the trajectories)
RECORDED_INFOS = frozenset({"alive", "reward_terms", "outcome", "partner", "period_end", "period_steps",
                            "period_path_length", "period_min_separation", "episode_steps", "final_obs",
                            "_final_obs"})


def _digest_vector(options: dict, worlds: int, seed: int, steps: int) -> str:
    env = swarmpqa.vector_env(worlds, **options)
    rng = np.random.default_rng(seed + 2000)
    h = hashlib.sha256()
    obs, infos = env.reset(seed=seed)
    _update(h, obs)
    for _ in range(steps):
        obs, rew, term, trunc, infos = env.step(rng.integers(6, size=(worlds, env.n_agents)))
        for x in (obs, rew, term, trunc, *(infos[k] for k in sorted(infos) if k in RECORDED_INFOS)):
            _update(h, np.nan_to_num(x, nan=-7.0) if x.dtype.kind == "f" else x)
    return h.hexdigest()[:16]


SINGLE = {
    "default-8": (dict(n_agents=8, obstacle_density=0.1), 0, 1500),
    "default-8-dense": (dict(n_agents=8, obstacle_density=0.2), 1, 1500),
    "paper-layout": (dict(n_agents=6, obstacle_density=0.2, sensor_layout="paper", max_steps=200), 2, 1200),
    "steady-16": (dict(n_agents=16, obstacle_density=0.1, crash_ends_period=False, lifelong=True, max_steps=10**6,
                       width=850.0, height=560.0), 3, 600),
    "doorway": (dict(n_agents=8, scenario="doorway", obstacle_density=0.1, crash_ends_period=False, max_steps=300),
                4, 900),
    "circle-swap": (dict(n_agents=8, scenario="circle_swap", obstacle_density=0.1, max_steps=200), 5, 900),
}
VECTOR = {
    "vector-default": (dict(n_agents=8, obstacle_density=0.1, max_steps=120), 5, 6, 400),
    "vector-steady": (dict(n_agents=8, obstacle_density=0.1, crash_ends_period=False, lifelong=True), 3, 7, 300),
}

GOLDEN = {
    "circle-swap": "d337aad25d0c9b9c",
    "default-8": "3f2915eb332439d6",
    "default-8-dense": "6dd610c4f0866d41",
    "doorway": "20b110c9f1e551a2",
    "paper-layout": "26fef790550b91eb",
    "steady-16": "bf5288f80b4735c4",
    "vector-default": "dfe8969de0db7009",
    "vector-steady": "28b2f03254656094",
}


@pytest.mark.parametrize("case", sorted(SINGLE))
def test_single_env_rollouts_reproduce_the_recorded_trajectories(case):
    assert _digest_single(*SINGLE[case]) == GOLDEN[case]


@pytest.mark.parametrize("case", sorted(VECTOR))
def test_batched_env_rollouts_reproduce_the_recorded_trajectories(case):
    assert _digest_vector(*VECTOR[case]) == GOLDEN[case]


class _OwnSonar(SonarModel):
    """The package's sonar under another type: the step then runs its kernels one at a time."""


def test_the_one_call_step_equals_the_kernel_by_kernel_step():
    options = dict(n_agents=8, obstacle_density=0.2, max_steps=150)
    fused = swarmpqa.parallel_env(**options)
    config = fused.config
    split = swarmpqa.SwarmEnv(config, sensor_model=_OwnSonar(config))
    assert fused.batch._fused and not split.batch._fused
    rng = np.random.default_rng(0)
    for env in (fused, split):
        env.reset(seed=4)
    for _ in range(600):
        if not fused.agents:
            a, b = fused.reset(), split.reset()
        else:
            acts = {a: int(rng.integers(6)) for a in fused.agents}
            a, b = fused.step(acts), split.step(acts)
        for x, y in zip(a, b):
            assert x.keys() == y.keys()
            for k in x:
                if isinstance(x[k], np.ndarray):
                    np.testing.assert_array_equal(x[k], y[k])
                else:
                    assert x[k] == y[k]
