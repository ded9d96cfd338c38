"""Train parameter-shared MAPPO on the swarm with BenchMARL (TorchRL), then evaluate it as a swarm Policy.

    python -m examples.benchmarl_mappo                 # 6k frames, about 30 s on one CPU core
    python -m examples.benchmarl_mappo --frames 200000 --agents 8 --density 0.1
    python -m examples.benchmarl_mappo --quick         # a few hundred frames: the smoke test
    python -m examples.benchmarl_mappo --vector        # collect from the batched env instead

What it does: :class:`policies.benchmarl_task.SwarmTask` hands BenchMARL the swarm env as a TorchRL
``PettingZooWrapper`` (all robots in one group, finished robots padded by SuperSuit's black death);
BenchMARL's ``Experiment`` trains MAPPO (shared actor, centralised critic) for ``--frames`` env steps;
with ``--vector`` it collects from the batched env instead (:class:`policies.benchmarl_task.SwarmVectorTask`:
the ``n_envs`` worlds are one TorchRL env of batch size ``(n_envs,)``, no per-robot dicts). The trained
actor is taken out as :class:`policies.torchrl_mappo.MAPPOPolicy` and evaluated greedily on
fresh seeded maps next to the random policy. Output under ``--out`` (default ``runs/benchmarl_mappo``):
BenchMARL's own folder (CSV logs, checkpoint), ``policy/`` (load it with
``make_policy("mappo", env, path=...)``) and ``eval.json``. Needs ``pip install -e '.[benchmarl]'``.
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from experiments.cli import check_training_args, checked, limit_threads, writable_out_dir
from experiments.provenance import PACKAGES, package_versions


@dataclass(frozen=True)
class Args:
    """The example's arguments (see ``--help``)."""

    agents: int = 4
    density: float = 0.1
    max_steps: int = 100
    frames: int = 6000
    frames_per_batch: int = 1000
    hidden: tuple[int, ...] = (64, 64)
    lr: float = 3e-4
    eval_episodes: int = 5
    seed: int = 0
    device: str = "cpu"
    out: str | None = None
    vector: bool = False  # collect from the batched env (SwarmVectorTask) instead of PettingZoo copies
    n_envs: int = 2  # worlds collected from at once

    def __post_init__(self) -> None:
        check_training_args(self, ("agents", "max_steps", "frames", "frames_per_batch", "eval_episodes",
                                       "n_envs"))
        if self.frames < self.frames_per_batch:
            raise ValueError(f"frames ({self.frames}) must be >= frames-per-batch ({self.frames_per_batch})")


def parse(argv: list[str] | None = None) -> Args:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    d = Args()
    p.add_argument("--agents", type=int, default=d.agents)
    p.add_argument("--density", type=float, default=d.density)
    p.add_argument("--max-steps", type=int, default=d.max_steps)
    p.add_argument("--frames", type=int, default=d.frames, help="env steps of training")
    p.add_argument("--frames-per-batch", type=int, default=d.frames_per_batch)
    p.add_argument("--hidden", type=int, nargs="+", default=list(d.hidden))
    p.add_argument("--lr", type=float, default=d.lr)
    p.add_argument("--eval-episodes", type=int, default=d.eval_episodes)
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--device", default=d.device, help="torch device for sampling and training")
    p.add_argument("--out", default=None, help="output folder (default runs/benchmarl_mappo)")
    p.add_argument("--vector", action="store_true",
                   help="collect from the batched env (one TorchRL env of --n-envs worlds)")
    p.add_argument("--n-envs", type=int, default=d.n_envs, help="worlds collected from at once")
    p.add_argument("--quick", action="store_true", help="a few hundred frames (smoke test)")
    ns = p.parse_args(argv)
    if ns.quick:
        ns.frames, ns.frames_per_batch, ns.max_steps, ns.eval_episodes = 400, 200, 40, 1
    return checked(p, lambda: Args(
        ns.agents, ns.density, ns.max_steps, ns.frames, ns.frames_per_batch, tuple(ns.hidden), ns.lr,
        ns.eval_episodes, ns.seed, ns.device, ns.out, ns.vector, ns.n_envs))


