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

import time
from dataclasses import dataclass, field
from pathlib import Path

from examples._common import evaluate, parse_args
from experiments.cli import check_training_args, limit_threads, writable_out_dir


@dataclass(frozen=True)
class Args:
    """The example's arguments (see ``--help``)."""

    agents: int = 4
    density: float = 0.1
    max_steps: int = 100
    frames: int = field(default=6000, metadata={"help": "env steps of training"})
    frames_per_batch: int = 1000
    hidden: tuple[int, ...] = (64, 64)
    lr: float = 3e-4
    eval_episodes: int = 5
    seed: int = 0
    device: str = field(default="cpu", metadata={"help": "torch device for sampling and training"})
    out: str | None = field(default=None, metadata={"help": "output folder (default runs/benchmarl_mappo)"})
    vector: bool = field(default=False, metadata={
        "help": "collect from the batched env (one TorchRL env of --n-envs worlds)"})
    n_envs: int = field(default=2, metadata={"help": "worlds collected from at once"})

    def __post_init__(self) -> None:
        check_training_args(self, ("agents", "max_steps", "frames", "frames_per_batch", "eval_episodes",
                                       "n_envs"))
        if self.frames < self.frames_per_batch:
            raise ValueError(f"frames ({self.frames}) must be >= frames-per-batch ({self.frames_per_batch})")


def parse(argv: list[str] | None = None) -> Args:
    return parse_args(Args, argv, __doc__.split("\n\n")[0],
                      quick={"frames": 400, "frames_per_batch": 200, "max_steps": 40, "eval_episodes": 1},
                      quick_help="a few hundred frames (smoke test)")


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

    from policies.torchrl_mappo import MAPPOPolicy
    from swarmpqa import parallel_env

    t0 = time.perf_counter()
    experiment = train(args, out)
    train_s = time.perf_counter() - t0
    env = parallel_env(n_agents=args.agents, obstacle_density=args.density, max_steps=args.max_steps)
    return evaluate(args, out, "mappo", MAPPOPolicy.from_benchmarl(experiment, env, seed=args.seed), env,
                    extras=("benchmarl", "torchrl", "tensordict"),
                    trained={"train_seconds": train_s, "frames": args.frames,
                             "benchmarl_dir": str(experiment.folder_name)},
                    trained_text=f"trained {args.frames} frames in {train_s:.0f} s", registry_name="mappo")


if __name__ == "__main__":
    main()
