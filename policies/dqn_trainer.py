"""The project's DQN (:mod:`policies.dqn`) trained on the batched env, one parallel step of every world
at a time.

Every step, the live robots of all worlds act epsilon-greedily through :meth:`DQNPolicy.act_rows` and
their transitions go to :meth:`DQNPolicy.learn_rows` (a world that finished in the step contributes
its robots' last observations from ``infos["final_obs"]``; truncation bootstraps, termination does not),
which stores them and takes ``gradient_steps`` updates every ``train_every`` steps. One batched step
counts as one of DQN's env steps, so the exploration rate decays linearly over the first
``exploration_fraction`` of the budget (counted as if every robot slot were live: a little later when
robots finish early).

:func:`train` is the trainer of :mod:`policies.training` for ``"dqn"``: its options are
``exploration_fraction`` and any :class:`policies.dqn.DQNConfig` field (``shared=False`` gives robot
``i`` of every world its own learner).
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np

from policies.dqn import DQNConfig, DQNPolicy
from policies.training import Session, Snapshot
from swarmpqa import validation as check


def config_for(budget: int, num_envs: int, n_agents: int, exploration_fraction: float = 0.5,
               **options: Any) -> DQNConfig:
    """The :class:`DQNConfig` :func:`train` resolves for a budget of ``budget`` agent-steps on ``num_envs``
    worlds of ``n_agents`` robots: ``options`` over the defaults, the exploration rate decaying over the
    first ``exploration_fraction`` of the budget unless ``eps_decay_steps`` is given."""
    frac = check.number(exploration_fraction, "dqn.exploration_fraction", lo=0, hi=1, lo_open=True)
    options = {"eps_decay_steps": max(1, round(frac * budget / (num_envs * n_agents))), **options}
    return DQNConfig.from_options(options)


def train(session: Session, seed: int, exploration_fraction: float = 0.5, **options: Any) -> Snapshot:
    """Train DQN on ``session.env`` (a batched env with autoreset) until the budget is spent."""
    venv = session.env
    E, N = venv.num_envs, venv.n_agents
    space = venv.single_observation_space
    agents = [f"robot_{i}" for i in range(N)]
    policy = DQNPolicy(agents, space.low, space.high, int(venv.single_action_space.n),
                       config_for(session.budget, E, N, exploration_fraction, **options), seed=seed)
    buffers = {id(ln.buffer): ln.buffer for ln in policy.learners}  # a snapshot shares them: it never learns

    def snapshot(target_env: Any) -> DQNPolicy:
        frozen = copy.deepcopy(policy, dict(buffers))
        frozen.env = target_env
        frozen.train(False)
        return frozen

    obs, _ = venv.reset()
    session.report(snapshot)
    while not session.done:
        live = np.flatnonzero(venv.alive.reshape(-1))  # slots that act, w * N + i
        learner = np.zeros(len(live), np.int64) if policy.config.shared else live % N
        rows = obs.reshape(E * N, -1)[live]
        acts = policy.act_rows(rows, learner)
        actions = np.zeros(E * N, np.int64)
        actions[live] = acts
        obs, rew, term, _, infos = venv.step(actions.reshape(E, N))
        nxt = np.where(infos["_final_obs"][:, None, None], infos["final_obs"], obs).reshape(E * N, -1)[live]
        policy.learn_rows(rows, learner, acts, rew.reshape(-1)[live], nxt, term.reshape(-1)[live])
        session.report(snapshot)
    return snapshot
