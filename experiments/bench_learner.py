"""Cost of the layered Q-learner per agent-step: selection (``act``) plus update (``learn``), whole swarm.

:func:`measure_learner` first records ``steps`` real parallel steps of a swarm driven by a PQA learner
(obstacle density 0.1; robots keep going after contacts and get a new goal on arrival, so the swarm size
stays ``n_agents``; the arena grows when ``n_agents`` would not fit the default one), timing the env's
``step`` on the way. It then replays the recorded transitions through a fresh learner with the same seed
and times ``act`` and ``learn`` alone. The replay passes each step's ``next_observations`` dict to the
next ``act``, as a training loop does, so the learner's feature cache works as in real use. The
recording is replayed twice: the first pass touches the fresh tables' memory for the first time (a
one-off cost of a new learner, reported as ``cold``), the second is the steady state that a long
training run sees.

``python -m experiments.bench_learner --agents 8,128 --steps 300`` prints one line per swarm size.
"""

from __future__ import annotations

import argparse
import math
import time
from typing import Any

from swarmpqa import parallel_env
from swarmpqa.learning import make_layered_pqa


def _env(n_agents: int, seed: int) -> Any:
    density, radius, clearance = 0.1, 5.0, 4.0
    need = 2 * n_agents * math.pi * (2 * radius + clearance) ** 2 * 3 / (1 - density)
    scale = max(1.0, math.sqrt(1.25 * need / (600.0 * 400.0)))
    return parallel_env(n_agents=n_agents, obstacle_density=density, width=600.0 * scale, height=400.0 * scale,
                        max_steps=10**6, crash_ends_period=False, lifelong=True)


def measure_learner(n_agents: int, steps: int, seed: int) -> dict[str, Any]:
    """µs per agent-step of ``act`` + ``learn`` of the layered PQA learner on recorded observations.

    Returns ``n_agents``, ``steps``, ``us_per_agent_step`` (act + learn, tables warm: the second replay
    of the recording), ``act_us_per_agent_step``, ``learn_us_per_agent_step``, ``cold_us_per_agent_step``
    (the first replay, on fresh tables whose memory is touched for the first time),
    ``env_us_per_agent_step`` (the env's own step, measured while recording) and ``learner_to_env``
    (warm learner / env).
    """
    if isinstance(n_agents, bool) or not isinstance(n_agents, int) or n_agents < 1:
        raise ValueError(f"n_agents must be an int >= 1, got {n_agents!r}")
    if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
        raise ValueError(f"steps must be an int >= 1, got {steps!r}")
    env = _env(n_agents, seed)
    agent = make_layered_pqa(env, seed=seed)
    obs, infos = env.reset(seed=seed)
    agent.reset(obs, infos)
    record = []
    env_time = 0.0
    agent_steps = 0
    for _ in range(steps):
        actions = agent.act(obs, infos)
        t0 = time.perf_counter()
        nxt, rew, term, trunc, nxt_infos = env.step(actions)
        env_time += time.perf_counter() - t0
        agent.learn(obs, actions, rew, nxt, term, trunc, nxt_infos)
        record.append((obs, infos, actions, rew, nxt, term, trunc, nxt_infos))
        agent_steps += len(actions)
        obs, infos = nxt, nxt_infos
        if not env.agents:
            break

    fresh = make_layered_pqa(env, seed=seed)
    us = 1e6 / max(agent_steps, 1)
    cold = _replay(fresh, record)  # first touches of the fresh tables (page faults) included
    act_time, learn_time = _replay(fresh, record)  # the steady state of a long training run
    out = {
        "n_agents": n_agents,
        "steps": len(record),
        "us_per_agent_step": (act_time + learn_time) * us,
        "act_us_per_agent_step": act_time * us,
        "learn_us_per_agent_step": learn_time * us,
        "cold_us_per_agent_step": sum(cold) * us,
        "env_us_per_agent_step": env_time * us,
    }
    out["learner_to_env"] = out["us_per_agent_step"] / max(out["env_us_per_agent_step"], 1e-12)
    return out


def _replay(agent: Any, record: list) -> tuple[float, float]:
    """Seconds spent in ``act`` and in ``learn`` replaying ``record`` through ``agent``."""
    agent.reset(record[0][0], record[0][1])
    act_time = learn_time = 0.0
    for o, inf, actions, rew, nxt, term, trunc, nxt_inf in record:
        t0 = time.perf_counter()
        agent.act(o, inf)
        t1 = time.perf_counter()
        agent.learn(o, actions, rew, nxt, term, trunc, nxt_inf)
        t2 = time.perf_counter()
        act_time += t1 - t0
        learn_time += t2 - t1
    return act_time, learn_time


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", default="8,128", help="comma-separated swarm sizes (default 8,128)")
    parser.add_argument("--steps", type=int, default=300, help="recorded parallel steps per size")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        sizes = [int(s) for s in args.agents.split(",") if s.strip()]
    except ValueError:
        parser.error(f"--agents must be comma-separated ints, got {args.agents!r}")
    for n in sizes:
        r = measure_learner(n, args.steps, args.seed)
        print(f"{n:4d} agents: learner {r['us_per_agent_step']:7.2f} us/agent-step (act "
              f"{r['act_us_per_agent_step']:.2f}, learn {r['learn_us_per_agent_step']:.2f}; cold "
              f"{r['cold_us_per_agent_step']:.2f}); env {r['env_us_per_agent_step']:7.2f}; "
              f"learner/env {100 * r['learner_to_env']:.1f} %")


if __name__ == "__main__":
    main()
