"""The compiled step of the layered learner takes the actions and leaves the tables of the numpy formulation.

Two learners with the same seed watch the same episodes: one runs the compiled step (the learner's only
step), the other the numpy formulation of the tests (``_numpy_learner.numpy_twin``, the oracle). Every
action of every step and the tables at the end must be equal, over configurations that reach every branch
of the kernels.
"""

import numpy as np
import pytest
from _flights import flown_observations, fly_in_lockstep, symmetric_readings
from _libm_probe import libm_matches_numpy
from _numpy_learner import NumpyLayeredQAgent, numpy_twin

from swarmpqa import parallel_env
from swarmpqa.learning import make_layered

# the numpy formulation and the kernels both take libm's exp and atan2 (swarmpqa.libm): they agree bit for bit
# wherever numba does not vectorise with SVML
pytestmark = pytest.mark.skipif(not libm_matches_numpy(), reason="numba vectorises with SVML on this machine: "
                                "the numpy formulation rounds differently from the kernels there")

CONFIGS = {
    "pqa": ("pqa", {}),
    "ra": ("ra", {}),
    "pqa_all-two-neighbours": ("pqa_all", {"dynamic_neighbors": 2}),
    "pqa-fixed": ("pqa_fixed", {}),
    "boltzmann-per-robot": ("boltzmann", {"shared_table": False}),
    "greedy-preset": ("greedy", {}),
    "eps-on-policy": ("epsilon_greedy", {"off_policy": False, "epsilon": 0.3}),
    "pqa-stochastic-eval": ("pqa", {"evaluation": "stochastic"}),
    "pqa-prior-ties": ("pqa", {"greedy_fallback": "prior", "greedy_scope": "all"}),
    "pqa-no-shield-any-turn": ("pqa", {"shield": False, "turnaround": "any"}),
    "static-goal": ("pqa", {"behaviours": ("static", "goal"), "coordinator_mask": False, "override_level": 0}),
    "goal-only": ("pqa", {"behaviours": ("goal",)}),
    "dynamic-goal-no-neighbours": ("pqa_all", {"behaviours": ("dynamic", "goal"), "dynamic_neighbors": 0}),
    "static-dynamic": ("ra", {"behaviours": ("static", "dynamic")}),
    "constant-rate-per-robot": ("pqa", {"learning_rate": 0.2, "shared_table": False}),
    "constant-rate-shared": ("ra", {"learning_rate": 0.2}),
    "coordinator-eps": ("pqa", {"coordinator_strategy": "epsilon_greedy", "epsilon": 0.2, "k": 3.0}),
    "pqa-24-robots": ("pqa", {"n_agents": 24}),
    "ra-24-robots-stochastic-eval": ("ra", {"n_agents": 24, "evaluation": "stochastic"}),
    "pqa-mixed-coordinator-reward": ("pqa", {"coordinator_reward": {"task": 1.0, "goal": 0.5}}),
    "pqa-fading-prior-strong": ("pqa", {"prior_fade": 5.0}),
    "pqa-no-fading": ("pqa", {"prior_fade": 0.0}),
    "pqa_all-fading-eps-coordinator": ("pqa_all", {"coordinator_strategy": "epsilon_greedy", "epsilon": 0.1}),
}


def _pair(layout, strategy, options, seed, n_agents=6):
    env = parallel_env(n_agents=n_agents, obstacle_density=0.2, sensor_layout=layout, max_steps=80)
    fast = make_layered(env, seed=seed, strategy=strategy, **options)
    slow = numpy_twin(make_layered(env, seed=seed, strategy=strategy, **options))
    assert isinstance(slow, NumpyLayeredQAgent) and not isinstance(fast, NumpyLayeredQAgent)
    return env, fast, slow


