"""Action-selection strategies: interchangeable objects, each with its own ``numpy.random.Generator``.

Every strategy is one member of a single family, so that a whole swarm whose robots use different
behaviours (and hence strategies) is served by one vectorised draw (:class:`MixedSelector`)::

    p(a | s) = (1 - eps) * softmax(q_scale * Q(s, .) + prior_scale * prior(.)) + eps / A,

then floored at ``min_prob`` and renormalised, so no probability is ever zero while learning (the
evaluation strategy ``greedy`` has no floor: it is an exact argmax).

=================== ============ ============= ======= ==========================================
strategy            q_scale      prior_scale   eps     meaning
=================== ============ ============= ======= ==========================================
``random``          0            0             0       the paper's RA: uniform
``boltzmann``       ln k         0             0       eq. 4: ``p ~ k ** Q``
``pqa``             ln k         1             0       eq. 4 weighted by the PQA rank prior
``epsilon_greedy``  huge         0             eps     greedy (ties uniform), eps uniform
``greedy``          huge         0 or large    0       argmax Q; ties go to the prior's best action
                                                       when it has one (PQA-trained behaviours),
                                                       else they are drawn uniformly
=================== ============ ============= ======= ==========================================

``prior`` rows are log-weights from :mod:`swarmpqa.learning.priors` (``rank * ln(rank_decay)``). For the
greedy strategies (``q_scale = 1e9``) Q differences below about 1e-6 count as ties.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from swarmpqa.learning import _kernels as _k

GREEDY_SCALE = 1e9
GREEDY_PRIOR_SCALE = 1e3  # a greedy tie-break by the prior must not turn into a draw from it


def _as_rng(rng: np.random.Generator | int | None) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None or (isinstance(rng, (int, np.integer)) and not isinstance(rng, bool) and rng >= 0):
        return np.random.default_rng(rng)
    raise ValueError(f"rng must be a numpy.random.Generator, a seed >= 0 or None, got {rng!r}")


def _scaled(x, scale):
    """``x * scale`` with ``scale`` a scalar or a per-row ``(n,)`` array."""
    if np.ndim(scale):
        return x * np.asarray(scale, dtype=float)[:, None]
    return x * float(scale)


def _column(x) -> np.ndarray | float:
    """A per-row parameter as a column for broadcasting; a scalar stays a scalar."""
    return np.asarray(x, dtype=float)[:, None] if np.ndim(x) else float(x)


def weights(q: np.ndarray, prior: np.ndarray | None, q_scale, prior_scale, epsilon, min_prob,
            mask: np.ndarray | None = None) -> np.ndarray:
    """Unnormalised selection weights ``(n, A)`` of the family (rows sum to anything > 0).

    Every parameter is a scalar or ``(n,)``. ``prior`` is added as ``prior_scale * prior`` (pass
    ``prior_scale=1`` for rows already scaled). ``mask`` (``(n, A)`` bool, at least one True per row)
    removes actions altogether: they get weight 0; the floor and epsilon apply to the others. The floor
    is relative: an action gets at least ``min_prob`` of its row's total before flooring, which is the
    same as flooring the normalised probabilities and renormalising.
    """
    logits = _scaled(np.asarray(q, dtype=float), q_scale)
    if prior is not None:
        logits += _scaled(prior, prior_scale) if np.ndim(prior_scale) or prior_scale != 1 else prior
    if mask is not None:
        logits = np.where(mask, logits, -np.inf)
    p = np.exp(logits - logits.max(axis=1, keepdims=True))
    if np.any(epsilon):
        e = _column(epsilon)
        width = p.shape[1] if mask is None else mask.sum(axis=1, keepdims=True)
        p = (1.0 - e) * p / p.sum(axis=1, keepdims=True) + e / width
        if mask is not None:
            p *= mask
    if np.any(min_prob):
        low = p.sum(axis=1, keepdims=True) * _column(min_prob)
        p = np.maximum(p, low if mask is None else low * mask)
    return p


def probabilities(q: np.ndarray, prior: np.ndarray | None, q_scale, prior_scale, epsilon,
                  min_prob, mask: np.ndarray | None = None) -> np.ndarray:
    """Selection probabilities ``(n, A)`` of the family (:func:`weights`, normalised)."""
    p = weights(q, prior, q_scale, prior_scale, epsilon, min_prob, mask)
    return p / p.sum(axis=1, keepdims=True)


def sample(p: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Inverse-CDF draw of one action per row of the (unnormalised) weights ``p``, uniforms ``u`` in [0, 1)."""
    cdf = np.add.accumulate(p, axis=1)
    return (cdf >= (u * cdf[:, -1])[:, None]).argmax(axis=1)


