"""Throughput benchmark: agent-steps per second of the swarm env vs MPE2's ``simple_spread``.

    python -m experiments.bench                 # 8, 32, 128, 512 agents, 5 interleaved repeats
    python -m experiments.bench --agents 8,128 --repeats 3 --seconds 0.5

Both envs take uniformly random actions in one process. Ours runs at 10 % obstacle density with 7
sonar rays per robot; the arena grows with the agent count (600 x 400 per 8 robots) so that crowding
stays the same and per-agent cost can be compared across sizes. Robots bounce off on contact and get
a new goal on arrival (``crash_ends_period=False, lifelong=True``) so every robot acts on every step
(steady state; resets are timed separately). The two envs are measured alternately, ``--repeats``
times each, and medians are reported with the ratio; MPE2's cost grows with the square of the agent
count, so its large sizes run few steps. The default rules (crashes end periods, episodes reset) are
measured ``--repeats`` times on different seeds, each run followed by a run of the peer, medians reported
(the ratio is to the peer measured alongside). The batched env against VMAS and
MAPPO's training throughput follow (``experiments.bench.vector``). The layered learner's selection + update cost per
agent-step is reported beside the env step it serves, measured in the same rounds (``experiments.bench.learner``).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time

import numpy as np

from experiments.bench.timing import int_list, rate


def swarm_runner(n_agents: int, seed: int = 0):
    import swarmpqa

    scale = math.sqrt(n_agents / 8)
    env = swarmpqa.parallel_env(n_agents=n_agents, obstacle_density=0.1, width=600 * scale, height=400 * scale,
                                crash_ends_period=False, lifelong=True, max_steps=10**9)
    t = time.perf_counter()
    env.reset(seed=seed)
    reset_ms = (time.perf_counter() - t) * 1e3
    rng = np.random.default_rng(seed)
    agents = list(env.agents)

    def step() -> int:
        acts = rng.integers(6, size=len(agents)).tolist()
        env.step(dict(zip(agents, acts)))
        return len(agents)

    for _ in range(20):
        step()
    return step, reset_ms, env


def mpe2_spread():
    """MPE2's ``simple_spread`` module (``simple_spread_v4`` in mpe2 >= 1.2, ``_v3`` before).

    Raises ``SystemExit`` naming the problem when MPE2 cannot be imported: a benchmark without its peer
    would print a table of ``nan`` ratios (run with ``--no-mpe2`` to skip the peer on purpose).
    """
    try:
        import mpe2
    except ImportError as err:
        raise SystemExit(f"experiments.bench: the MPE2 peer cannot be imported ({err}); install the [bench] "
                         "extra (pip install -e '.[bench]') or pass --no-mpe2") from err
    import importlib

    for name in ("simple_spread_v4", "simple_spread_v3"):
        try:
            return importlib.import_module(f"mpe2.{name}")
        except ImportError:
            continue
    raise SystemExit(f"experiments.bench: mpe2 {getattr(mpe2, '__version__', '?')} has neither simple_spread_v4 "
                     "nor simple_spread_v3; install a supported mpe2 (see pyproject.toml) or pass --no-mpe2")


def mpe2_runner(n_agents: int, seed: int = 0):
    env = mpe2_spread().parallel_env(N=n_agents, max_cycles=10**9)
    env.reset(seed=seed)
    agents = list(env.agents)
    spaces = [env.action_space(a) for a in agents]
    for i, sp in enumerate(spaces):
        sp.seed(seed + i)

    def step() -> int:
        env.step({a: sp.sample() for a, sp in zip(agents, spaces)})
        return len(agents)

    step()
    return step


def paper_rules_rates(n_agents: int, steps: int, seed: int = 0) -> tuple[float, float, float]:
    """The default rules (a crash ends a robot's period, robots leave, the episode resets).

    Returns agent-steps/s of the steps alone, agent-steps/s with the resets included, and the median
    warm reset time in ms.
    """
    import swarmpqa

    scale = math.sqrt(n_agents / 8)
    env = swarmpqa.parallel_env(n_agents=n_agents, obstacle_density=0.1, width=600 * scale, height=400 * scale)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    n, t_step, t_reset, resets = 0, 0.0, [], 0
    for _ in range(steps):
        if not env.agents:
            t0 = time.perf_counter()
            env.reset()
            t_reset.append(time.perf_counter() - t0)
            resets += 1
        acts = rng.integers(6, size=len(env.agents)).tolist()
        t0 = time.perf_counter()
        env.step(dict(zip(env.agents, acts)))
        t_step += time.perf_counter() - t0
        n += len(acts)
    return n / t_step, n / (t_step + sum(t_reset)), 1e3 * statistics.median(t_reset or [float("nan")])


def main(argv: list[str] | None = None) -> None:
    args, counts, worlds = _parse(argv)
    if not args.no_mpe2:
        spread = mpe2_spread()  # fails here, before any measurement, when the peer is missing
        print(f"peer: {spread.__name__}")
    if worlds:
        from experiments.bench.vector import require_vmas

        require_vmas("experiments.bench", "--worlds ''")
    print(f"OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}  (one process, random actions)")
    rows = steady_table(counts, args)
    default_rules_table(rows, args)
    batched(worlds, args)
    learner_table(rows, args)


def _parse(argv: list[str] | None) -> tuple[argparse.Namespace, list[int], list[int]]:
    """The command line: the arguments, the agent counts and the world counts (checked)."""
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--agents", default="8,32,128,512", help="comma-separated agent counts")
    p.add_argument("--repeats", type=int, default=5, help="interleaved repeats per env (median reported)")
    p.add_argument("--seconds", type=float, default=1.0, help="minimum seconds per measurement")
    p.add_argument("--no-mpe2", action="store_true", help="skip the MPE2 peer")
    p.add_argument("--rule-steps", type=int, default=None,
                   help="env steps of the default-rules loop (default max(300, 30000 / agents))")
    p.add_argument("--learner-steps", type=int, default=None,
                   help="recorded steps of the learner measurement (default 300)")
    p.add_argument("--worlds", default="1024", help="world counts of the batched-env vs VMAS table ('' skips it)")
    p.add_argument("--mappo-frames", type=int, default=6000, help="frames of each MAPPO throughput run (0 skips)")
    args = p.parse_args(argv)
    counts = int_list(p, args.agents, "--agents")
    worlds = int_list(p, args.worlds, "--worlds")
    if not counts or min(counts) < 1 or args.repeats < 1 or args.seconds <= 0 \
            or any(x is not None and x < 1 for x in (args.rule_steps, args.learner_steps)) \
            or min(worlds, default=1) < 1 or args.mappo_frames < 0:
        p.error("--agents and --worlds must be positive, --repeats >= 1, --seconds > 0, --rule-steps and "
                "--learner-steps >= 1, --mappo-frames >= 0")
    return args, counts, worlds


def steady_table(counts: list[int], args: argparse.Namespace) -> list[tuple[int, float, float, float]]:
    """Measure and print the steady-state table; its rows ``(agents, ours, MPE2, first reset ms)``."""
    rows = []
    for n in counts:
        ours, reset_ms, _ = swarm_runner(n)
        peer = None if args.no_mpe2 else mpe2_runner(n)
        a, b = [], []
        for _ in range(args.repeats):
            a.append(rate(ours, args.seconds, 5))
            if peer is not None:
                b.append(rate(peer, args.seconds if n <= 128 else args.seconds / 2, 2))
        ra, rb = statistics.median(a), (statistics.median(b) if b else float("nan"))
        rows.append((n, ra, rb, reset_ms))
        print(f"  measured n={n}", flush=True)
    base = rows[0][1] if rows else 1.0
    print()
    print("Steady state (robots bounce off on contact and get new goals: every robot acts every step):")
    print()
    print("| agents | swarmpqa agent-steps/s | MPE2 simple_spread agent-steps/s | ratio | µs per env step | "
          "per-agent rate vs first row | first reset ms |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for n, ra, rb, reset_ms in rows:
        ratio = ra / rb if rb == rb else float("nan")
        print(f"| {n} | {ra:,.0f} | {rb:,.0f} | {ratio:.1f}x | {n / ra * 1e6:,.0f} | {ra / base:.2f} | "
              f"{reset_ms:.0f} |")
    return rows


def default_rules_table(rows: list[tuple[int, float, float, float]], args: argparse.Namespace) -> None:
    """Measure and print the default rules' rates (steps only and with resets) beside MPE2."""
    print()
    print("Default rules (a crash ends a robot's period; the episode resets when all have finished):")
    print()
    print("| agents | agent-steps/s, steps only | ratio to MPE2 | agent-steps/s, resets included | ratio to MPE2 | "
          "warm reset ms | MPE2 agent-steps/s (alongside) |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for n, _, rb_steady, _ in rows:
        peer = None if args.no_mpe2 else mpe2_runner(n)
        runs, peer_rates = [], []
        for k in range(args.repeats):  # each seed's run beside a run of the peer: both see the same load
            runs.append(paper_rules_rates(n, args.rule_steps or max(300, 30000 // n), seed=k))
            if peer is not None:
                peer_rates.append(rate(peer, args.seconds if n <= 128 else args.seconds / 2, 2))
        rb = statistics.median(peer_rates) if peer_rates else rb_steady
        steps_only, with_resets = (statistics.median(r[i] for r in runs) for i in (0, 1))
        reset_ms = statistics.median(r[2] for r in runs)
        print(f"| {n} | {steps_only:,.0f} | {steps_only / rb:.1f}x | {with_resets:,.0f} | {with_resets / rb:.1f}x | "
              f"{reset_ms:.1f} | {rb:,.0f} |")


def learner_table(rows: list[tuple[int, float, float, float]], args: argparse.Namespace) -> None:
    """Measure and print the layered learner's cost beside the env step it serves."""
    try:
        from experiments.bench.learner import measure_learner
    except ImportError:
        print("learner benchmark not available (experiments.bench.learner missing)")
        return
    print()
    print("The layered learner's select + update beside the env step it serves (experiments.bench.learner, CPU time):")
    print("in a training loop (each learner step after the env step, learner-driven steady-state env above); alone")
    print("(learner steps back to back) against the random-action steady-state rate above; the crowd study's env:")
    print()
    print("| agents | learner µs per agent-step, dict methods | array methods | env µs per agent-step | "
          "learner / env | arrays / env | alone µs | alone / steady env above | crowd env: learner / env | "
          "crowd env: arrays / env |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for n, ra, _, _ in rows:
        steps = args.learner_steps or 300
        res = measure_learner(n_agents=n, steps=steps, seed=0, repeats=args.repeats)
        crowd = measure_learner(n_agents=n, steps=steps, seed=0, repeats=args.repeats, rules="crowd")
        alone = res["alone_us_per_agent_step"]
        print(f"| {n} | {res['us_per_agent_step']:.2f} | {res['array_us_per_agent_step']:.2f} | "
              f"{res['env_us_per_agent_step']:.2f} | {res['learner_to_env']:.0%} | {res['array_to_env']:.0%} | "
              f"{alone:.2f} | {alone / (1e6 / ra):.0%} | {crowd['learner_to_env']:.0%} | {crowd['array_to_env']:.0%} |")


def batched(worlds: list[int], args: argparse.Namespace) -> None:
    """The batched env against VMAS, and MAPPO on it against the PettingZoo path (``experiments.bench.vector``)."""
    from experiments.bench import vector as bench_vector

    if worlds:
        bench_vector.print_env_table(bench_vector.env_rows(worlds, args.repeats, args.seconds), 8)
    if args.mappo_frames:
        try:
            bench_vector.print_mappo(args.mappo_frames, 8)
        except ImportError as err:
            print(f"MAPPO throughput skipped ({err}): pip install -e '.[benchmarl]' and benchmarl --no-deps")


if __name__ == "__main__":
    main()
