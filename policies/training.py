"""Training a learning policy on the batched env for a budget of agent-steps, reporting as it goes.

Every deep policy of the project trains through one protocol, so a study can train any of them the
same way and compare them at equal experience and equal time:

* a *trainer* is a function ``trainer(session, seed, **options) -> Snapshot`` registered with its policy
  (``swarmpqa.policy.register_policy(name, factory, trainer=..., trainer_config=...)``; built in:
  ``mappo``: TorchRL MAPPO, ``sb3_ppo``: Stable-Baselines3 PPO, ``dqn``: the project's DQN). It builds
  its model, collects from ``session.env`` (the caller's batched env,
  :class:`swarmpqa.vector.SwarmVectorEnv`, behind an :class:`EpisodeMeter`), updates until
  ``session.done`` and calls ``session.report(snapshot)`` once before the first update and after every
  update; it returns the final snapshot;
* a *snapshot* is a callable ``snapshot(env) -> Policy``: a greedy-capable
  :class:`swarmpqa.policy.Policy` for a PettingZoo swarm env holding a *copy* of the weights of that
  moment, so evaluating it cannot touch training;
* :func:`train` runs a trainer: it wraps the env in the meter, times training (the reports' own time
  left out) and keeps the trainer's random draws off the caller's global generators
  (:func:`isolated_rngs`).

The budget counts **agent-steps**: steps flown by live robots (the padding a finished robot's slot
gets while its world goes on is not experience and is not counted). A trainer stops at the first update
boundary at or after the budget, so the last report may pass it by up to one collection.

The meter also keeps one row per finished robot period (:attr:`EpisodeMeter.finished`): which training
period (world episode, numbered in the order worlds start them), robot, outcome, steps, path length,
smallest separation, and the steps with a contact by first partner; and the starts and goals of every
period it saw begin (:attr:`EpisodeMeter.tasks`).
"""

from __future__ import annotations

import contextlib
import math
import random
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from swarmpqa import validation as check
from swarmpqa.codes import OUTCOMES, PARTNER_NAMES
from swarmpqa.policy import Policy, trainable_policies, trainer_of

Snapshot = Callable[[Any], Policy]
@dataclass(frozen=True)
class Progress:
    """Where training stands at a report."""

    agent_steps: int  # steps of live robots so far
    periods: int  # training periods (world episodes) finished so far
    seconds: float  # wall-clock seconds of training so far, the reports' own time left out
    updates: int  # reports after an update so far (0 at the report before the first update)


Callback = Callable[[Progress, Snapshot], None]


class EpisodeMeter:
    """A batched env (autoreset or not) that counts live agent-steps and finished training periods.

    Everything but ``reset``, ``reset_worlds`` and ``step`` is the wrapped env's own (attribute access
    passes through), so an adapter takes the meter wherever it takes the env.
    """

    def __init__(self, venv: Any) -> None:
        self.venv = venv
        E, N = venv.num_envs, venv.n_agents
        self.agent_steps = 0
        self.periods = 0  # finished world episodes
        self.started = 0  # world episodes started (the next period index)
        self.finished: list[dict[str, Any]] = []
        self.tasks: list[tuple[np.ndarray, np.ndarray]] = []  # (starts, goals) of period k, (N, 2) each
        self._period = np.full(E, -1, np.int64)  # period index of each world's current episode
        self._contacts = np.zeros((E, N, len(PARTNER_NAMES) + 1), np.int64)  # by partner code

    def __getattr__(self, name: str) -> Any:
        return getattr(self.venv, name)

    def _begin(self, worlds: np.ndarray) -> None:
        positions, goals = self.venv.positions, self.venv.goals
        for w in np.asarray(worlds, np.int64).tolist():
            self._period[w] = self.started
            self.started += 1
            self.tasks.append((positions[w].copy(), goals[w].copy()))
        self._contacts[worlds] = 0

    def reset(self, seed: Any = None, options: Any = None):
        out = self.venv.reset(seed=seed, options=options)
        self._begin(np.arange(self.venv.num_envs))
        return out

    def reset_worlds(self, worlds: Any, seed: Any = None, options: Any = None):
        out = self.venv.reset_worlds(worlds, seed=seed, options=options)
        mask = np.zeros(self.venv.num_envs, bool)
        mask[np.asarray(worlds)] = True  # indices or a bool mask (the env checked them)
        self._begin(np.flatnonzero(mask))
        return out

    def step(self, actions: Any):
        obs, rew, term, trunc, infos = self.venv.step(actions)
        alive = infos["alive"]
        self.agent_steps += int(alive.sum())
        partner = infos["partner"]
        w_idx, r_idx = np.nonzero(alive & (partner > 0))
        np.add.at(self._contacts, (w_idx, r_idx, partner[w_idx, r_idx].astype(np.int64)), 1)
        for w, i in zip(*np.nonzero(infos["period_end"])):
            self.finished.append(self._row(int(w), int(i), infos))
        if self.venv.autoreset:
            ended = np.flatnonzero(infos["_final_obs"])
        else:
            ended = np.flatnonzero(alive.any(axis=1) & ~self.venv.alive.any(axis=1))
        self.periods += len(ended)
        if self.venv.autoreset and len(ended):
            self._begin(ended)
        return obs, rew, term, trunc, infos

    def _row(self, w: int, i: int, infos: dict[str, np.ndarray]) -> dict[str, Any]:
        outcome = OUTCOMES[int(infos["outcome"][w, i]) - 1]
        sep = float(infos["period_min_separation"][w, i])
        return {"period": int(self._period[w]), "world": w, "robot": i, "outcome": outcome,
                "success": outcome == "goal", "timeout": outcome == "timeout",
                "steps": int(infos["period_steps"][w, i]), "path_length": float(infos["period_path_length"][w, i]),
                "min_separation": sep if math.isfinite(sep) else None,
                **{f"contacts_{name}": int(self._contacts[w, i, code]) for code, name in PARTNER_NAMES.items()}}


