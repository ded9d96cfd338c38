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

import argparse
import json
import time
from dataclasses import asdict, dataclass

from experiments.cli import check_training_args, checked, limit_threads, writable_out_dir
from experiments.provenance import PACKAGES, package_versions


@dataclass(frozen=True)
class Args:
    """The example's arguments (see ``--help``); ``timesteps`` counts robot-steps (SB3 sub-env steps)."""

    agents: int = 4
    density: float = 0.1
    max_steps: int = 200
    timesteps: int = 100_000
    n_envs: int = 2
    n_steps: int = 256
    hidden: tuple[int, ...] = (64, 64)
    lr: float = 3e-4
    eval_episodes: int = 5
    seed: int = 0
    device: str = "cpu"
    out: str | None = None

    def __post_init__(self) -> None:
        check_training_args(self, ("agents", "max_steps", "timesteps", "n_envs", "n_steps", "eval_episodes"))


def parse(argv: list[str] | None = None) -> Args:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    d = Args()
    p.add_argument("--agents", type=int, default=d.agents)
    p.add_argument("--density", type=float, default=d.density)
    p.add_argument("--max-steps", type=int, default=d.max_steps)
    p.add_argument("--timesteps", type=int, default=d.timesteps, help="robot-steps of training")
    p.add_argument("--n-envs", type=int, default=d.n_envs, help="env copies (each gives n_agents sub-envs)")
    p.add_argument("--n-steps", type=int, default=d.n_steps, help="PPO rollout length per sub-env")
    p.add_argument("--hidden", type=int, nargs="+", default=list(d.hidden))
    p.add_argument("--lr", type=float, default=d.lr)
    p.add_argument("--eval-episodes", type=int, default=d.eval_episodes)
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--device", default=d.device, help="torch device for PPO")
    p.add_argument("--out", default=None, help="output folder (default runs/sb3_ppo)")
    p.add_argument("--quick", action="store_true", help="a couple of thousand steps (smoke test)")
    ns = p.parse_args(argv)
    if ns.quick:
        ns.timesteps, ns.n_steps, ns.max_steps, ns.eval_episodes = 2048, 128, 40, 1
    return checked(p, lambda: Args(
        ns.agents, ns.density, ns.max_steps, ns.timesteps, ns.n_envs, ns.n_steps, tuple(ns.hidden),
        ns.lr, ns.eval_episodes, ns.seed, ns.device, ns.out))


def train(args: Args):
    """PPO on the padded, vectorised swarm; returns the trained SB3 model."""
    from stable_baselines3 import PPO

    from policies.sb3 import sb3_vec_env
    from swarmpqa import parallel_env

    def make_env():
        return parallel_env(n_agents=args.agents, obstacle_density=args.density, max_steps=args.max_steps)

    vec = sb3_vec_env(make_env, num_vec_envs=args.n_envs)
    batch = args.n_steps * vec.num_envs
    model = PPO("MlpPolicy", vec, n_steps=args.n_steps, batch_size=max(batch // 4, 2), n_epochs=5,
                learning_rate=args.lr, ent_coef=0.01, seed=args.seed, device=args.device, verbose=0,
                policy_kwargs={"net_arch": list(args.hidden)})
    model.learn(total_timesteps=args.timesteps)
    vec.close()
    return model


def main(argv: list[str] | None = None) -> dict:
    limit_threads()
    args = parse(argv)
    out = writable_out_dir(args.out, "sb3_ppo")

    from policies.common import rollout, summarise
    from policies.random import make as make_random
    from policies.sb3 import SB3Policy
    from swarmpqa import parallel_env

    t0 = time.perf_counter()
    model = train(args)
    train_s = time.perf_counter() - t0
    model.save(str(out / "ppo.zip"))
    env = parallel_env(n_agents=args.agents, obstacle_density=args.density, max_steps=args.max_steps)
    policy = SB3Policy(model.policy, seed=args.seed, env=env)
    policy.train(False)
    policy.save(out / "policy")
    seeds = 10_000 + args.seed * 1000  # evaluation maps never seen in training
    result = {
        "args": asdict(args), "provenance": package_versions((*PACKAGES, "stable-baselines3", "supersuit")),
        "train_seconds": train_s, "timesteps": int(model.num_timesteps),
        "ppo": summarise(rollout(env, policy, args.eval_episodes, seed=seeds)),
        "random": summarise(rollout(env, make_random(env, seed=args.seed), args.eval_episodes, seed=seeds)),
        "policy_dir": str(out / "policy"), "model": str(out / "ppo.zip"),
    }
    (out / "eval.json").write_text(json.dumps(result, indent=1))
    print(f"trained {model.num_timesteps} robot-steps in {train_s:.0f} s; greedy evaluation on "
          f"{args.eval_episodes} maps:")
    for name in ("ppo", "random"):
        r = result[name]
        print(f"  {name:7s} success {r['success']:.2f}  collision {r['collision']:.2f}  timeout "
              f"{r['timeout']:.2f}  return {r['return']:.2f}")
    print(f"policy: {out / 'policy'} (make_policy('sb3_ppo', env, path=...)); results: {out / 'eval.json'}")
    return result


if __name__ == "__main__":
    main()