@pytest.mark.parametrize("layout", ["front", "paper"])
@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_compiled_and_numpy_steps_agree_action_for_action(name, layout):
    strategy, options = CONFIGS[name]
    options = dict(options)
    n_agents = options.pop("n_agents", 6)
    env, fast, slow = _pair(layout, strategy, options, 3, n_agents)
    fly_in_lockstep(env, fast, slow, (100, 101, 102), training=(True, True, False))
    assert np.array_equal(fast.qtable.q, slow.qtable.q) and np.array_equal(fast.qtable.n, slow.qtable.n)
    if fast.coordinator.learns:
        assert np.array_equal(fast.coordinator.qtable.q, slow.coordinator.qtable.q)
        assert np.array_equal(fast.coordinator.qtable.n, slow.coordinator.qtable.n)


def test_compiled_context_equals_the_numpy_context_on_edge_observations():
    """Symmetric readings (F with an exact zero component), nothing in view, robots at the shield's edge."""
    env = parallel_env(n_agents=16, obstacle_density=0.2)
    agent = make_layered(env, seed=0, strategy="pqa_all", dynamic_neighbors=2)
    x = flown_observations(env, agent)
    ex = agent.extractor
    sym = symmetric_readings(x, ex)
    clear = x[:8].copy()
    clear[:, ex._ranges], clear[:, ex._kinds] = 1.0, 0.0
    x = np.vstack([x, sym, clear])
    states, allowed, applicable = agent.compiled.context(x)
    values = ex.values(x)
    ref_states = agent.encoder.encode(values)
    ref_allowed, goal_safe = agent.rules.allowed(x, values)
    assert np.array_equal(states, ref_states)
    assert np.array_equal(allowed, ref_allowed)
    assert np.array_equal(applicable, agent.coordinator.applicable(ref_states[:, len(agent.behaviours)], goal_safe))


@pytest.mark.parametrize("subtask", ["goal", "static", "dynamic"])
def test_compiled_sub_task_rule_equals_the_numpy_formulation(subtask):
    """Two-phase pre-training's rule (the sub-task's behaviour and goal approach drive, only the sub-task's
    behaviour learns, the coordinator does not) runs in the kernels with the numpy formulation's numbers."""
    env, fast, slow = _pair("front", "pqa_all", {}, 5, n_agents=6)
    for agent in (fast, slow):
        agent.subtask = subtask
    fly_in_lockstep(env, fast, slow, (200, 201))
    assert np.array_equal(fast.qtable.q, slow.qtable.q) and np.array_equal(fast.qtable.n, slow.qtable.n)
    assert np.array_equal(fast.coordinator.qtable.n, slow.coordinator.qtable.n)
    assert fast.qtable.n.sum() > 0


def test_a_coordinator_at_its_own_learning_rate_learns_in_the_kernel_as_in_numpy():
    """The coordinator's table keeps its own rate in the update kernel (its record carries it)."""
    env, fast, slow = _pair("front", "pqa", {"learning_rate": 0.2}, 7)
    for agent in (fast, slow):
        agent.coordinator.qtable.learning_rate = 0.7
    fly_in_lockstep(env, fast, slow, (300, 301), training=(True, True))
    assert np.array_equal(fast.qtable.q, slow.qtable.q)
    assert np.array_equal(fast.coordinator.qtable.q, slow.coordinator.qtable.q)
    assert fast.coordinator.qtable.n.sum() > 0


def test_a_state_encoder_with_fractional_weights_is_rejected_by_name():
    """A state is a table row: a discretiser whose terms do not sum to integers gets a clear error."""
    from swarmpqa.learning.compiled import CompiledStep
    from swarmpqa.learning.discretize import StateEncoder

    env = parallel_env(n_agents=2)
    agent = make_layered(env, seed=0)
    d = agent.discretisers[0]
    d.terms = [(c, t, w + 0.5) for c, t, w in d.terms]
    agent.encoder = StateEncoder([d], [0], agent.extractor.columns)
    with pytest.raises(ValueError, match="state encoder's term weights and biases must be integers"):
        CompiledStep(agent)
