"""Long random rollouts over random configurations with invariants checked after every step."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from swarmpqa import parallel_env
from swarmpqa.config import SCENARIOS, SENSOR_LAYOUTS

TOL = 0.3  # deepest overlap any robot may end a step with


def check_events(env, infos, before, obstacle_distance, walls):
    """Every contact partner was within reach of the robot at some moment of this step.

    A robot's path in one step is at most ``step_length`` long (no restitution, no friction: contacts
    only take speed away) plus the solver's push-outs, each less than a sub-step's move; at the
    contact it was a radius from the partner. So the rim gaps to the partner at the start and at the
    end of the step add up to at most that path length (an ellipse around the path; for two robots,
    twice the step). Measured over 36 700 contacts of random rollouts, the excess over
    ``step_length`` stayed below 1.5; a contact remembered from an earlier step breaks the bound by
    about a whole step or more.
    """
    cfg = env.config
    r, L = cfg.robot.radius, cfg.robot.step_length
    slack = L / cfg.robot.n_substeps + 0.5
    after = env.positions
    dist = obstacle_distance(env.world.obstacles) if env.world.obstacles else None
    for a, info in infos.items():
        i = env.agent_index[a]
        ends = np.stack([before[i], after[i]])
        for ev in info["events"]:
            kind, j = ev["partner"], ev["partner_id"]
            if kind == "wall":
                excess = (walls(ends, cfg.world.width, cfg.world.height)[:, j] - r).sum() - L
            elif kind == "obstacle":
                excess = (dist(ends)[:, j] - r).sum() - L
            else:
                assert j != i and env.possible_agents[j] in infos  # the partner was live this step
                gaps = np.linalg.norm(np.stack([before[j], after[j]]) - ends, axis=1) - 2 * r
                excess = gaps.sum() - 2 * L
            assert excess <= slack, (env.num_steps, a, ev, excess)


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(
    seed=st.integers(0, 2**31 - 1),
    n_agents=st.integers(1, 12),
    density=st.sampled_from([0.0, 0.05, 0.1, 0.15, 0.2, 0.25]),
    scenario=st.sampled_from(SCENARIOS),
    crash_ends_period=st.booleans(),
    lifelong=st.booleans(),
    steps=st.integers(200, 400),
    sensor_layout=st.sampled_from(SENSOR_LAYOUTS),
)
def test_random_rollouts_keep_the_invariants(seed, n_agents, density, scenario, crash_ends_period, lifelong,
                                             steps, sensor_layout, obstacle_distance, walls, overlaps):
    env = parallel_env(n_agents=n_agents, obstacle_density=density, scenario=scenario,
                       crash_ends_period=crash_ends_period, lifelong=lifelong, max_steps=steps,
                       sensor_layout=sensor_layout)
    obs, infos = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    assert set(obs) == set(infos) == set(env.agents) == set(env.possible_agents)
    for a, o in obs.items():
        assert env.observation_space(a).contains(o)
    ended = set()
    while env.agents:
        live = list(env.agents)
        actions = {a: int(rng.integers(6)) for a in live}
        before = env.positions.copy()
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
        check_events(env, infos, before, obstacle_distance, walls)
        assert env.num_steps <= steps
    assert env.num_steps <= steps
    assert ended == set(env.possible_agents)
