"""The layered learner driven by arrays: :meth:`ArrayInterface.act_arrays` and :meth:`~ArrayInterface.learn_arrays`.

``act`` and ``learn`` speak PettingZoo's per-agent dicts; turning them into the learner's arrays (and the
actions back into a dict) costs about as much per robot as the learner's own compiled step. A caller that
holds the swarm's rows as arrays already -- :func:`swarmpqa.vector_env` hands out ``(num_envs, n_agents,
D)`` observations, ``infos["reward_terms"]`` and boolean done flags -- skips that with the array twins::

    venv = swarmpqa.vector_env(1, n_agents=8, autoreset=False)
    obs, _ = venv.reset(seed=0)
    robots, x = np.arange(8), obs[0]
    while robots.size:
        acts = agent.act_arrays(x, robots)
        full = np.zeros((1, 8), np.int64)
        full[0, robots] = acts
        nxt, _, term, trunc, infos = venv.step(full)
        done = term[0, robots] | trunc[0, robots]
        agent.learn_arrays(x, acts, infos["reward_terms"][0, robots], nxt[0, robots], term[0, robots],
                           trunc[0, robots], robots)
        robots = robots[~done]
        x = nxt[0, robots]

Rows are robots: row ``i`` of every argument belongs to robot ``robots[i]``, an index into the learner's
``agent_names`` (robot ``i`` owns table ``i`` unless the table is shared; with a shared table an index may
appear several times, e.g. robot ``i`` of several worlds). Every row acts: the caller passes the robots
still in their period. The numbers are those of the dict methods given the same rows
(``tests/test_learning_arrays.py``). The context that ``learn_arrays`` computes for the next observations
is reused by the next ``act_arrays`` given the same rows (all of them, or those not done) for the same
robots; rows are compared by value, so a reused buffer is safe. The dict methods' probe does not see
these calls, and a context's ``names`` are its row numbers here.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from swarmpqa.learning.behaviours import TERMS


class ArrayInterface:
    """Array twins of ``act`` / ``learn`` for :class:`~swarmpqa.learning.agent.LayeredQAgent` (see the module
    docstring)."""

    def act_arrays(self: Any, observations: np.ndarray, robots: np.ndarray | None = None) -> np.ndarray:
        """Actions ``(n,)`` int64 of the robots ``robots`` (default ``0..n-1``) whose observations are the rows
        of ``observations`` ``(n, D)``."""
        x = _rows(observations, self.geometry.layout.size, "observations")
        robots = self._robots(robots, len(x))
        if not len(x):
            return np.zeros(0, np.int64)
        ctx = self._pending_context(x, robots)
        if ctx is None:
            ctx = self._array_context(x, robots)
        behaviour, actions = self._select(ctx)
        self._array_last = (x, robots, ctx, behaviour)
        return actions

    def learn_arrays(self: Any, observations: np.ndarray, actions: np.ndarray, reward_terms: np.ndarray,
                     next_observations: np.ndarray, terminated: np.ndarray, truncated: np.ndarray,
                     robots: np.ndarray | None = None) -> None:
        """One batched Q update for the rows that acted: ``actions`` ``(n,)``, ``reward_terms`` ``(n, 4)`` in
        the order ``static, dynamic, goal, task`` (the env's ``reward_terms``), ``next_observations``
        ``(n, D)``, ``terminated`` / ``truncated`` ``(n,)`` bool (a no-op in evaluation mode, but the next
        context is kept)."""
        size = self.geometry.layout.size
        x = _rows(observations, size, "observations")
        n = len(x)
        robots = self._robots(robots, n)
        acts = np.asarray(actions)
        if acts.shape != (n,) or not (np.issubdtype(acts.dtype, np.integer) and acts.dtype != bool):
            raise ValueError(f"actions must be {n} ints, got {acts.dtype} array of shape {acts.shape}")
        acts = acts.astype(np.int64, copy=False)
        if n and (acts.min() < 0 or acts.max() >= self.n_actions):
            raise ValueError(f"actions must lie in [0, {self.n_actions}), got {acts.min()}..{acts.max()}")
        terms = np.asarray(reward_terms, dtype=np.float64)
        if terms.shape != (n, len(TERMS)):
            raise ValueError(f"reward_terms must have shape ({n}, {len(TERMS)}) (terms {TERMS}), got {terms.shape}")
        terms = np.ascontiguousarray(terms)
        terminal, trunc = (_flags(v, n, name) for v, name in ((terminated, "terminated"), (truncated, "truncated")))
        if not n:
            return
        nx = _rows(next_observations, size, "next_observations")
        if len(nx) != n:
            raise ValueError(f"next_observations must have {n} rows, got {len(nx)}")
        last = getattr(self, "_array_last", None)
        if last is not None and np.array_equal(last[0], x) and np.array_equal(last[1], robots):
            ctx, behaviour = last[2], last[3]
        else:  # act_arrays was not called on these rows: rebuild, and assume the coordinator's greedy choice
            ctx = self._array_context(x, robots)
            behaviour = self.coordinator.choose(ctx.states[:, len(self.behaviours)], ctx.tables, False,
                                                ctx.applicable)
        nxt = self._array_context(nx, robots)
        self._array_pending = (nx, robots, nxt, ~(terminal | trunc))
        self._array_last = None
        if self.training:
            self._update(ctx, behaviour, acts, terms, nxt, terminal)

    # ------------------------------------------------------------------ internals
    def _pending_context(self: Any, x: np.ndarray, robots: np.ndarray) -> Any:
        """The context ``learn_arrays`` kept for these rows: all its rows, or those still in their period."""
        pending = getattr(self, "_array_pending", None)
        if pending is None:
            return None
        nx, was, ctx, keep = pending
        if np.array_equal(was, robots) and np.array_equal(nx, x):
            return ctx
        if not keep.all() and np.array_equal(was[keep], robots) and np.array_equal(nx[keep], x):
            return ctx.subset(keep)
        return None

    def _robots(self: Any, robots: np.ndarray | None, n: int) -> np.ndarray:
        if robots is None:
            if n > len(self.agent_names):
                raise ValueError(f"{n} rows but this learner drives {len(self.agent_names)} robots: pass robots")
            return np.arange(n, dtype=np.int64)
        r = np.asarray(robots)
        if r.shape != (n,) or not (np.issubdtype(r.dtype, np.integer) and r.dtype != bool):
            raise ValueError(f"robots must be {n} ints (indices into agent_names), got {r.dtype} array of shape "
                             f"{r.shape}")
        r = r.astype(np.int64)
        if n and (r.min() < 0 or r.max() >= len(self.agent_names)):
            raise ValueError(f"robots must lie in [0, {len(self.agent_names)}), got {r.min()}..{r.max()}")
        if not self.config.shared_table and len(np.unique(r)) != n:
            raise ValueError("robots must be distinct when every robot has its own table (shared_table=False)")
        return r

    def _array_context(self: Any, x: np.ndarray, robots: np.ndarray) -> Any:
        from swarmpqa.learning.agent import _Context

        tables = np.zeros(len(robots), np.int64) if self.config.shared_table else robots
        base = tables * self.qtable.n_states
        if self.compiled is not None:
            return _Context(range(len(robots)), tables, base, *self.compiled.context(x))
        values = self.extractor.values(x)
        states = self.encoder.encode(values)
        allowed, goal_safe = self.rules.allowed(x, values)
        applicable = self.coordinator.applicable(states[:, len(self.behaviours)], goal_safe)
        return _Context(range(len(robots)), tables, base, states, allowed, applicable)


def _rows(values: Any, size: int, name: str) -> np.ndarray:
    """A float64 copy of ``values`` checked as ``(n, size)`` finite rows."""
    try:
        x = np.array(values, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be an (n, {size}) array of numbers: {err}") from None
    if x.ndim != 2 or x.shape[1] != size:
        raise ValueError(f"{name} must have shape (n, {size}), got {x.shape}")
    if not np.isfinite(x.sum()):
        raise ValueError(f"{name} rows {np.flatnonzero(~np.isfinite(x).all(axis=1)).tolist()} contain NaN or inf")
    return x


def _flags(values: Any, n: int, name: str) -> np.ndarray:
    v = np.asarray(values)
    if v.shape != (n,) or v.dtype != bool:
        raise ValueError(f"{name} must be a bool array of shape ({n},), got {v.dtype} array of shape {v.shape}")
    return v
