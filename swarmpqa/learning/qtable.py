"""Tabular Q-values for a whole swarm, read and updated with one array operation per step.

A :class:`QTable` holds ``n_tables`` independent tables (one per robot, or a single shared one) of
``n_states x n_actions`` values, all starting at 0, and the visit count ``n(s, a)`` of every pair. The
update is the paper's eq. 5 with the learning rate of eq. 6::

    Q(s, a) <- (1 - a_n) Q(s, a) + a_n (r + gamma * max_a' Q(s', a')),    a_n = 1 / (1 + n(s, a))

where ``n`` counts the visit being made (the first update of a pair uses ``a_n = 1/2``: the zero
start counts as one pseudo-sample, so Q is the mean of the zero and the targets seen). Terminal
transitions (a robot reached its goal or crashed) use the target ``r`` with no bootstrap; truncated ones
bootstrap as usual.

A batch may update the same pair several times (a shared table, several robots in the same state).
All targets are computed from the Q-values *before* the batch, and the visit-count schedule then has an
exact, order-free closed form: with ``W = (n + 1) Q`` every visit adds its target to ``W``, so ``k``
visits in one batch give ``Q' = ((n + 1) Q + sum(targets)) / (n + k + 1)``. This is exactly what ``k``
sequential updates with those targets give. With a constant learning rate ``lr`` the ``k`` visits give
``Q' = (1 - lr)**k Q + (1 - (1 - lr)**k) * mean(targets)`` (exact when the targets agree).
"""

from __future__ import annotations

import numpy as np

from swarmpqa.learning import _kernels as _k

MAX_ENTRIES = 2**28  # Q values (float64) + visit counts (int32): 12 bytes per entry
_NO_MASK = np.zeros((0, 1), bool)
_NO_INDEX = np.zeros(0, np.int64)


