"""What a kept-map reset costs: a study flies thousands of short periods, each one a reset of its world.

``python -m experiments.bench.resets --agents 8,32 --densities 0.1,0.2 --resets 2000`` resets single worlds
of a batched env of 64 worlds on their kept maps (``reset_worlds([w], seed=[s], options={"keep_map":
True})``, worlds and seeds drawn from a fixed generator), and times, per world reset, the whole call and
its two largest parts measured on their own on the same maps: drawing the starts, goals and headings
(the scenario's ``place``) and moving the world's pymunk objects into a new space
(:class:`~swarmpqa.world.physics.PhysicsWorld` built over the previous one). Wall-clock microseconds of
this process (``time.perf_counter``), medians over ``--repeats``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from experiments.bench.timing import int_list

WORLDS = 64


def measure(n_agents: int, density: float, resets: int, seed: int = 0) -> dict[str, float]:
    """Microseconds per kept-map reset of one world (``reset_us``), per placement (``place_us``) and per
    pymunk take-over (``physics_us``), each over ``resets`` calls."""
    from swarmpqa.vector import vector_env
    from swarmpqa.world.physics import PhysicsWorld

    venv = vector_env(WORLDS, n_agents, autoreset=False, obstacle_density=density)
    venv.reset(seed=[seed + w for w in range(WORLDS)])
    rng = np.random.default_rng(seed)
    worlds = rng.integers(0, WORLDS, resets)
    t0 = time.perf_counter()
    for k, w in enumerate(worlds.tolist()):
        venv.reset_worlds([w], seed=[10_000 + k], options={"keep_map": True})
    reset = time.perf_counter() - t0
    batch = venv.batch
    t0 = time.perf_counter()
    for k, w in enumerate(worlds.tolist()):
        batch.scenarios[w].place(batch.world_configs[w], np.random.default_rng(k), batch.free[w])
    place = time.perf_counter() - t0
    world = batch.worlds[0]
    starts, headings = world.positions.copy(), world.headings.copy()
    t0 = time.perf_counter()
    for _ in range(resets):
        world = PhysicsWorld(world.config, world.obstacles, starts, headings, world)
    physics = time.perf_counter() - t0
    return {"reset_us": 1e6 * reset / resets, "place_us": 1e6 * place / resets, "physics_us": 1e6 * physics / resets}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m experiments.bench.resets", description=__doc__.splitlines()[0])
    p.add_argument("--agents", default="8,32", help="robots per world, comma-separated (default 8,32)")
    p.add_argument("--densities", default="0.1,0.2", help="obstacle densities, comma-separated (default 0.1,0.2)")
    p.add_argument("--resets", type=int, default=2000, help="resets timed per size (default 2000)")
    p.add_argument("--repeats", type=int, default=3, help="measurements per size, medians printed (default 3)")
    args = p.parse_args(argv)
    try:
        densities = [float(x) for x in args.densities.split(",") if x.strip()]
    except ValueError:
        p.error(f"--densities must be comma-separated numbers, got {args.densities!r}")
    if args.resets < 1 or args.repeats < 1:
        p.error("--resets and --repeats must be >= 1")
    print("| robots | obstacle density | us / kept-map reset | of which placement | of which pymunk take-over |")
    print("|---:|---:|---:|---:|---:|")
    for n in int_list(p, args.agents, "--agents"):
        for d in densities:
            got = [measure(n, d, args.resets, seed=r) for r in range(args.repeats)]
            med = {k: statistics.median(g[k] for g in got) for k in got[0]}
            print(f"| {n} | {d:g} | {med['reset_us']:.0f} | {med['place_us']:.0f} | {med['physics_us']:.0f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