class Strategy:
    """Base: the family's parameters plus a generator. Subclasses only set the parameters."""

    name = "strategy"
    uses_prior = False

    def __init__(self, rng: np.random.Generator | int | None = None, min_prob: float = 1e-6) -> None:
        if isinstance(min_prob, bool) or not isinstance(min_prob, (int, float)) or not 0 < min_prob < 0.01:
            raise ValueError(f"min_prob must be a number in (0, 0.01), got {min_prob!r}")
        self.rng = _as_rng(rng)
        self.min_prob = min_prob
        self.q_scale, self.prior_scale, self.epsilon = 0.0, 0.0, 0.0

    def probabilities(self, q: np.ndarray, prior: np.ndarray | None = None,
                      mask: np.ndarray | None = None) -> np.ndarray:
        """``(n, A)`` selection probabilities for Q rows ``q`` ``(n, A)`` and prior logits ``prior``
        (``mask``: the allowed actions of each row, all by default)."""
        if self.uses_prior and prior is None:
            raise ValueError(f"strategy {self.name!r} needs prior logits")
        return probabilities(q, prior if self.prior_scale else None, self.q_scale, self.prior_scale,
                             self.epsilon, self.min_prob, mask)

    def select(self, q: np.ndarray, prior: np.ndarray | None = None,
               mask: np.ndarray | None = None) -> np.ndarray:
        """One action per row, drawn with this strategy's generator."""
        if self.uses_prior and prior is None:
            raise ValueError(f"strategy {self.name!r} needs prior logits")
        p = weights(q, prior if self.prior_scale else None, self.q_scale, self.prior_scale, self.epsilon,
                    self.min_prob, mask)
        return sample(p, self.rng.random(len(p)))

    def greedy(self) -> Strategy:
        """The evaluation counterpart: greedy in Q, ties broken by this strategy's prior if it has one."""
        return GreedyStrategy(self.rng, tie_prior=self.uses_prior)

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(q_scale={self.q_scale:g}, prior_scale={self.prior_scale:g}, "
                f"epsilon={self.epsilon:g})")


class RandomStrategy(Strategy):
    """The paper's RA: every action equally likely, whatever Q says."""

    name = "random"


class BoltzmannStrategy(Strategy):
    """Eq. 4: ``p(a|s) ~ k ** Q(s, a)`` with ``k > 1``."""

    name = "boltzmann"

    def __init__(self, k: float, rng=None, min_prob: float = 1e-6) -> None:
        super().__init__(rng, min_prob)
        if not (isinstance(k, (int, float)) and math.isfinite(k) and k > 1):
            raise ValueError(f"k must be a finite number > 1, got {k!r}")
        self.k = float(k)
        self.q_scale = math.log(self.k)


class PQAStrategy(BoltzmannStrategy):
    """The paper's PQA: eq. 4 weighted by the prior rank of each action (``rank_decay ** rank``)."""

    name = "pqa"
    uses_prior = True

    def __init__(self, k: float, rng=None, min_prob: float = 1e-6) -> None:
        super().__init__(k, rng, min_prob)
        self.prior_scale = 1.0


class EpsilonGreedyStrategy(Strategy):
    """Greedy in Q (ties uniform) with probability ``1 - epsilon``, else uniform."""

    name = "epsilon_greedy"

    def __init__(self, epsilon: float, rng=None, min_prob: float = 1e-6) -> None:
        super().__init__(rng, min_prob)
        if not (isinstance(epsilon, (int, float)) and 0 <= epsilon <= 1):
            raise ValueError(f"epsilon must be in [0, 1], got {epsilon!r}")
        self.q_scale, self.epsilon = GREEDY_SCALE, float(epsilon)


class GreedyStrategy(Strategy):
    """Argmax Q for evaluation; ties go to the prior's best action (``tie_prior``) or are uniform."""

    name = "greedy"

    def __init__(self, rng=None, min_prob: float = 1e-6, tie_prior: bool = False) -> None:
        super().__init__(rng, min_prob)
        self.min_prob = 0.0  # an exact argmax: evaluation never explores
        self.q_scale = GREEDY_SCALE
        self.prior_scale = GREEDY_PRIOR_SCALE if tie_prior else 0.0
        self.tie_prior = bool(tie_prior)
        self.uses_prior = self.tie_prior

    def greedy(self) -> Strategy:
        return self