class QTable:
    """``n_tables`` Q-tables of shape ``(n_states, n_actions)`` with visit counts."""

    def __init__(self, n_tables: int, n_states: int, n_actions: int, gamma: float = 0.9,
                 learning_rate: float | None = None) -> None:
        for name, v in (("n_tables", n_tables), ("n_states", n_states), ("n_actions", n_actions)):
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
                raise ValueError(f"QTable.{name} must be an int >= 1, got {v!r}")
        if not 0 <= gamma < 1:
            raise ValueError(f"QTable.gamma must be in [0, 1), got {gamma!r}")
        if learning_rate is not None and not 0 < learning_rate <= 1:
            raise ValueError(f"QTable.learning_rate must be None or in (0, 1], got {learning_rate!r}")
        self.n_tables, self.n_states, self.n_actions = int(n_tables), int(n_states), int(n_actions)
        entries = self.n_tables * self.n_states * self.n_actions  # checked before anything is allocated
        if entries > MAX_ENTRIES:
            raise ValueError(f"QTable n_tables x n_states x n_actions must be <= {MAX_ENTRIES:,} entries "
                             f"({MAX_ENTRIES * 12 / 2**30:.0f} GiB of values and visit counts), got {entries:,} "
                             f"({self.n_tables} x {self.n_states} x {self.n_actions}): use fewer bin edges, "
                             "rays or robots, or shared_table=True")
        self.gamma = float(gamma)
        self.learning_rate = learning_rate
        self.q = np.zeros((self.n_tables, self.n_states, self.n_actions))  # (T, S, A)
        self.n = np.zeros((self.n_tables, self.n_states, self.n_actions), dtype=np.int32)  # visits
        self._views()

    def rehome(self, q: np.ndarray, n: np.ndarray) -> None:
        """Keep the values and counts in ``q`` and ``n`` from now on (views into a batch's stacked tables, of
        this table's shape), copying the current ones there first."""
        q[...] = self.q
        n[...] = self.n
        self.q, self.n = q, n
        self._views()

    def _views(self) -> None:
        """The flat views of ``q`` and ``n`` (rebuilt after a copy: deepcopy and pickle do not keep views)."""
        self.q_rows = self.q.reshape(-1, self.n_actions)  # views: (T*S, A) rows, (T*S*A,) entries
        self.n_rows = self.n.reshape(-1, self.n_actions)
        self._q_flat = self.q.reshape(-1)
        self._n_flat = self.n.reshape(-1)
        self._aranges: dict[int, np.ndarray] = {}

    _VIEWS = ("q_rows", "n_rows", "_q_flat", "_n_flat", "_aranges")

    def __getstate__(self) -> dict:
        """The state without the views (copy.deepcopy and pickle would copy each as a table of its own:
        three copies of the values and of the counts); :meth:`__setstate__` rebuilds them."""
        return {k: v for k, v in self.__dict__.items() if k not in self._VIEWS}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._views()

    # ------------------------------------------------------------------ reading
    def rows(self, tables: np.ndarray, states: np.ndarray) -> np.ndarray:
        """Flat row index ``table * n_states + state`` of each (table, state) pair."""
        return tables * self.n_states + states

    def values(self, tables: np.ndarray, states: np.ndarray) -> np.ndarray:
        """``(m, A)`` Q-values of the given (table, state) pairs."""
        return self.q_rows.take(self.rows(tables, states), axis=0)

    # ------------------------------------------------------------------ learning
    def targets(self, rewards: np.ndarray, next_rows: np.ndarray, terminal: np.ndarray,
                valid: np.ndarray | None = None) -> np.ndarray:
        """``r + gamma * max_a' Q(s', a')``, without the bootstrap where ``terminal``.

        ``next_rows`` and ``rewards`` are ``(m,)`` or ``(m, k)`` (k transitions per robot, sharing the
        robot's ``terminal`` flag of shape ``(m,)``); ``valid`` (bool, broadcastable to the gathered
        ``(m[, k], A)`` values) limits the max to the actions available in ``s'``.
        """
        nq = self.q_rows.take(next_rows, axis=0)  # (m[, k], A)
        boot = (nq if valid is None else np.where(valid, nq, -np.inf)).max(axis=-1)
        boot[terminal] = 0.0
        return rewards + self.gamma * boot

    def update(self, tables: np.ndarray, states: np.ndarray, actions: np.ndarray, rewards: np.ndarray,
               next_states: np.ndarray, terminal: np.ndarray, unique: bool = False,
               valid_next: np.ndarray | None = None) -> None:
        """Apply one batch of transitions (all arrays ``(m,)``).

        ``unique=True`` promises that no (table, state, action) occurs twice in the batch (one robot,
        one table each), which allows a cheaper path; the result is the same. ``valid_next`` limits the
        bootstrap max to the actions available in each next state.
        """
        rows = self.rows(tables, states)
        next_rows = self.rows(tables, next_states)
        if valid_next is None:
            self.batch_update(rows * self.n_actions + actions, next_rows, rewards, terminal, unique=unique)
        else:  # per-transition masks: the rows of valid_next are the transitions themselves
            self.batch_update(rows * self.n_actions + actions, next_rows, rewards, terminal, unique=unique,
                              valid=valid_next, valid_idx=self._arange(len(rows)))

    def batch_update(self, flat: np.ndarray, next_rows: np.ndarray, rewards: np.ndarray, terminal: np.ndarray,
                     group: int = 1, valid: np.ndarray | None = None, valid_idx: np.ndarray | None = None,
                     unique: bool = False) -> None:
        """:meth:`targets` then :meth:`apply` in one compiled pass (the same numbers).

        Transition ``t`` updates flat entry ``flat[t]`` from ``rewards[t]`` and next row ``next_rows[t]``
        (all ``(m,)``), terminal when ``terminal[t // group]``; ``valid[valid_idx[t]]`` (bool rows of
        width ``n_actions``) limits its bootstrap max.
        """
        lr = self.learning_rate
        if valid is None:
            valid, valid_idx = _NO_MASK, _NO_INDEX
        _k.q_update(self.record(), flat, next_rows, np.asarray(rewards, dtype=float), terminal, group, valid,
                    valid_idx, 0.0 if lr is None else float(lr), unique)

    def record(self) -> tuple:
        """This table as the kernels take it: a :class:`swarmpqa.learning._kernels.Table` as a plain tuple
        (:mod:`swarmpqa._records`), over the current flat arrays."""
        return self._q_flat, self._n_flat, self.n_actions, self.n_states, float(self.gamma)  # Table's fields

    def _arange(self, m: int) -> np.ndarray:
        got = self._aranges.get(m)
        if got is None:
            got = self._aranges[m] = np.arange(m, dtype=np.int64)
        return got

    def apply(self, flat: np.ndarray, target: np.ndarray, unique: bool = False) -> None:
        """Move the entries at flat indices ``flat`` towards ``target`` (the update rule itself)."""
        qf, nf = self._q_flat, self._n_flat
        lr = self.learning_rate
        if unique:
            visits = nf[flat] + 1
            nf[flat] = visits
            q_old = qf[flat]
            step = (1.0 / (1.0 + visits)) if lr is None else lr
            qf[flat] = q_old + step * (target - q_old)
            return
        q_old, n_old = qf[flat], nf[flat]
        np.add.at(nf, flat, 1)
        k = nf[flat] - n_old  # visits of each entry in this batch
        if lr is None:
            qf[flat] = q_old * (n_old + 1)  # W = (n + 1) Q
            np.add.at(qf, flat, target)
            qf[flat] = qf[flat] / (nf[flat] + 1)
        else:
            qf[flat] = 0.0
            np.add.at(qf, flat, target)
            keep = (1.0 - lr) ** k
            qf[flat] = keep * q_old + (1.0 - keep) * qf[flat] / k

    # ------------------------------------------------------------------ persistence helpers
    def state_dict(self) -> dict[str, np.ndarray]:
        return {"q": self.q, "n": self.n}

    def load_state_dict(self, q: np.ndarray, n: np.ndarray, what: str = "QTable") -> None:
        """Copy saved arrays in; shapes must match exactly."""
        for name, arr, ref in (("q", q, self.q), ("n", n, self.n)):
            if arr.shape != ref.shape:
                raise ValueError(f"{what}.{name} has shape {arr.shape}, this learner expects {ref.shape}")
        if not np.isfinite(q).all() or (n < 0).any():
            raise ValueError(f"{what} holds non-finite Q-values or negative visit counts")
        self.q[...] = q
        self.n[...] = n
