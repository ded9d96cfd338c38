"""Throughput of the batched env against VMAS, and of MAPPO training on it against the PettingZoo path.

    python -m experiments.bench.vector                       # 1,024 worlds x 8 robots vs VMAS navigation
    python -m experiments.bench.vector --worlds 32,1024 --repeats 5 --mappo-frames 6000

Env: :func:`swarmpqa.vector_env` with ``num_envs`` worlds of 8 robots (600 x 400 arena, 10 % obstacles,
7 sonar rays), random actions, one process on one CPU thread (``torch.set_num_threads(1)`` for VMAS,
numba and numpy single-threaded). Steady state as in ``experiments.bench`` (robots bounce off on contact
and get new goals, so every robot acts every step), plus the default rules with the per-world autoreset
(crashes end periods; a world resets in the step its last robot finishes, resets counted in the time).
The peer is VMAS's ``navigation`` scenario on CPU with the same numbers of worlds and agents (discrete
actions, its default lidar), measured alternately with ours; medians of the repeats and their ratio.

MAPPO: BenchMARL's MAPPO (``examples.benchmarl_mappo.train``, the same hyper-parameters for both)
collecting from the batched env (``SwarmVectorTask``: one TorchRL env of ``n_envs`` worlds) and from
``n_envs`` padded PettingZoo envs in TorchRL's ``PettingZooWrapper`` + ``SerialEnv`` (``SwarmTask``):
frames (env steps of one world) per second of the whole run, collection and updates included.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from experiments.bench.timing import int_list, rate
from experiments.cli import limit_threads

STEADY = dict(obstacle_density=0.1, crash_ends_period=False, lifelong=True, max_steps=10**9)


def steady_batch(num_envs: int, n_agents: int = 8, seed: int = 0, options: dict | None = None, warm: int = 3):
    """A batched swarm env (``options``: the steady state unless told) reset from ``seed`` and stepped ``warm``
    times with random actions, and the generator of its actions."""
    import swarmpqa

    venv = swarmpqa.vector_env(num_envs, n_agents=n_agents, **(options or STEADY))
    venv.reset(seed=seed)
    rng = np.random.default_rng(seed)
    for _ in range(warm):
        venv.step(rng.integers(6, size=(num_envs, n_agents)))
    return venv, rng


def swarm_vector_runner(num_envs: int, n_agents: int = 8, seed: int = 0, options: dict | None = None
                        ) -> Callable[[], int]:
    """One random-action step of a batched swarm env per call (returns the robots that acted)."""
    venv, rng = steady_batch(num_envs, n_agents, seed, options)

    def step() -> int:
        _, _, _, _, infos = venv.step(rng.integers(6, size=(num_envs, n_agents)))
        return int(infos["alive"].sum())

    return step


def require_vmas(program: str, skip: str) -> None:
    """Raise ``SystemExit`` naming the problem when the VMAS peer cannot be imported (a table without
    its peer would print ``nan`` ratios); ``skip`` names the flag that leaves the table out."""
    try:
        import torch  # noqa: F401
        import vmas  # noqa: F401
    except ImportError as err:
        raise SystemExit(f"{program}: the VMAS peer cannot be imported ({err}); install the [bench] extra "
                         f"(pip install -e '.[bench]') or pass {skip}") from err


def vmas_runner(num_envs: int, n_agents: int = 8, seed: int = 0) -> Callable[[], int]:
    """One random-action step of VMAS ``navigation`` on CPU per call."""
    import torch
    import vmas

    torch.set_num_threads(1)
    env = vmas.make_env("navigation", num_envs=num_envs, device="cpu", continuous_actions=False,
                        n_agents=n_agents, seed=seed)
    env.reset()
    n_act = env.action_space[0].n
    gen = torch.Generator().manual_seed(seed)

    def step() -> int:
        env.step([torch.randint(0, n_act, (num_envs,), generator=gen) for _ in range(n_agents)])
        return num_envs * n_agents

    for _ in range(3):
        step()
    return step


def env_rows(worlds: list[int], repeats: int, seconds: float, n_agents: int = 8) -> list[tuple]:
    """(worlds, ours steady, ours default rules, VMAS) medians in agent-steps/s."""
    rows = []
    for e in worlds:
        ours = swarm_vector_runner(e, n_agents)
        rules = swarm_vector_runner(e, n_agents, options=dict(obstacle_density=0.1))
        peer = vmas_runner(e, n_agents)
        a, b, c = [], [], []
        for _ in range(repeats):
            a.append(rate(ours, seconds))
            b.append(rate(rules, seconds))
            c.append(rate(peer, seconds))
        rows.append((e, statistics.median(a), statistics.median(b), statistics.median(c)))
        print(f"  measured {e} worlds", flush=True)
    return rows


def mappo_rates(frames: int, n_envs: int, n_agents: int = 8, seed: int = 0) -> dict[str, float]:
    """Frames per second of BenchMARL MAPPO training on the batched env and on the PettingZoo path."""
    from examples.benchmarl_mappo import Args, train

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, vector in (("pettingzoo", False), ("vector", True)):
            args = Args(agents=n_agents, max_steps=100, frames=frames, frames_per_batch=max(frames // 6, 1),
                        hidden=(64, 64), eval_episodes=1, seed=seed, vector=vector, n_envs=n_envs)
            t0 = time.perf_counter()
            train(args, Path(tmp) / name)
            out[name] = frames / (time.perf_counter() - t0)
    return out


def main(argv: list[str] | None = None) -> None:
    limit_threads()
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--worlds", default="1024", help="comma-separated world counts")
    p.add_argument("--agents", type=int, default=8, help="robots (VMAS agents) per world")
    p.add_argument("--repeats", type=int, default=3, help="interleaved repeats (median reported)")
    p.add_argument("--seconds", type=float, default=2.0, help="minimum seconds per measurement")
    p.add_argument("--mappo-frames", type=int, default=6000, help="MAPPO frames per run (0: skip MAPPO)")
    p.add_argument("--mappo-envs", type=int, default=8, help="worlds MAPPO collects from at once")
    args = p.parse_args(argv)
    worlds = int_list(p, args.worlds, "--worlds")
    if not worlds or min(worlds) < 1 or args.agents < 1 or args.repeats < 1 or args.seconds <= 0 \
            or args.mappo_frames < 0 or args.mappo_envs < 1:
        p.error("--worlds, --agents, --repeats, --mappo-envs must be >= 1, --seconds > 0, --mappo-frames >= 0")
    require_vmas("experiments.bench.vector", "nothing: VMAS is this benchmark's peer")
    print_env_table(env_rows(worlds, args.repeats, args.seconds, args.agents), args.agents)
    if args.mappo_frames:
        print_mappo(args.mappo_frames, args.mappo_envs, args.agents)


def print_mappo(frames: int, n_envs: int, n_agents: int = 8) -> None:
    rates = mappo_rates(frames, n_envs, n_agents)
    print()
    print(f"MAPPO (BenchMARL, {frames} frames, {n_envs} worlds of {n_agents} robots, same hyper-parameters):")
    print()
    print("| collection env | frames/s (collection + update) | ratio |")
    print("|---|---:|---:|")
    base = rates["pettingzoo"]
    for name, label in (("pettingzoo", "PettingZooWrapper x SerialEnv"), ("vector", "batched env")):
        print(f"| {label} | {rates[name]:,.0f} | {rates[name] / base:.2f}x |")


def print_env_table(rows: list[tuple], n_agents: int) -> None:
    print()
    print(f"Batched env, {n_agents} robots per world, 1 thread (agent-steps/s, medians):")
    print()
    print("| worlds | swarmpqa steady state | swarmpqa default rules + autoreset | VMAS navigation | "
          "steady / VMAS | µs per world-step |")
    print("|---:|---:|---:|---:|---:|---:|")
    for e, a, b, c in rows:
        print(f"| {e} | {a:,.0f} | {b:,.0f} | {c:,.0f} | {a / c:.2f}x | {n_agents / a * 1e6:.1f} |")


if __name__ == "__main__":
    main()
