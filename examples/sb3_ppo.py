"""Train parameter-shared PPO on the swarm with Stable-Baselines3 + SuperSuit, then evaluate it.

    python -m examples.sb3_ppo                     # 100k robot-steps, well under a minute on one core
    python -m examples.sb3_ppo --timesteps 1000000 --agents 8 --density 0.1
    python -m examples.sb3_ppo --quick             # a couple of thousand steps: the smoke test

What it does: SuperSuit pads the swarm env so finished robots stay in with zero observations
(``black_death_v3``), turns its robots into the sub-envs of one vector env
(``pettingzoo_env_to_vec_env_v1``) and stacks ``--n-envs`` copies of it (``concat_vec_envs_v1``), so one
PPO network is trained on every robot's experience (see :mod:`policies.sb3`). The trained network is
then wrapped as :class:`policies.sb3.SB3Policy` and evaluated greedily on fresh seeded maps next to the
random policy. Output under ``--out`` (default ``runs/sb3_ppo``): ``ppo.zip`` (SB3's ``PPO.load``),
``policy/`` (load it with ``make_policy("sb3_ppo", env, path=...)``) and ``eval.json``. Needs
``pip install -e '.[sb3]'``.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

from examples._common import evaluate, parse_args
from experiments.cli import check_training_args, limit_threads, writable_out_dir


@dataclass(frozen=True)
class Args:
    """The example's arguments (see ``--help``); ``timesteps`` counts robot-steps (SB3 sub-env steps)."""

    agents: int = 4
    density: float = 0.1
    max_steps: int = 200
    timesteps: int = field(default=100_000, metadata={"help": "robot-steps of training"})
    n_envs: int = field(default=2, metadata={"help": "env copies (each gives n_agents sub-envs)"})
    n_steps: int = field(default=256, metadata={"help": "PPO rollout length per sub-env"})
    hidden: tuple[int, ...] = (64, 64)
    lr: float = 3e-4
    eval_episodes: int = 5
    seed: int = 0
    device: str = field(default="cpu", metadata={"help": "torch device for PPO"})
    out: str | None = field(default=None, metadata={"help": "output folder (default runs/sb3_ppo)"})

    def __post_init__(self) -> None:
        check_training_args(self, ("agents", "max_steps", "timesteps", "n_envs", "n_steps", "eval_episodes"))


def parse(argv: list[str] | None = None) -> Args:
    return parse_args(Args, argv, __doc__.split("\n\n")[0],
                      quick={"timesteps": 2048, "n_steps": 128, "max_steps": 40, "eval_episodes": 1},
                      quick_help="a couple of thousand steps (smoke test)")


def train(args: Args):
    """PPO on the padded, vectorised swarm; returns the trained SB3 model."""
    from stable_baselines3 import PPO

    from policies.sb3 import quiet_logger, sb3_vec_env
    from swarmpqa import parallel_env

    def make_env():
        return parallel_env(n_agents=args.agents, obstacle_density=args.density, max_steps=args.max_steps)

    vec = sb3_vec_env(make_env, num_vec_envs=args.n_envs)
    batch = args.n_steps * vec.num_envs
    model = PPO("MlpPolicy", vec, n_steps=args.n_steps, batch_size=max(batch // 4, 2), n_epochs=5,
                learning_rate=args.lr, ent_coef=0.01, seed=args.seed, device=args.device, verbose=0,
                policy_kwargs={"net_arch": list(args.hidden)})
    model.set_logger(quiet_logger())
    model.learn(total_timesteps=args.timesteps)
    vec.close()
    return model


def main(argv: list[str] | None = None) -> dict:
    limit_threads()
    args = parse(argv)
    out = writable_out_dir(args.out, "sb3_ppo")

    from policies.sb3 import SB3Policy
    from swarmpqa import parallel_env

    t0 = time.perf_counter()
    model = train(args)
    train_s = time.perf_counter() - t0
    model.save(str(out / "ppo.zip"))
    env = parallel_env(n_agents=args.agents, obstacle_density=args.density, max_steps=args.max_steps)
    return evaluate(args, out, "ppo", SB3Policy(model.policy, seed=args.seed, env=env), env,
                    extras=("stable-baselines3", "supersuit"),
                    trained={"train_seconds": train_s, "timesteps": int(model.num_timesteps),
                             "model": str(out / "ppo.zip")},
                    trained_text=f"trained {model.num_timesteps} robot-steps in {train_s:.0f} s",
                    registry_name="sb3_ppo")


if __name__ == "__main__":
    main()
