"""Cost of the layered Q-learner per agent-step: selection (``act``) plus update (``learn``), whole swarm.

:func:`measure_learner` records ``steps`` real parallel steps of a swarm driven by a PQA learner, timing
the env's ``step`` on the way, then replays the recorded transitions through a fresh learner with the
same seed and times ``act`` and ``learn`` alone: first through the dict methods (the PettingZoo protocol;
each step's ``next_observations`` dict goes to the next ``act``, as a training loop passes it, so the
learner's context cache works as in real use), then through the array methods (``act_arrays`` /
``learn_arrays`` on the same rows, the interface a batched env feeds). Each replay runs twice: the first
pass touches the fresh tables' memory for the first time (reported as ``cold``), a second runs the
learner's steps back to back (``alone``: warm caches), and in the third, the steady state of a training
loop, every step of the learner follows the env stepping the same recorded actions again (reset with the
same seed, the env repeats its episodes): learner and env timed side by side under the same machine load,
each finding the caches as the other left them. The whole measurement is repeated ``repeats`` times
and medians are reported.

``rules="steady"`` is the env of ``experiments.bench``'s steady-state table (obstacle density 0.1, the
arena 600 x 400 per 8 robots, robots bounce off on contact and get a new goal on arrival, so every robot
acts every step); ``rules="crowd"`` is the crowd study's env (``experiments.crowd``'s defaults: a crash
ends a robot's period, episodes of at most 400 steps, reset when every robot has finished; the same
arena scaling above 8 robots, which the default arena cannot hold), resets excluded from the env time.

Times are the thread's CPU time (``time.thread_time``), so the time slices other jobs of a shared machine
take are not counted; costs are total time over agent-steps (robots that acted), and ``*_median_*``
figures are medians over steps of the per-step cost instead (the env's steps are not alike: a step in
which robots can touch runs the physics solver, most steps glide, so its median is well below its mean).

``python -m experiments.bench.learner --agents 8,128 --steps 300`` prints one line per swarm size.
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from typing import Any

import numpy as np

from experiments.bench.timing import timed
from swarmpqa import parallel_env
from swarmpqa.learning import make_layered_pqa
from swarmpqa.learning.behaviours import TERMS

RULES = ("steady", "crowd")


def _clock() -> float:
    """This thread's CPU seconds: the time the other jobs of a shared machine take is not counted."""
    return time.thread_time_ns() * 1e-9


def _env(n_agents: int, rules: str = "steady") -> Any:
    scale = max(1.0, math.sqrt(n_agents / 8))
    if rules == "steady":
        return parallel_env(n_agents=n_agents, obstacle_density=0.1, width=600.0 * scale, height=400.0 * scale,
                            max_steps=10**6, crash_ends_period=False, lifelong=True)
    return parallel_env(n_agents=n_agents, obstacle_density=0.1, width=600.0 * scale, height=400.0 * scale,
                        scenario="random", max_steps=400)


def _record(n_agents: int, steps: int, seed: int, rules: str) -> tuple[Any, list, list[float]]:
    """``steps`` env steps driven by a training PQA learner: the transitions and each step's env time."""
    env = _env(n_agents, rules)
    agent = make_layered_pqa(env, seed=seed)
    obs, infos = env.reset(seed=seed)
    agent.reset(obs, infos)
    record, env_times = [], []
    for _ in range(steps):
        if not env.agents:
            obs, infos = env.reset()
            agent.reset(obs, infos)
            record.append(None)  # an episode boundary
        actions = agent.act(obs, infos)
        t0 = _clock()
        nxt, rew, term, trunc, nxt_infos = env.step(actions)
        env_times.append(_clock() - t0)
        agent.learn(obs, actions, rew, nxt, term, trunc, nxt_infos)
        record.append((obs, infos, actions, rew, nxt, term, trunc, nxt_infos))
        obs, infos = nxt, nxt_infos
    return env, record, env_times


