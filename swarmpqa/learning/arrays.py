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

from swarmpqa.learning import _context_kernels as _ck
from swarmpqa.learning.behaviours import TERMS
from swarmpqa.learning.compiled import StepContext, _zeros


class ArrayInterface:
    """Array twins of ``act`` / ``learn`` for :class:`~swarmpqa.learning.agent.LayeredQAgent` (see the module
    docstring)."""

    def act_arrays(self: Any, observations: np.ndarray, robots: np.ndarray | None = None) -> np.ndarray:
        """Actions ``(n,)`` int64 of the robots ``robots`` (default ``0..n-1``) whose observations are the rows
        of ``observations`` ``(n, D)``."""
        pending = getattr(self, "_array_pending", None)
        ref, ref_robots = (pending[0], pending[1]) if pending is not None else (_NO_ROWS, _NO_INT)
        x, feats, robots, same = self._prepare(observations, robots, "observations", ref, ref_robots)
        if not len(x):
            return np.zeros(0, np.int64)
        ctx = pending[2] if same else self._pending_subset(x, robots)
        if ctx is None:
            ctx = self._array_context(x, feats, robots)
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
        last = getattr(self, "_array_last", None)
        ref, ref_robots = (last[0], last[1]) if last is not None else (_NO_ROWS, _NO_INT)
        x, feats, robots, same = self._prepare(observations, robots, "observations", ref, ref_robots)
        n = len(x)
        acts = _ints(actions, n, "actions")
        if not _ck.in_range(acts, self.n_actions):
            raise ValueError(f"actions must lie in [0, {self.n_actions}), got {acts.min()}..{acts.max()}")
        terms = np.asarray(reward_terms, dtype=np.float64)
        if terms.shape != (n, len(TERMS)):
            raise ValueError(f"reward_terms must have shape ({n}, {len(TERMS)}) (terms {TERMS}), got {terms.shape}")
        terms = np.ascontiguousarray(terms)
        terminal, trunc = _flags(terminated, n, "terminated"), _flags(truncated, n, "truncated")
        nx = next_observations if isinstance(next_observations, np.ndarray) else np.asarray(next_observations)
        if nx.ndim != 2 or len(nx) != n:
            raise ValueError(f"next_observations must have {n} rows, got an array of shape {nx.shape}")
        nx, next_feats, _, _ = self._prepare(nx, robots, "next_observations")
        if not n:
            return
        if same:
            ctx, behaviour = last[2], last[3]
        else:  # act_arrays was not called on these rows: rebuild, and assume the coordinator's greedy choice
            ctx = self._array_context(x, feats, robots)
            behaviour = self.coordinator.choose(ctx.states[:, len(self.behaviours)], ctx.tables, False,
                                                ctx.applicable)
        nxt = self._array_context(nx, next_feats, robots)
        self._array_pending = (nx, robots, nxt, terminal, trunc)
        self._array_last = None
        if self.training:
            self._update(ctx, behaviour, acts, terms, nxt, terminal)

    # ------------------------------------------------------------------ internals
    def _prepare(self: Any, values: Any, robots: Any, name: str, ref: np.ndarray = None,
                 ref_robots: np.ndarray = None) -> tuple[np.ndarray, Any, np.ndarray, bool]:
        """``(rows, features, robots, same)``: checked float64 rows, what the compiled context needs of them
        (``CompiledStep.prepare``), the robots as int64 (default ``0..n-1``), and whether both equal ``ref`` /
        ``ref_robots``."""
        size = self.geometry.layout.size
        x = values if isinstance(values, np.ndarray) else np.asarray(values)
        if x.ndim != 2 or x.shape[1] != size or x.dtype.kind not in "fiu":
            raise ValueError(f"{name} must be an (n, {size}) array of numbers, got {x.dtype} array of shape "
                             f"{x.shape}")
        n = len(x)
        if robots is None:
            if n > len(self.agent_names):
                raise ValueError(f"{n} rows but this learner drives {len(self.agent_names)} robots: pass robots")
            r = _arange(n)
        else:
            r = _ints(robots, n, "robots")
        distinct = not self.config.shared_table
        x64, w, values, yx, flags = self.compiled.prepare(x, r, len(self.agent_names), distinct,
                                                 _NO_ROWS if ref is None else ref,
                                                 _NO_INT if ref_robots is None else ref_robots)
        if flags & (_ck.NOT_FINITE | _ck.BAD_ROBOT | _ck.REPEATED_ROBOT):
            self._reject(x64, r, name, flags)
        return x64, (w, values, yx), r, bool(flags & _ck.SAME_AS_REF)

    def _reject(self: Any, x: np.ndarray, robots: np.ndarray, name: str, flags: int) -> None:
        if flags & _ck.NOT_FINITE:
            raise ValueError(f"{name} rows {np.flatnonzero(~np.isfinite(x).all(axis=1)).tolist()} contain NaN "
                             "or inf")
        if flags & _ck.BAD_ROBOT:
            raise ValueError(f"robots must lie in [0, {len(self.agent_names)}), got {robots.min()}..{robots.max()}")
        raise ValueError("robots must be distinct when every robot has its own table (shared_table=False)")

    def _pending_subset(self: Any, x: np.ndarray, robots: np.ndarray) -> Any:
        """The context ``learn_arrays`` kept, for the rows still in their period (when those are ``x``)."""
        pending = getattr(self, "_array_pending", None)
        if pending is None:
            return None
        nx, was, ctx, terminal, trunc = pending
        keep = ~(terminal | trunc)
        if not keep.all() and np.array_equal(was[keep], robots) and np.array_equal(nx[keep], x) and \
                np.array_equal(np.signbit(nx[keep]), np.signbit(x)):
            return ctx.subset(keep)
        return None

    def _array_context(self: Any, x: np.ndarray, feats: Any, robots: np.ndarray) -> Any:
        n = len(robots)
        if self.config.shared_table:
            tables = base = _zeros(n)
        else:
            tables, base = robots, robots * self.qtable.n_states
        return StepContext(range(n), tables, base, *self.compiled.context_from(x, *feats))


_NO_ROWS = np.zeros((0, 0))
_NO_INT = np.zeros(0, np.int64)
_ARANGES: dict[int, np.ndarray] = {}


def _arange(n: int) -> np.ndarray:
    got = _ARANGES.get(n)
    if got is None:
        got = _ARANGES[n] = np.arange(n, dtype=np.int64)
        got.flags.writeable = False
    return got


def _ints(values: Any, n: int, name: str) -> np.ndarray:
    a = values if isinstance(values, np.ndarray) else np.asarray(values)
    if a.shape != (n,) or a.dtype.kind not in "iu":
        raise ValueError(f"{name} must be {n} ints, got {a.dtype} array of shape {a.shape}")
    return a if a.dtype == np.int64 else a.astype(np.int64)


def _flags(values: Any, n: int, name: str) -> np.ndarray:
    v = values if isinstance(values, np.ndarray) else np.asarray(values)
    if v.shape != (n,) or v.dtype != bool:
        raise ValueError(f"{name} must be a bool array of shape ({n},), got {v.dtype} array of shape {v.shape}")
    return v
