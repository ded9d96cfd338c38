"""The paper's two training phases: basic behaviours first, each in its own sub-task world.

:func:`pretrain_behaviours` is phase one. For each sub-task it builds a world with
``make_env(subtask, seed)`` and runs ``periods`` training periods in it:

* ``"goal"`` -- an open field (no obstacles, one or more robots): goal approach drives and learns;
* ``"static"`` -- static obstacles only (one robot is typical): static avoidance drives whenever the
  fixed-priority rule sees a static danger, goal approach otherwise; only static avoidance learns;
* ``"dynamic"`` -- robots only (no obstacles, at least two robots): the same with dynamic avoidance.

The default order is goal, static, dynamic, so the later worlds are crossed by robots that already head
for their goals. A sub-task world may hold fewer robots than the learner drives: its robot ``j`` plays
the learner's robot ``(j + p * m) % n`` in period ``p`` (``m`` robots in the world, ``n`` in the learner),
so every robot's table gets its share. Afterwards ``agent.pretrained`` is set; phase two is ordinary
training (``act``/``learn`` on the full task), in which the coordinator learns and the behaviours keep
learning unless ``coordination_trains_behaviours`` is off.

Example::

    def make_env(subtask, seed):
        density = 0.1 if subtask == "static" else 0.0
        n = 4 if subtask == "dynamic" else 1
        return parallel_env(n_agents=n, obstacle_density=density, max_steps=500)

    history = pretrain_behaviours(agent, make_env, periods=50, seed=0)
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

SUBTASKS = ("goal", "static", "dynamic")
SCHEDULES = ("online", "two_phase")  # online: everything learns on the full task from the start
PHASE_TWO = ("fine_tune", "frozen")  # in phase two the behaviours keep learning, or stay as phase one left them


def _rename(d: Mapping[str, Any], names: Mapping[str, str]) -> dict[str, Any]:
    return {names[k]: v for k, v in d.items()}


def run_period(agent: Any, env: Any, seed: int | None, names: Mapping[str, str],
               options: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """One training period of ``agent`` on ``env`` with env robot ``k`` acting as agent robot ``names[k]``.

    Returns ``{"steps", "agent_steps", "completion", "collisions"}``: world steps, steps of live robots,
    and the shares of the env's robots that arrived and crashed.
    """
    back = {v: k for k, v in names.items()}
    obs, infos = env.reset(seed=seed, options=dict(options) if options else None)
    o, inf = _rename(obs, names), _rename(infos, names)
    agent.reset(o, inf)
    outcomes: dict[str, str | None] = {}
    steps = agent_steps = 0
    while env.agents:
        acts = agent.act(o, inf)
        agent_steps += len(acts)
        nxt, rew, term, trunc, infos = env.step({back[a]: v for a, v in acts.items()})
        o2, inf = _rename(nxt, names), _rename(infos, names)
        agent.learn(o, acts, _rename(rew, names), o2, _rename(term, names), _rename(trunc, names), inf)
        for a in acts:
            if inf[a].get("outcome") is not None:
                outcomes[a] = inf[a]["outcome"]
        o = o2
        steps += 1
    n = max(len(names), 1)
    return {"steps": steps, "agent_steps": agent_steps, "completion": sum(v == "goal" for v in outcomes.values()) / n,
            "collisions": sum(v == "collision" for v in outcomes.values()) / n}


def pretrain_behaviours(agent: Any, make_env: Callable[[str, int], Any], periods: int | Mapping[str, int],
                        seed: int | None = None, subtasks: Sequence[str] | None = None,
                        reset_options: Mapping[str, Any] | None = None) -> dict[str, list[dict[str, Any]]]:
    """Phase one of two-phase training (see the module docstring); returns per-period stats per sub-task.

    ``periods`` is one count for every sub-task or a dict per sub-task; ``subtasks`` defaults to those of
    (goal, static, dynamic) whose behaviour the agent has, without dynamic for a single-robot learner;
    ``reset_options`` go to every ``env.reset``.
    """
    if subtasks is None:
        subtasks = [s for s in SUBTASKS if s in agent.behaviours
                    and not (s == "dynamic" and len(agent.agent_names) < 2)]
    for s in subtasks:
        if s not in SUBTASKS:
            raise ValueError(f"unknown sub-task {s!r}; known: {SUBTASKS}")
        if s not in agent.behaviours:
            raise ValueError(f"sub-task {s!r} trains a behaviour this learner lacks ({agent.behaviours})")
    if "goal" not in agent.behaviours and any(s != "goal" for s in subtasks):
        raise ValueError("static and dynamic sub-tasks let goal approach drive between dangers: "
                         "enable 'goal'")
    counts = {s: periods for s in subtasks} if not isinstance(periods, Mapping) else dict(periods)
    for s in subtasks:
        c = counts.get(s)
        if isinstance(c, bool) or not isinstance(c, (int, np.integer)) or c < 0:
            raise ValueError(f"periods for sub-task {s!r} must be an int >= 0, got {c!r}")
    seqs = np.random.SeedSequence(seed).spawn(len(subtasks))
    history: dict[str, list[dict[str, Any]]] = {}
    was_training = agent.training
    agent.train(True)
    try:
        for s, ss in zip(subtasks, seqs):
            env_seed, *period_seeds = ss.generate_state(1 + counts[s]).tolist()
            env = make_env(s, int(env_seed))
            own = list(getattr(env, "unwrapped", env).possible_agents)
            n, m = len(agent.agent_names), len(own)
            if m > n:
                raise ValueError(f"sub-task world {s!r} has {m} robots, the learner drives only {n}")
            agent.subtask = s
            rows = []
            for p, ps in enumerate(period_seeds):
                names = {a: agent.agent_names[(j + p * m) % n] for j, a in enumerate(own)}
                rows.append({"period": p, **run_period(agent, env, int(ps), names, reset_options)})
            history[s] = rows
    finally:
        agent.subtask = None
        agent.train(was_training)
    agent.pretrained = True
    return history