def _as_arrays(env: Any, record: list) -> list:
    """The recorded transitions as the array methods take them (rows of the robots that acted)."""
    out = []
    for step in record:
        if step is None:
            out.append(None)
            continue
        _, _, actions, _, nxt, term, trunc, nxt_infos = step
        names = list(actions)
        obs = step[0]
        out.append((np.stack([obs[a] for a in names]), np.array([actions[a] for a in names], np.int64),
                    np.array([[nxt_infos[a]["reward_terms"][t] for t in TERMS] for a in names]),
                    np.stack([nxt[a] for a in names]), np.array([term[a] for a in names]),
                    np.array([trunc[a] for a in names]), np.array([env.agent_index[a] for a in names])))
    return out


def _replay(agent: Any, record: list, env: Any = None, seed: int = 0) -> tuple[list[float], list[float], list[float]]:
    """Per-step seconds of ``act``, of ``learn`` (the dict methods) and, when ``env`` is given, of the env
    stepping the recorded actions again just before (the env is reset with ``seed``: the same episodes)."""
    acts, learns, envs = [], [], []
    fresh = True
    if env is not None:
        env.reset(seed=seed)
    for step in record:
        if step is None:
            fresh = True
            if env is not None:
                env.reset()
            continue
        o, inf, actions, rew, nxt, term, trunc, nxt_inf = step
        if env is not None:
            envs.append(timed(env.step, actions, clock=_clock))
        if fresh:
            agent.reset(o, inf)
            fresh = False
        acts.append(timed(agent.act, o, inf, clock=_clock))
        learns.append(timed(agent.learn, o, actions, rew, nxt, term, trunc, nxt_inf, clock=_clock))
    return acts, learns, envs


def _replay_arrays(agent: Any, rows: list, record: list | None = None, env: Any = None,
                   seed: int = 0) -> tuple[list[float], list[float], list[float]]:
    """Per-step seconds of ``act_arrays``, of ``learn_arrays`` on the same transitions and, when ``env`` is
    given, of the env stepping the recorded actions (of ``record``) again just before."""
    acts, learns, envs = [], [], []
    if env is not None:
        env.reset(seed=seed)
    for k, step in enumerate(rows):
        if step is None:
            if env is not None:
                env.reset()
            continue
        if env is not None:
            envs.append(timed(env.step, record[k][2], clock=_clock))
        x, actions, terms, nx, term, trunc, robots = step
        acts.append(timed(agent.act_arrays, x, robots, clock=_clock))
        learns.append(timed(agent.learn_arrays, x, actions, terms, nx, term, trunc, robots, clock=_clock))
    return acts, learns, envs


def _median(live: np.ndarray, *parts: list[float]) -> float:
    """µs per agent-step: the median over steps of the summed ``parts``' seconds per robot that acted."""
    return float(np.median(np.sum(parts, axis=0) / live)) * 1e6


def _mean(live: np.ndarray, *parts: list[float]) -> float:
    """µs per agent-step: the summed ``parts``' seconds over all steps per robot-step."""
    return float(np.sum(parts) / live.sum()) * 1e6