def make_strategy(name: str, rng: np.random.Generator | int | None = None, *, k: float = 10.0,
                  epsilon: float = 0.1, min_prob: float = 1e-6) -> Strategy:
    """A strategy by name: ``random``, ``boltzmann``, ``pqa``, ``epsilon_greedy`` or ``greedy``."""
    if name == "random":
        return RandomStrategy(rng, min_prob)
    if name == "boltzmann":
        return BoltzmannStrategy(k, rng, min_prob)
    if name == "pqa":
        return PQAStrategy(k, rng, min_prob)
    if name == "epsilon_greedy":
        return EpsilonGreedyStrategy(epsilon, rng, min_prob)
    if name == "greedy":
        return GreedyStrategy(rng, min_prob)
    raise ValueError(f"unknown strategy {name!r}; known: random, boltzmann, pqa, epsilon_greedy, greedy")


class MixedSelector:
    """One vectorised draw for a batch whose row ``i`` follows ``strategies[which[i]]``.

    Each strategy's own generator supplies the uniforms of its rows; strategies that share one generator
    (the agent's behaviours do) cost a single ``random(n)`` call per step.
    """

    def __init__(self, strategies: Sequence[Strategy]) -> None:
        self.strategies = list(strategies)
        self._qs = np.array([s.q_scale for s in strategies])
        self._ps = np.array([s.prior_scale for s in strategies])
        self._eps = np.array([s.epsilon for s in strategies])
        self._floor = np.array([s.min_prob for s in strategies])
        self.uses_prior = bool(self._ps.any())
        self._rngs = list({id(s.rng): s.rng for s in strategies}.values())
        self._rng_of = np.array([[r is s.rng for r in self._rngs].index(True) for s in strategies])
        # a parameter every strategy shares is passed as a scalar (no per-row gather)
        self._uniform = {id(v): bool((v == v[0]).all()) for v in (self._qs, self._ps, self._eps, self._floor)}

    def _per_row(self, values: np.ndarray, which: np.ndarray):
        """A scalar when every strategy agrees, else the per-row values."""
        return float(values[0]) if self._uniform[id(values)] else values.take(which)

    def weights(self, which: np.ndarray, q: np.ndarray, prior: np.ndarray | None,
                mask: np.ndarray | None = None, prescaled: bool = False) -> np.ndarray:
        """Unnormalised weights; ``prescaled`` says ``prior`` rows already carry their prior scale."""
        use = prior if self.uses_prior else None
        ps = 1.0 if prescaled else self._per_row(self._ps, which)
        return weights(q, use, self._per_row(self._qs, which), ps, self._per_row(self._eps, which),
                       self._per_row(self._floor, which), mask)

    def probabilities(self, which: np.ndarray, q: np.ndarray, prior: np.ndarray | None,
                      mask: np.ndarray | None = None, prescaled: bool = False) -> np.ndarray:
        p = self.weights(which, q, prior, mask, prescaled)
        return p / p.sum(axis=1, keepdims=True)

    def select(self, which: np.ndarray, q: np.ndarray, prior: np.ndarray | None,
               mask: np.ndarray | None = None, prescaled: bool = False) -> np.ndarray:
        p = self.weights(which, q, prior, mask, prescaled)
        return sample(p, self.uniforms(which))

    def uniforms(self, which: np.ndarray) -> np.ndarray:
        """One uniform per row, from the generator of the row's strategy (one call per generator)."""
        n = len(which)
        if len(self._rngs) == 1:
            return self._rngs[0].random(n)
        return np.choose(self._rng_of.take(which), [r.random(n) for r in self._rngs])

    def select_rows(self, q_rows: np.ndarray, rows: np.ndarray, which: np.ndarray, prior_table: np.ndarray,
                    prior_rows: np.ndarray, mask_table: np.ndarray, masked: bool) -> np.ndarray:
        """:meth:`select` on gathered rows, compiled: row ``i`` has Q-values ``q_rows[rows[i]]``, prior
        ``prior_table[prior_rows[i]]`` (already scaled) and allowed actions ``mask_table[which[i]]``
        (when ``masked``). The draws and the result are those of :meth:`select`."""
        z = _k.logits(q_rows, rows, which, self._qs, prior_table, prior_rows, self.uses_prior, mask_table,
                      masked)
        np.exp(z, out=z)
        return _k.sample_weights(z, which, self._eps, self._floor, mask_table, masked, self.uniforms(which))
