"""Long random rollouts over random configurations with invariants checked after every step."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swarmpqa import parallel_env
from swarmpqa.config import SCENARIOS

TOL = 0.3  # deepest overlap any robot may end a step with
REACH = 1.0  # a contact partner lies this close to the robot's sweep of the step (see sweep())
_TRI = np.array([(a, b) for a in np.linspace(0, 1, 9) for b in np.linspace(0, 1, 9) if a + b <= 1 + 1e-9])


def sweep(start: np.ndarray, target: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Points of the triangle start / commanded target / end: where a robot can have been in a step.

    A robot first moves towards its commanded target and is deflected on contact, so it stays close
    to this triangle; squeezed between several shapes, the solver's push-out can carry it a fraction of
    a sub-step outside (0.68 units seen with three obstacles), hence ``REACH``.
    """
    return start + _TRI[:, :1] * (target - start) + _TRI[:, 1:] * (end - start)


def check_events(env, infos, before, targets, obstacle_distance, walls):
    cfg = env.config
    r = cfg.robot.radius
    after = env.positions
    dist = obstacle_distance(env.world.obstacles) if env.world.obstacles else None
    for a, info in infos.items():
        i = env.agent_index[a]
        pts = sweep(before[i], targets[i], after[i])
        for ev in info["events"]:
            kind, j = ev["partner"], ev["partner_id"]
            if kind == "wall":
                gap = walls(pts, cfg.world.width, cfg.world.height)[:, j].min() - r
            elif kind == "obstacle":
                gap = dist(pts)[:, j].min() - r
            else:
                assert j != i
                other = sweep(before[j], targets[j], after[j])
                gap = np.linalg.norm(pts[:, None] - other[None], axis=-1).min() - 2 * r
            assert gap <= REACH, (env.num_steps, a, ev, gap)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(
    seed=st.integers(0, 2**31 - 1),
    n_agents=st.integers(1, 12),
    density=st.sampled_from([0.0, 0.05, 0.1, 0.15, 0.2, 0.25]),
    scenario=st.sampled_from(SCENARIOS),
    crash_ends_period=st.booleans(),
    lifelong=st.booleans(),
    steps=st.integers(200, 400),
)
def test_random_rollouts_keep_the_invariants(seed, n_agents, density, scenario, crash_ends_period, lifelong,
                                             steps, obstacle_distance, walls, overlaps):
    env = parallel_env(n_agents=n_agents, obstacle_density=density, scenario=scenario,
                       crash_ends_period=crash_ends_period, lifelong=lifelong, max_steps=steps)
    obs, infos = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    turns = np.asarray(env.config.robot.turn_angles)
    L = env.config.robot.step_length
    assert set(obs) == set(infos) == set(env.agents) == set(env.possible_agents)
    for a, o in obs.items():
        assert env.observation_space(a).contains(o)
    ended = set()
    while env.agents:
        live = list(env.agents)
        actions = {a: int(rng.integers(6)) for a in live}
        before = env.positions.copy()
        targets = before.copy()
        for a, act in actions.items():
            i = env.agent_index[a]
            h = env.headings[i] + turns[act]
            targets[i] = before[i] + L * np.array([math.cos(h), math.sin(h)])
        obs, rewards, term, trunc, infos = env.step(actions)

        assert set(obs) == set(rewards) == set(term) == set(trunc) == set(infos) == set(live)
        for a in live:
            o = obs[a]
            assert np.isfinite(o).all() and math.isfinite(rewards[a])
            assert env.observation_space(a).contains(o), (a, o)
            rt = infos[a]["reward_terms"]
            assert all(math.isfinite(v) for v in rt.values())
            assert -1.0 <= rt["static"] <= 0.0 and -1.0 <= rt["dynamic"] <= 0.0 and -1.0 <= rt["goal"] <= 1.0
            done = term[a] or trunc[a]
            outcome = infos[a]["outcome"]
            period_over = done or (lifelong and outcome == "goal")
            assert ("metrics" in infos[a]) == period_over, (env.num_steps, a, infos[a])
            if period_over:
                m = infos[a]["metrics"]
                assert m["outcome"] == outcome and m["success"] == (outcome == "goal")
                assert m["steps"] >= 1 and m["path_length"] >= 0
            if done:
                assert outcome is not None
                ended.add(a)
            if trunc[a]:
                assert env.num_steps == steps and not term[a]
            if term[a]:
                assert outcome == "goal" or (outcome == "collision" and crash_ends_period)
                assert not (outcome == "goal" and lifelong)
            if outcome == "collision":
                assert infos[a]["events"]
        assert env.agents == [a for a in live if not (term[a] or trunc[a])]
        assert not env.world.in_space[[env.agent_index[a] for a in ended]].any()
        assert env.world.in_space[[env.agent_index[a] for a in env.agents]].all()

        ov = overlaps(env)
        assert max(ov.values()) < TOL, (env.num_steps, ov)
        check_events(env, infos, before, targets, obstacle_distance, walls)
        assert env.num_steps <= steps
    assert env.num_steps <= steps
    assert ended == set(env.possible_agents)
