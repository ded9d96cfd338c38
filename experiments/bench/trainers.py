"""How fast each deep trainer learns from the batched env: training agent-steps per second.

``python -m experiments.bench.trainers --worlds 4,16,64 --steps 30000 --repeats 3`` trains every policy with
a trainer (:func:`swarmpqa.policy.trainable_policies`: MAPPO, SB3 PPO, DQN) for ``--steps`` agent-steps on
``--worlds`` worlds of the batched env (random map, 10 % obstacles, 8 robots, episodes of at most 400
steps; every world on one map, tasks from a seeded stream, as the crowd study trains them), through
:func:`policies.training.train`, and prints the agent-steps per second of training (the session's own
clock: the reports' time left out) and the updates made. The trainers interleave within each repeat;
medians over ``--repeats``. Trainer options (``--trainer POLICY:KEY=VALUE,...``) as in the crowd study.

``--benchmarl`` adds our MAPPO trainer against BenchMARL's own MAPPO (``examples.benchmarl_mappo.train``) on
the same batched env, in frames (world-steps) per second: the same worlds, 64 steps of every world per
collection, 4 epochs of 4 minibatches over it, 64x64 MLPs, a centralised critic, and BenchMARL flying as
many frames as ours did; ours on the session's clock, BenchMARL's over its whole ``train`` call (set-up
included, a few percent of it).
"""

from __future__ import annotations

import argparse
import itertools
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from experiments import cli, variants


def measure(name: str, worlds: int, steps: int, options: dict[str, Any], seed: int = 0) -> dict[str, float]:
    """One training run of ``name``: agent-steps flown, seconds of training, updates."""
    from policies.training import train
    from swarmpqa.policy import policy_entry
    from swarmpqa.vector import vector_env

    tasks = itertools.count(1000)
    venv = vector_env(worlds, 8, obstacle_density=0.1, max_steps=400, autoreset=policy_entry(name).autoreset,
                      tasks=lambda w: (next(tasks), {"keep_map": True}))
    venv.reset(seed=[seed + 3] * worlds)
    result = train(name, venv, seed, steps, lambda progress, snapshot: None, **options)
    p = result.progress
    return {"agent_steps": p.agent_steps, "seconds": p.seconds, "updates": p.updates}


STEPS_PER_BATCH = 64  # MAPPOTrainConfig's default: steps of every world per collection


def benchmarl_pair(worlds: int, steps: int, seed: int = 0) -> tuple[float, float]:
    """Frames per second of our MAPPO trainer and of BenchMARL's MAPPO, the same collection and updates."""
    from examples.benchmarl_mappo import Args, train

    per_batch = STEPS_PER_BATCH * worlds
    ours = measure("mappo", worlds, steps, {"minibatch_size": max(per_batch // 4, 1)}, seed)
    frames = int(ours["updates"]) * per_batch  # the collections ours trained on
    args = Args(agents=8, density=0.1, max_steps=400, frames=max(frames, per_batch), frames_per_batch=per_batch,
                hidden=(64, 64), eval_episodes=1, seed=seed, vector=True, n_envs=worlds)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        train(args, Path(tmp))
        theirs = args.frames / (time.perf_counter() - t0)
    return frames / ours["seconds"], theirs


def main(argv: list[str] | None = None) -> int:
    cli.limit_threads()
    from swarmpqa.policy import trainable_policies

    parser = argparse.ArgumentParser(prog="python -m experiments.bench.trainers", description=__doc__.splitlines()[0])
    parser.add_argument("--policy", type=cli.list_of(str, "policy"), default=None,
                        help="trainers to time (default: every policy with a trainer)")
    parser.add_argument("--worlds", type=cli.list_of(int, "world count", lo=1, hi=4096), default=[4, 16, 64])
    parser.add_argument("--steps", type=cli.bounded_int(1, 10**9), default=30_000, help="agent-steps per run")
    parser.add_argument("--repeats", type=cli.bounded_int(1, 100), default=3)
    parser.add_argument("--trainer", action="append", default=[], metavar="POLICY:KEY=VALUE[,KEY=VALUE]")
    parser.add_argument("--benchmarl", action="store_true",
                        help="also our MAPPO against BenchMARL's MAPPO on the batched env, frames/s")
    args = parser.parse_args(argv)
    names = args.policy or list(trainable_policies())
    for name in names:
        if name not in trainable_policies():
            parser.error(f"--policy: {name} has no trainer ({', '.join(trainable_policies())} do)")
    options: dict[str, dict[str, Any]] = {}
    for text in args.trainer:
        name, _, items = text.partition(":")
        options[name] = {k: variants.literal(v) for k, _, v in (i.partition("=") for i in items.split(","))}
    print(f"training agent-steps per second (8 robots, 10 % obstacles, {args.steps:,} agent-steps a run; "
          f"medians of {args.repeats})")
    print("| trainer | worlds | agent-steps/s | seconds | updates |")
    print("|---|---:|---:|---:|---:|")
    for worlds in args.worlds:
        runs: dict[str, list[dict[str, float]]] = {n: [] for n in names}
        for _ in range(args.repeats):
            for name in names:
                runs[name].append(measure(name, worlds, args.steps, options.get(name, {})))
        for name in names:
            rate = statistics.median(r["agent_steps"] / r["seconds"] for r in runs[name])
            secs = statistics.median(r["seconds"] for r in runs[name])
            upd = statistics.median(r["updates"] for r in runs[name])
            print(f"| {name} | {worlds} | {rate:,.0f} | {secs:.1f} | {upd:.0f} |", flush=True)
    if args.benchmarl:
        print_benchmarl(args.worlds, args.steps, args.repeats)
    return 0


def print_benchmarl(worlds: list[int], steps: int, repeats: int) -> None:
    """The table of :func:`benchmarl_pair`, medians of ``repeats`` (the two alternate within a repeat)."""
    from importlib.metadata import version

    print()
    print(f"MAPPO frames (world-steps) per second on the batched env, ours vs BenchMARL {version('benchmarl')} "
          f"(8 robots, {STEPS_PER_BATCH} steps a world per collection, 4 x 4 minibatches; medians of {repeats})")
    print("| worlds | ours frames/s | BenchMARL frames/s | ours / BenchMARL |")
    print("|---:|---:|---:|---:|")
    for w in worlds:
        pairs = [benchmarl_pair(w, steps) for _ in range(repeats)]
        ours, theirs = (statistics.median(p[i] for p in pairs) for i in (0, 1))
        print(f"| {w} | {ours:,.0f} | {theirs:,.0f} | {ours / theirs:.2f}x |", flush=True)


if __name__ == "__main__":
    raise SystemExit(main())
