"""What the batched env's step cannot shed: chipmunk's own steps and the sonar, each timed alone, beside the
whole step and VMAS.

    python -m experiments.bench.floors                       # 128 and 1,024 worlds x 8 robots
    python -m experiments.bench.floors --worlds 1024 --repeats 15

A world-step of :func:`swarmpqa.vector_env` (steady state as in ``experiments.bench.vector``: random actions,
robots bounce off on contact and get new goals) is, in order, the turns, the solver step of every world that
may touch something (chipmunk's ``cpSpaceStep`` ``n_substeps`` times, through pymunk's compiled library, with
the bodies' velocities written and their poses and contacts read through pymunk's batch functions), the
sonar (:func:`swarmpqa._kernels.cast`), the rewards, observations and rules. Two parts of it are fixed by the
env's definition whatever code runs around them -- chipmunk's own steps (the trajectories are chipmunk's; a
world that provably touches nothing glides without it) and the rays the sensors cast -- and this benchmark
times each alone, interleaved with the whole step, on the same kind of worlds:

* **chipmunk alone**: a twin batch (same seed) takes its step, then the worlds that took the solver step in it
  take ``n_substeps`` more ``cpSpaceStep`` calls, timed alone (one compiled loop, no reads or writes; the
  settle sub-steps a deep overlap adds are left out, so this is a lower bound);
* **sonar alone**: :func:`swarmpqa._kernels.cast` over every robot of the timed batch after its step (read-only);
  and **on one map**: the same call with every world reading the first world's obstacles (stride-0 rows: one
  map's geometry stays in cache, the robots where they are), which tells how much of the sonar's time is its
  geometry rows' cache misses;
* **VMAS navigation** on CPU, the same worlds x agents, one thread (``experiments.bench.vector``'s peer).

``ceiling`` is the ratio to VMAS the step would reach if everything but these two parts took no time at all;
``rest for 3x`` is the time per world-step that everything else would have to fit in for the step to run at
three times VMAS (negative: out of reach even then). Microseconds per world-step: each part's mean over at least
``--seconds`` per round, medians of the rounds.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import numpy as np
from numba import njit

from experiments.bench.timing import int_list
from experiments.bench.vector import require_vmas, steady_batch, vmas_runner
from experiments.cli import limit_threads
from swarmpqa.world import _chipmunk as cm


@njit(cache=True)
def chipmunk_steps(spaces, stepped, space_step, dt, substeps):
    """``substeps`` calls of ``cpSpaceStep(space, dt)`` (``space_step``: its C address) on every world
    ``stepped`` marks, nothing else."""
    for w in range(spaces.shape[0]):
        if stepped[w]:
            for _ in range(substeps):
                cm.call_pd(space_step, spaces[w], dt)


class Parts:
    """The timed batch and its twin (``num_envs`` worlds of ``n_agents`` robots, both from ``seed``), and one
    measurement of each part per call, in seconds for the whole batch: :meth:`step` (the whole step),
    :meth:`chipmunk` and :meth:`sonar` (alone, as the module docstring says)."""

    def __init__(self, num_envs: int, n_agents: int = 8, seed: int = 0) -> None:
        self.num_envs, self.n_agents = num_envs, n_agents
        self.timed, self._rng = steady_batch(num_envs, n_agents, seed, warm=10)
        self.twin, self._twin_rng = steady_batch(num_envs, n_agents, seed, warm=10)
        batch = self.timed.batch
        self._geometry, self._sonar = tuple(batch.bank.geometry), tuple(batch.sensor_model.params)
        for f in self.timers().values():  # compile and warm up
            f()

    def timers(self) -> dict[str, Callable[[], float]]:
        return {"step": self.step, "chipmunk": self.chipmunk, "sonar": self.sonar, "one_map": self.one_map}

    def _actions(self, rng: np.random.Generator) -> np.ndarray:
        return rng.integers(6, size=(self.num_envs, self.n_agents))

    def step(self) -> float:
        actions = self._actions(self._rng)
        t0 = time.perf_counter()
        self.timed.step(actions)
        return time.perf_counter() - t0

    def chipmunk(self) -> float:
        from swarmpqa.world import _solver

        twin = self.twin
        stepped = ~twin.batch.clear  # the worlds this step takes the solver in (the rest glide)
        twin.step(self._actions(self._twin_rng))
        substeps = twin.config.robot.n_substeps
        t0 = time.perf_counter()
        chipmunk_steps(twin.batch._bodies_plain[0], stepped, _solver.CHIPMUNK.space_step, 1.0 / substeps, substeps)
        return time.perf_counter() - t0

    def sonar(self) -> float:
        return self._cast(self._geometry)

    def one_map(self) -> float:
        return self._cast(tuple(np.broadcast_to(rows[:1], rows.shape) for rows in self._geometry))

    def _cast(self, geometry: tuple) -> float:
        from swarmpqa import _kernels

        batch, sonar = self.timed.batch, self._sonar
        slots = np.flatnonzero(batch.in_space)
        m, rays, k = len(slots), len(sonar[0]), sonar[5]
        out = (np.empty((m, rays)), np.empty((m, rays), np.int64), np.empty((m, rays), np.int64),
               np.empty((m, k), np.int64), np.empty((m, k)), np.empty(m))  # SonarOut
        t0 = time.perf_counter()
        _kernels.cast(batch.positions, batch.headings, batch.in_space, slots, self.n_agents, geometry, sonar, out)
        return time.perf_counter() - t0


def _per_call(f: Callable[[], float], seconds: float) -> float:
    """Mean seconds of what ``f`` times over calls that take at least ``seconds`` of wall time in all."""
    total, calls, t0 = 0.0, 0, time.perf_counter()
    while not calls or time.perf_counter() - t0 < seconds:
        total += f()
        calls += 1
    return total / calls


def measure(num_envs: int, n_agents: int, repeats: int, seconds: float = 0.5, peer: bool = True
            ) -> dict[str, float]:
    """Medians over ``repeats`` interleaved rounds (each part measured over at least ``seconds`` per round),
    microseconds per world-step (``vmas``: NaN without the peer)."""
    timers = Parts(num_envs, n_agents).timers()
    if peer:
        run_peer = vmas_runner(num_envs, n_agents)

        def vmas() -> float:
            t0 = time.perf_counter()
            run_peer()
            return time.perf_counter() - t0

        timers["vmas"] = vmas
    got: dict[str, list[float]] = {name: [] for name in timers}
    for _ in range(repeats):
        for name, f in timers.items():
            got[name].append(_per_call(f, seconds) / num_envs * 1e6)
    out = {name: statistics.median(v) for name, v in got.items()}
    out.setdefault("vmas", float("nan"))
    return out


def print_table(rows: list[tuple[int, dict[str, float]]], n_agents: int) -> None:
    print()
    print(f"Batched env, {n_agents} robots per world, 1 thread, µs per world-step (medians):")
    print()
    print("| worlds | whole step | chipmunk alone | sonar alone | sonar on one map | the rest | VMAS navigation | "
          "step / VMAS | ceiling | rest for 3x |")
    print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for e, r in rows:
        fixed = r["chipmunk"] + r["sonar"]
        print(f"| {e} | {r['step']:.1f} | {r['chipmunk']:.1f} | {r['sonar']:.1f} | {r['one_map']:.1f} | "
              f"{r['step'] - fixed:.1f} | "
              f"{r['vmas']:.1f} | {r['vmas'] / r['step']:.2f}x | {r['vmas'] / fixed:.2f}x | "
              f"{r['vmas'] / 3 - fixed:.1f} |")


def main(argv: list[str] | None = None) -> None:
    limit_threads()
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--worlds", default="128,1024", help="comma-separated world counts")
    p.add_argument("--agents", type=int, default=8, help="robots (VMAS agents) per world")
    p.add_argument("--repeats", type=int, default=5, help="interleaved rounds (medians reported)")
    p.add_argument("--seconds", type=float, default=0.5, help="minimum seconds of each part per round")
    args = p.parse_args(argv)
    worlds = int_list(p, args.worlds, "--worlds")
    if not worlds or min(worlds) < 1 or args.agents < 1 or args.repeats < 1 or not args.seconds > 0:
        p.error("--worlds, --agents and --repeats must be >= 1, --seconds > 0")
    require_vmas("experiments.bench.floors", "nothing: VMAS is this benchmark's peer")
    print_table([(e, measure(e, args.agents, args.repeats, args.seconds)) for e in worlds], args.agents)


if __name__ == "__main__":
    main()
