"""Where the time of the batched study goes: the learners' kernel calls against the env's steps.

``python -m experiments.bench.flights --agents 8,32,128 --runs 16 --periods 4`` flies ``runs`` layered PQA
learners at once (:func:`experiments.flights.fly`), each training for ``periods`` periods in its own world
(random map, 10 % obstacles, the arena growing as 600 x 400 per 8 robots above 8, so that crowding stays
constant; a crash ends a robot's period, periods of at most 400 steps), and prints per agent-step the
seconds of the learners' calls (context, selection, update: every kernel call of every learner batch),
of the env's steps (the batched env, pymunk included) and of the rest of the loop (book-keeping), and the
learners' share of the env step. The learners' seconds split by call: :class:`LearnerBatch`'s ``context``,
``select`` and ``update`` (each a compiled kernel behind a few lines of Python), timed one by one; the rest
of the learners' seconds is the loop's own Python around them. Wall-clock seconds of this process
(``time.perf_counter``); medians over ``--repeats``.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import statistics
import time
from collections.abc import Iterator

from experiments.flights import Flight, fly


def _plan(agent, seeds):
    agent.train(True)
    for s in seeds:
        yield Flight(agent, s, learn=True)
    return None


_CALLS = ("context", "select", "update")


@contextlib.contextmanager
def timed_calls() -> Iterator[dict[str, float]]:
    """Seconds spent in each of :class:`LearnerBatch`'s per-step calls while the block runs (the methods are
    wrapped for its duration, then restored)."""
    from swarmpqa.learning.batch import LearnerBatch

    spent = dict.fromkeys(_CALLS, 0.0)
    originals = {name: getattr(LearnerBatch, name) for name in _CALLS}

    def wrap(name, f):
        def timed(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return f(*args, **kwargs)
            finally:
                spent[name] += time.perf_counter() - t0
        return timed

    for name, f in originals.items():
        setattr(LearnerBatch, name, wrap(name, f))
    try:
        yield spent
    finally:
        for name, f in originals.items():
            setattr(LearnerBatch, name, f)


def measure(n_agents: int, runs: int, periods: int, seed: int = 0) -> dict[str, float]:
    """One batched flight of ``runs`` learners (see the module docstring); costs per agent-step."""
    from swarmpqa.env import parallel_env
    from swarmpqa.learning import make_layered_pqa
    from swarmpqa.vector import vector_env

    scale = max(1.0, math.sqrt(n_agents / 8))
    options = dict(n_agents=n_agents, obstacle_density=0.1, width=600.0 * scale, height=400.0 * scale,
                   max_steps=400)
    env = parallel_env(**options)
    plans = [(seed + 1000 + k, _plan(make_layered_pqa(env, seed=seed + k), range(10 * k, 10 * k + periods)))
             for k in range(runs)]
    venv = vector_env(runs, autoreset=False, metrics=True, **options)
    timing: dict = {}
    t0 = time.perf_counter()
    with timed_calls() as calls:
        fly(plans, venv, timing)
    wall = time.perf_counter() - t0
    steps = max(1, timing["agent_steps"])
    rest = timing["total"] - timing["learner"] - timing["env"]
    return {"agent_steps": steps, "learner_us": 1e6 * timing["learner"] / steps, "env_us": 1e6 * timing["env"] / steps,
            "rest_us": 1e6 * rest / steps, "share": timing["learner"] / timing["env"], "wall_s": wall,
            **{f"{name}_us": 1e6 * calls[name] / steps for name in _CALLS}}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.bench.flights", description=__doc__.splitlines()[0])
    p.add_argument("--agents", default="8,32,128", help="robots per world, comma-separated (default 8,32,128)")
    p.add_argument("--runs", type=int, default=16, help="learners flown together (default 16)")
    p.add_argument("--periods", type=int, default=4, help="training periods of each (default 4)")
    p.add_argument("--repeats", type=int, default=3, help="measurements per size, medians printed (default 3)")
    args = p.parse_args(argv)
    print("| robots | runs | agent-steps | learner us / agent-step | env us / agent-step | rest us / agent-step "
          "| learner / env step | of which context / select / update us |")
    print("|---:|---:|---:|---:|---:|---:|---:|---|")
    for n in (int(a) for a in args.agents.split(",")):
        got = [measure(n, args.runs, args.periods, seed=r) for r in range(args.repeats)]
        med = {k: statistics.median(g[k] for g in got) for k in got[0]}
        print(f"| {n} | {args.runs} | {med['agent_steps']:,.0f} | {med['learner_us']:.2f} | {med['env_us']:.2f} | "
              f"{med['rest_us']:.2f} | {100 * med['share']:.0f} % | {med['context_us']:.2f} / {med['select_us']:.2f} / "
              f"{med['update_us']:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
