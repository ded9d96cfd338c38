"""Helpers the learner's equivalence tests share: observations flown by a learner (with left-right
symmetric readings added, the edge where F has an exact zero component) and two learners flown in
lockstep on one env, asserting they choose the same actions."""

from __future__ import annotations

import numpy as np

from swarmpqa.learning.features import stack_observations


def flown_observations(env, agent, steps: int = 40, seed: int = 0) -> np.ndarray:
    """The stacked observation rows of up to ``steps`` steps of ``agent`` flying ``env`` from ``seed``."""
    obs, infos = env.reset(seed=seed)
    rows = []
    for _ in range(steps):
        actions = agent.act(obs, infos)
        if not actions:
            break
        rows.append(stack_observations(obs, list(obs), agent.extractor.g.layout.size))
        obs, _, _, _, infos = env.step(actions)
    return np.vstack(rows)


def symmetric_readings(x: np.ndarray, extractor, n: int = 64, seed: int = 0) -> np.ndarray:
    """The first ``n`` rows of ``x`` with left-right symmetric range readings (F's lateral part is 0)."""
    sym = x[:n].copy()
    r = extractor.g.layout.n_rays
    half = np.random.default_rng(seed).choice([0.1, 0.3, 1.0], size=(n, r // 2 + 1))
    sym[:, extractor._ranges] = np.concatenate([half, half[:, -2::-1]], axis=1)[:, :r]
    return sym


def fly(env, agent, seed, *, learn=True, pass_infos=True, options=None) -> list[dict]:
    """One episode of ``agent`` on ``env`` from ``seed`` (learning after every step unless ``learn`` is
    false; ``infos`` withheld from ``act`` when ``pass_infos`` is false); the action dict of every step,
    each checked to answer exactly the robots still in the episode."""
    obs, infos = env.reset(seed=seed, options=options)
    agent.reset(obs, infos)
    log = []
    while env.agents:
        actions = agent.act(obs, infos if pass_infos else None)
        assert sorted(actions) == sorted(env.agents)
        log.append(actions)
        nxt, rew, term, trunc, infos = env.step(actions)
        if learn:
            agent.learn(obs, actions, rew, nxt, term, trunc, infos)
        obs = nxt
    return log


def fly_in_lockstep(env, fast, slow, seeds, training=None) -> None:
    """Fly ``fast`` and ``slow`` on ``env`` from each of ``seeds`` (training or not per ``training``, left
    as they are when ``None``), asserting the same actions at every step and letting both learn."""
    for i, seed in enumerate(seeds):
        if training is not None:
            fast.train(training[i])
            slow.train(training[i])
        obs, infos = env.reset(seed=seed)
        fast.reset(obs, infos)
        slow.reset(obs, infos)
        while env.agents:
            a = fast.act(obs, infos)
            assert slow.act(obs, infos) == a
            nxt, rew, term, trunc, infos = env.step(a)
            fast.learn(obs, a, rew, nxt, term, trunc, infos)
            slow.learn(obs, a, rew, nxt, term, trunc, infos)
            obs = nxt
