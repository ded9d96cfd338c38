"""Swarm policies other than the paper's layered Q-learner, all behind :class:`swarmpqa.policy.Policy`.

========== ====================== ==========================================================
name       module                 what it is
========== ====================== ==========================================================
``random`` :mod:`policies.random` uniform random actions (a floor for every metric)
``apf``    :mod:`policies.apf`    artificial potential field on the observation only
``orca``   :mod:`policies.orca`   ORCA through ``pyrvo``; a *privileged* baseline (reads env state)
``dqn``    :mod:`policies.dqn`    torch DQN, parameter-shared or independent, replay + target net
========== ====================== ==========================================================

Each module exposes ``make(env, seed=None, **options)`` and is registered by name in
:mod:`swarmpqa.policy`, so ``make_policy("apf", env, seed=0)`` works. The learning ones (``dqn``,
``sb3_ppo``, ``mappo``) also train on the batched env for a budget of agent-steps through one protocol,
:mod:`policies.training` (trainers :mod:`policies.dqn_trainer`, :mod:`policies.sb3_trainer`,
:mod:`policies.mappo_trainer`), and load what they saved with ``make_policy(name, env, path=...)``.
Adapters for external libraries (Stable-Baselines3 + SuperSuit, TorchRL/BenchMARL) live in :mod:`policies.sb3` and
:mod:`policies.torchrl_mappo`; the runnable training examples are ``examples/sb3_ppo.py`` and
``examples/benchmarl_mappo.py``. Importing this package imports no torch.
"""

from policies.common import nearest_action, rollout

__all__ = ["nearest_action", "rollout"]
