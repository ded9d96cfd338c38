"""The full resolved configuration of every policy a study runs, for ``config.json``.

A study names a policy and a few options (``layered`` with ``strategy="pqa"``); what decides its numbers
is the whole configuration those resolve to: every field of :class:`swarmpqa.learning.LayeredQConfig`
(``k``, ``gamma``, the learning rates, the state edges, ...), of the APF, ORCA or DQN config, or the
hyper-parameters a trainer of :mod:`policies.training` uses. :func:`resolved_config` builds the policy
(or the trainer's config) exactly as a run does and records its config dataclass field by field, so a
reader sees every number and a rerun can check it meets the same ones.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from experiments.files import json_ready


def _fields(config: Any) -> dict[str, Any]:
    return json_ready(dataclasses.asdict(config))


def policy_config(name: str, env: Any, seed: int | None = None, **options: Any) -> dict[str, Any]:
    """``{"policy", "options", "class", "config", "from_env"}`` of ``make_policy(name, env, seed,
    **options)``: the policy's config dataclass field by field (``{}`` for a policy without parameters,
    such as ``random``), a field left at ``None`` to be taken from the env (APF's ``influence``, ...)
    given the value the policy took, and named in ``from_env``."""
    from swarmpqa.policy import make_policy

    policy = make_policy(name, env, seed=seed, **options)
    config = getattr(policy, "config", None)
    fields = _fields(config) if dataclasses.is_dataclass(config) else {}
    from_env = []
    for key, value in fields.items():
        taken = getattr(policy, key, None)
        if value is None and isinstance(taken, (int, float)) and not isinstance(taken, bool):
            fields[key] = json_ready(taken)
            from_env.append(key)
    return {"policy": name, "options": json_ready(dict(options)), "class": type(policy).__name__,
            "config": fields, "from_env": from_env}


def trainer_config(name: str, budget: int, num_envs: int, n_agents: int, **options: Any) -> dict[str, Any]:
    """``{"policy", "trainer", "options", "config"}``: the hyper-parameters the trainer of ``name``
    resolves ``options`` to for a budget of ``budget`` agent-steps on ``num_envs`` worlds of ``n_agents``
    robots (DQN's exploration schedule depends on them)."""
    from swarmpqa.policy import trainer_of

    config = trainer_of(name)[1](budget, num_envs, n_agents, **options)
    return {"policy": name, "trainer": f"policies.training ({name})", "options": json_ready(dict(options)),
            "budget_agent_steps": budget, "num_envs": num_envs, "class": type(config).__name__,
            "config": _fields(config)}
