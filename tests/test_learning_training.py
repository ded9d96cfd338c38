"""Training: a short run in a static-obstacle world really improves completion; two-phase pre-training."""

import numpy as np
import pytest

from swarmpqa import parallel_env
from swarmpqa.learning import make_layered_pqa, pretrain_behaviours
from swarmpqa.learning.training import run_period


def _completion(env, agent, seeds, options):
    done = 0
    for s in seeds:
        obs, infos = env.reset(seed=int(s), options=options)
        agent.reset(obs, infos)
        while env.agents:
            obs, _, _, _, infos = env.step(agent.act(obs, infos))
        done += infos["robot_0"]["outcome"] == "goal"
    return done / len(seeds)


def test_short_training_in_a_static_world_beats_the_untrained_policy():
    env = parallel_env(n_agents=1, obstacle_density=0.1, max_steps=150)
    env.reset(seed=0)
    options = {"keep_map": True, "start_distance": 120.0}
    agent = make_layered_pqa(env, seed=0)
    agent.train(False)
    before = _completion(env, agent, range(1000, 1030), options)
    agent.train(True)
    names = {"robot_0": "robot_0"}
    for p in range(60):
        run_period(agent, env, p, names, options)
    agent.train(False)
    after = _completion(env, agent, range(1000, 1030), options)
    assert after >= before + 0.4, (before, after)
    assert after >= 0.6


def _make_env(subtask, seed):
    if subtask == "static":
        return parallel_env(n_agents=1, obstacle_density=0.1, max_steps=60)
    if subtask == "dynamic":
        return parallel_env(n_agents=3, obstacle_density=0.0, max_steps=60)
    return parallel_env(n_agents=2, obstacle_density=0.0, max_steps=60)


def test_pretraining_trains_each_behaviour_in_its_own_world():
    env = parallel_env(n_agents=3, obstacle_density=0.1, max_steps=60)
    agent = make_layered_pqa(env, seed=0)
    seen = {}
    history = {}
    for task in ("goal", "static", "dynamic"):
        before = {b: agent.qtable.n[:, lo:lo + d.n_states].sum()
                  for b, lo, d in zip(agent.behaviours, agent.layer.offsets, agent.discretisers)}
        history.update(pretrain_behaviours(agent, _make_env, periods=3, seed=1, subtasks=[task]))
        after = {b: agent.qtable.n[:, lo:lo + d.n_states].sum()
                 for b, lo, d in zip(agent.behaviours, agent.layer.offsets, agent.discretisers)}
        seen[task] = {b for b in agent.behaviours if after[b] > before[b]}
    assert seen == {"goal": {"goal"}, "static": {"static"}, "dynamic": {"dynamic"}}
    assert agent.coordinator.qtable.n.sum() == 0  # the coordinator waits for phase two
    assert agent.pretrained and agent.subtask is None
    assert [r["period"] for r in history["static"]] == [0, 1, 2]
    # a one-robot world plays every robot of the learner in turn
    per_robot = agent.behaviour_table("static")
    assert (np.abs(per_robot).reshape(3, -1).sum(axis=1) > 0).all()


def _one_robot(subtask, seed):
    return parallel_env(n_agents=1, obstacle_density=0.1 if subtask == "static" else 0.0, max_steps=40)


def test_pretraining_defaults_and_errors():
    env = parallel_env(n_agents=1, obstacle_density=0.1, max_steps=40)
    agent = make_layered_pqa(env, seed=0)
    out = pretrain_behaviours(agent, _one_robot, periods={"goal": 1, "static": 1}, seed=0)
    assert sorted(out) == ["goal", "static"]  # no dynamic sub-task for a single robot
    with pytest.raises(ValueError, match="sub-task"):
        pretrain_behaviours(agent, _make_env, periods=1, subtasks=["crowd"])
    with pytest.raises(ValueError, match="robots"):
        pretrain_behaviours(agent, _make_env, periods=1, subtasks=["dynamic"])
    with pytest.raises(ValueError, match="periods"):
        pretrain_behaviours(agent, _make_env, periods=-1, subtasks=["goal"])
    frozen = make_layered_pqa(env, seed=0, coordination_trains_behaviours=False)
    pretrain_behaviours(frozen, _one_robot, periods=1, seed=0)
    q = frozen.qtable.q.copy()
    run_period(frozen, env, 5, {"robot_0": "robot_0"})
    assert np.array_equal(frozen.qtable.q, q) and frozen.coordinator.qtable.n.sum() > 0
