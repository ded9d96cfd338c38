"""Memory benchmark: resident-set growth of the swarm env per 100k agent-steps and per 1,000 resets.

    python -m experiments.bench.memory                      # 8 robots: 1M agent-steps, 2,000 + 1,000 resets
    python -m experiments.bench.memory --agent-steps 200000 --resets 500 --new-map-resets 100

Three loops, each in a fresh process after a warm-up as long as the loop itself (allocator pools,
numba and pymunk caches filled, the heap settled) and with a
``gc.collect()`` before every reading of the resident set size (``/proc/self/statm``):

* **steps**: one long lifelong episode (robots bounce off and get new goals, nothing resets), random
  actions; growth per 100k agent-steps, fitted over RSS samples taken every 10 % of the loop;
* **resets on a kept map** (``keep_map=True``: new starts, goals and pymunk world);
* **resets on new maps** (obstacles, free space and pymunk world all new).

A bounded env shows growth near zero (the target is under 0.1 MB per 100k agent-steps and per 1,000
resets); a per-step or per-reset leak shows as a steady slope. Linux only (reads ``/proc``).
"""

from __future__ import annotations

import argparse
import gc
import os
import subprocess
import sys

import numpy as np

_PAGE = os.sysconf("SC_PAGE_SIZE") if hasattr(os, "sysconf") else 4096


def rss_mb() -> float:
    """Resident set size of this process in MB, after a full garbage collection."""
    gc.collect()
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * _PAGE / 2**20


def _slope(xs: list[float], ys: list[float]) -> float:
    """Least-squares slope of ``ys`` over ``xs``."""
    return float(np.polyfit(np.asarray(xs, float), np.asarray(ys, float), 1)[0])


def step_growth(n_agents: int, agent_steps: int, seed: int = 0) -> tuple[float, float]:
    """(MB per 100k agent-steps, total MB) over ``agent_steps`` of one lifelong episode."""
    import swarmpqa

    env = swarmpqa.parallel_env(n_agents=n_agents, crash_ends_period=False, lifelong=True, max_steps=10**9)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    agents = list(env.agents)
    steps = max(agent_steps // n_agents, 10)

    def run(k: int) -> None:
        for _ in range(k):
            env.step(dict(zip(agents, rng.integers(6, size=len(agents)).tolist())))

    run(max(steps // 10, 1000))  # warm-up
    xs, ys = [0.0], [rss_mb()]
    for j in range(1, 11):
        run(steps // 10)
        xs.append(j * (steps // 10) * n_agents / 1e5)
        ys.append(rss_mb())
    return _slope(xs, ys), ys[-1] - ys[0]


def reset_growth(n_agents: int, resets: int, keep_map: bool, seed: int = 0) -> tuple[float, float]:
    """(MB per 1,000 resets, total MB) over ``resets`` resets, each followed by a few steps."""
    import swarmpqa

    env = swarmpqa.parallel_env(n_agents=n_agents)
    env.reset(seed=seed)
    options = {"keep_map": keep_map}

    def run(k: int) -> None:
        for _ in range(k):
            env.reset(options=options)
            for _ in range(3):
                if env.agents:
                    env.step({a: 0 for a in env.agents})

    run(max(resets, 200))  # warm-up: the heap takes ~1,500 new maps to settle (one-off growth, not a leak)
    xs, ys = [0.0], [rss_mb()]
    for j in range(1, 11):
        run(resets // 10)
        xs.append(j * (resets // 10) / 1e3)
        ys.append(rss_mb())
    return _slope(xs, ys), ys[-1] - ys[0]


LOOPS = ("steps", "kept_map", "new_maps")


def run_loop(name: str, args: argparse.Namespace) -> str:
    """One table row: the loop ``name`` measured in this process."""
    if name == "steps":
        per_100k, total = step_growth(args.agents, args.agent_steps)
        return (f"| steps: {args.agent_steps:,} agent-steps (lifelong) | {per_100k:+.3f} MB per 100k agent-steps "
                f"| {total:+.2f} MB in all |")
    keep = name == "kept_map"
    n = args.resets if keep else args.new_map_resets
    per_1k, total = reset_growth(args.agents, n, keep)
    label = "resets, kept map" if keep else "resets, new maps"
    return f"| {label}: {n:,} | {per_1k:+.3f} MB per 1,000 resets | {total:+.2f} MB in all |"


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--agents", type=int, default=8, help="robots in the env")
    p.add_argument("--agent-steps", type=int, default=1_000_000, help="agent-steps of the step loop")
    p.add_argument("--resets", type=int, default=2000, help="resets on a kept map")
    p.add_argument("--new-map-resets", type=int, default=1000, help="resets on new maps")
    p.add_argument("--loop", choices=LOOPS, help="measure one loop in this process (default: each in a fresh one)")
    args = p.parse_args(argv)
    if args.agents < 1 or args.agent_steps < 10 * args.agents or args.resets < 10 or args.new_map_resets < 10:
        p.error("--agents >= 1, --agent-steps >= 10 x agents, --resets and --new-map-resets >= 10")
    if args.loop:
        print(run_loop(args.loop, args), flush=True)
        return
    import swarmpqa

    print(f"swarmpqa from {os.path.dirname(swarmpqa.__file__)}, {args.agents} robots; each loop in a fresh "
          "process (memory one loop frees would hide another's growth)")
    common = ["--agents", str(args.agents), "--agent-steps", str(args.agent_steps), "--resets", str(args.resets),
              "--new-map-resets", str(args.new_map_resets)]
    for name in LOOPS:
        subprocess.run([sys.executable, os.path.abspath(__file__), "--loop", name, *common], check=True)


if __name__ == "__main__":
    main()