@dataclass(frozen=True)
class Trained:
    """What :func:`train` returns: the final snapshot, the progress at the last report, and the meter's
    records (:attr:`EpisodeMeter.finished`, :attr:`EpisodeMeter.tasks`)."""

    snapshot: Snapshot
    progress: Progress
    finished: list[dict[str, Any]]
    tasks: list[tuple[np.ndarray, np.ndarray]]


class Session:
    """What a trainer is handed: the metered env, the budget, and :meth:`report`."""

    def __init__(self, venv: Any, budget: int, callback: Callback) -> None:
        self.env = EpisodeMeter(venv)
        self.budget = check.integer(budget, "budget", lo=1)
        self._callback = callback
        self._t0 = time.perf_counter()
        self._paused = 0.0
        self.updates = -1
        self.last: Progress | None = None

    @property
    def done(self) -> bool:
        """True once the live agent-steps reach the budget."""
        return self.env.agent_steps >= self.budget

    def progress(self) -> Progress:
        return Progress(self.env.agent_steps, self.env.periods, time.perf_counter() - self._t0 - self._paused,
                        max(self.updates, 0))

    def report(self, snapshot: Snapshot) -> None:
        """Hand the caller the progress and a snapshot; the time the caller takes is not training time."""
        self.updates += 1
        self.last = self.progress()
        t = time.perf_counter()
        try:
            self._callback(self.last, snapshot)
        finally:
            self._paused += time.perf_counter() - t


def trainable() -> tuple[str, ...]:
    """Policy names with a trainer (the registry's entries with one: :func:`swarmpqa.policy.trainable_policies`)."""
    return trainable_policies()


def trainer(name: str) -> Callable[..., Snapshot]:
    """The trainer of policy ``name`` (``ValueError`` for one without; ``ImportError`` naming the extra)."""
    return trainer_of(name)[0]


def train(name: str, venv: Any, seed: int, budget: int, callback: Callback, num_threads: int = 1,
          **options: Any) -> Trained:
    """Train policy ``name`` on ``venv`` for ``budget`` agent-steps, reporting to ``callback``. torch runs
    on ``num_threads`` CPU threads meanwhile; ``options`` go to the trainer (its hyper-parameters)."""
    import torch

    fn = trainer(name)
    seed = check.integer(seed, "seed", lo=0, hi=2**32 - 1)
    threads = check.integer(num_threads, "num_threads", lo=1, hi=1024)
    # torch's first optimiser imports its compiler stack (seconds, once per process): library start-up,
    # not training, so it happens before the clock starts
    torch.optim.Adam([torch.zeros(1, requires_grad=True)])
    session = Session(venv, budget, callback)
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        with isolated_rngs(seed):
            snapshot = fn(session, seed, **options)
    finally:
        torch.set_num_threads(before)
    if session.last is None or not session.done:
        raise RuntimeError(f"trainer {name!r} returned before its budget of {session.budget} agent-steps "
                           f"({session.env.agent_steps} flown) or without a report")
    return Trained(snapshot, session.last, session.env.finished, session.env.tasks)


@contextlib.contextmanager
def isolated_rngs(seed: int) -> Iterator[None]:
    """Seed Python's, numpy's and torch's *global* generators with ``seed`` for the block, then put back
    what they were. The libraries trained here draw from them (SB3 shuffles minibatches with
    ``numpy.random``; TorchRL and SB3 sample actions with torch's generator): this makes their runs
    repeatable without leaving the caller's generators changed."""
    import torch

    py_state, np_state = random.getstate(), np.random.get_state()  # noqa: NPY002 - the global one, on purpose
    try:
        with torch.random.fork_rng(devices=[]):
            random.seed(seed)
            np.random.seed(seed)  # noqa: NPY002 - what SB3 draws from
            torch.manual_seed(seed)
            yield
    finally:
        random.setstate(py_state)
        np.random.set_state(np_state)  # noqa: NPY002 - put back