def train(args: Args, out: Path):
    """Run BenchMARL's MAPPO on the swarm task; returns the finished ``Experiment``."""
    from benchmarl.algorithms import MappoConfig
    from benchmarl.experiment import Experiment, ExperimentConfig
    from benchmarl.models.mlp import MlpConfig

    from policies.benchmarl_task import SwarmTask, SwarmVectorTask

    out.mkdir(parents=True, exist_ok=True)
    task_type = SwarmVectorTask if args.vector else SwarmTask
    task = task_type.from_options(n_agents=args.agents, obstacle_density=args.density, max_steps=args.max_steps)
    cfg = ExperimentConfig.get_from_yaml()
    cfg.sampling_device = cfg.train_device = cfg.buffer_device = args.device
    cfg.max_n_frames = args.frames
    cfg.on_policy_collected_frames_per_batch = args.frames_per_batch
    cfg.on_policy_n_envs_per_worker = args.n_envs
    cfg.on_policy_n_minibatch_iters = 4
    cfg.on_policy_minibatch_size = max(args.frames_per_batch // 4, 1)
    cfg.lr = args.lr
    cfg.evaluation = False  # evaluated below, on our own seeded maps
    cfg.render = False
    cfg.loggers = ["csv"]
    cfg.create_json = False
    cfg.save_folder = str(out)
    cfg.checkpoint_interval = 0
    cfg.checkpoint_at_end = True
    model = MlpConfig.get_from_yaml()
    model.num_cells = list(args.hidden)
    critic = MlpConfig.get_from_yaml()
    critic.num_cells = list(args.hidden)
    experiment = Experiment(task=task, algorithm_config=MappoConfig.get_from_yaml(), model_config=model,
                            critic_model_config=critic, seed=args.seed, config=cfg)
    experiment.run()
    return experiment


def main(argv: list[str] | None = None) -> dict:
    limit_threads()
    args = parse(argv)
    out = writable_out_dir(args.out, "benchmarl_mappo")

    from policies.common import rollout, summarise
    from policies.random import make as make_random
    from policies.torchrl_mappo import MAPPOPolicy
    from swarmpqa import parallel_env

    t0 = time.perf_counter()
    experiment = train(args, out)
    train_s = time.perf_counter() - t0
    env = parallel_env(n_agents=args.agents, obstacle_density=args.density, max_steps=args.max_steps)
    policy = MAPPOPolicy.from_benchmarl(experiment, env, seed=args.seed)
    policy.train(False)
    policy.save(out / "policy")
    seeds = 10_000 + args.seed * 1000  # evaluation maps never seen in training
    result = {
        "args": asdict(args), "provenance": package_versions((*PACKAGES, "benchmarl", "torchrl", "tensordict")),
        "train_seconds": train_s, "frames": args.frames,
        "mappo": summarise(rollout(env, policy, args.eval_episodes, seed=seeds)),
        "random": summarise(rollout(env, make_random(env, seed=args.seed), args.eval_episodes, seed=seeds)),
        "policy_dir": str(out / "policy"), "benchmarl_dir": str(experiment.folder_name),
    }
    (out / "eval.json").write_text(json.dumps(result, indent=1))
    print(f"trained {args.frames} frames in {train_s:.0f} s; greedy evaluation on {args.eval_episodes} maps:")
    for name in ("mappo", "random"):
        r = result[name]
        print(f"  {name:7s} success {r['success']:.2f}  collision {r['collision']:.2f}  timeout "
              f"{r['timeout']:.2f}  return {r['return']:.2f}")
    print(f"policy: {out / 'policy'} (make_policy('mappo', env, path=...)); results: {out / 'eval.json'}")
    return result


if __name__ == "__main__":
    main()