def measure_learner(n_agents: int, steps: int, seed: int, repeats: int = 3, rules: str = "steady") -> dict[str, Any]:
    """µs per agent-step of the layered PQA learner's ``act`` + ``learn`` on recorded steps, beside the env's.

    Returns ``n_agents``, ``steps``, ``rules``, ``mean_live`` (robots per step), ``env_us_per_agent_step``,
    ``us_per_agent_step`` (dict methods, tables warm), ``act_us_per_agent_step``, ``learn_us_per_agent_step``,
    ``cold_us_per_agent_step`` (the first replay, fresh tables), ``alone_us_per_agent_step`` (warm, the
    learner's steps back to back: caches hold only the learner), ``array_us_per_agent_step`` (the array
    methods, warm, beside the env), ``learner_to_env`` and ``array_to_env`` (warm learner / env, each
    step beside the env's: what a training loop pays), and the per-step medians
    ``median_env_us_per_agent_step`` and ``median_us_per_agent_step``; each the median over ``repeats``
    rounds.
    """
    for name, v, lo in (("n_agents", n_agents, 1), ("steps", steps, 1), ("repeats", repeats, 1)):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise ValueError(f"{name} must be an int >= {lo}, got {v!r}")
    if rules not in RULES:
        raise ValueError(f"rules must be one of {RULES}, got {rules!r}")
    rounds = []
    for _ in range(repeats):
        env, record, _ = _record(n_agents, steps, seed, rules)
        per = np.asarray([len(s[2]) for s in record if s is not None], float)
        agent = make_layered_pqa(env, seed=seed)
        cold = _replay(agent, record)[:2]  # fresh tables: their memory is touched for the first time
        alone = _replay(agent, record)[:2]  # warm, the learner's steps back to back (no env step between)
        act, learn, env_d = _replay(agent, record, env, seed)  # warm, each step beside the env's
        rows = _as_arrays(env, record)
        by_array = make_layered_pqa(env, seed=seed)
        _replay_arrays(by_array, rows)
        a_act, a_learn, env_a = _replay_arrays(by_array, rows, record, env, seed)
        rounds.append({"env": _mean(per, env_d), "act": _mean(per, act), "learn": _mean(per, learn),
                       "total": _mean(per, act, learn), "cold": _mean(per, *cold), "array": _mean(per, a_act, a_learn),
                       "alone": _mean(per, *alone),
                       "ratio": (sum(act) + sum(learn)) / sum(env_d),
                       "array_ratio": (sum(a_act) + sum(a_learn)) / sum(env_a),
                       "median_env": _median(per, env_d), "median_total": _median(per, act, learn),
                       "live": float(per.mean())})
    m = {k: statistics.median(r[k] for r in rounds) for k in rounds[0]}
    return {"n_agents": n_agents, "steps": steps, "rules": rules, "mean_live": m["live"],
            "env_us_per_agent_step": m["env"], "us_per_agent_step": m["total"], "act_us_per_agent_step": m["act"],
            "learn_us_per_agent_step": m["learn"], "cold_us_per_agent_step": m["cold"],
            "array_us_per_agent_step": m["array"], "alone_us_per_agent_step": m["alone"],
            "learner_to_env": m["ratio"], "array_to_env": m["array_ratio"],
            "median_env_us_per_agent_step": m["median_env"], "median_us_per_agent_step": m["median_total"]}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agents", default="8,128", help="comma-separated swarm sizes (default 8,128)")
    parser.add_argument("--steps", type=int, default=300, help="recorded parallel steps per size")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved rounds (medians reported)")
    parser.add_argument("--rules", choices=RULES, default="steady", help="the env's rules (see the module doc)")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        sizes = [int(s) for s in args.agents.split(",") if s.strip()]
    except ValueError:
        parser.error(f"--agents must be comma-separated ints, got {args.agents!r}")
    for n in sizes:
        r = measure_learner(n, args.steps, args.seed, args.repeats, args.rules)
        print(f"{n:4d} agents ({args.rules}, {r['mean_live']:.1f} live): learner {r['us_per_agent_step']:6.2f} "
              f"us/agent-step (act {r['act_us_per_agent_step']:.2f}, learn {r['learn_us_per_agent_step']:.2f}; "
              f"cold {r['cold_us_per_agent_step']:.2f}; alone {r['alone_us_per_agent_step']:.2f}; arrays "
              f"{r['array_us_per_agent_step']:.2f}); env "
              f"{r['env_us_per_agent_step']:6.2f}; learner/env {100 * r['learner_to_env']:.1f} % "
              f"(arrays {100 * r['array_to_env']:.1f} %; per-step medians: learner "
              f"{r['median_us_per_agent_step']:.2f}, env {r['median_env_us_per_agent_step']:.2f})")


if __name__ == "__main__":
    main()
