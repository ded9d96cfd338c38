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
``greedy``          huge         0             0       argmax Q (:func:`greedy_choice`)
=================== ============ ============= ======= ==========================================

``prior`` rows are log-weights from :mod:`swarmpqa.learning.priors` (``rank * ln(rank_decay)``). In the
family's draw (``epsilon_greedy`` and ``greedy`` as *training* strategies, ``q_scale = 1e9``) Q differences
below about 1e-6 count as ties. The evaluation of a trained learner does not draw from the family: it is
:func:`greedy_choice`, an exact argmax over the experienced allowed actions, with its own generator for
ties.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from swarmpqa import libm

GREEDY_SCALE = 1e9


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
    p = libm.exp(logits - logits.max(axis=1, keepdims=True))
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


def greedy_choice(q: np.ndarray, allowed: np.ndarray | None, u: np.ndarray, experienced: np.ndarray | None = None,
                  prior: np.ndarray | None = None) -> np.ndarray:
    """The greedy action of every row: the best Q-value among the allowed actions.

    ``experienced`` (``(n, A)`` bool, optional) narrows the choice to the actions tried in that state:
    an untried action has no estimate. A row with no candidate left is a tie between all its allowed
    actions. Ties -- equal best values, or such a row -- go to the best ``prior`` logit when a prior is
    given, else to a uniform draw among the tied actions with ``u`` (``(n,)`` uniforms in [0, 1), drawn
    by the caller's generator, so an evaluation never consumes the training generator).
    """
    q = np.asarray(q, dtype=float)
    ok = np.ones(q.shape, bool) if allowed is None else np.asarray(allowed, bool)
    cand = ok if experienced is None else ok & experienced
    none = ~cand.any(axis=1)
    if none.any():
        cand = np.where(none[:, None], ok, cand)
    z = np.where(cand, q, -np.inf)
    z = np.where(none[:, None] & cand, 0.0, z)  # a row with nothing tried: all its allowed actions tie
    tied = cand & (z == z.max(axis=1, keepdims=True))
    if prior is not None:
        return np.where(tied, prior, -np.inf).argmax(axis=1)
    count = tied.sum(axis=1)
    rank = np.minimum((np.asarray(u) * count).astype(np.int64), count - 1)  # which of the tied ones
    return (np.cumsum(tied, axis=1) > rank[:, None]).argmax(axis=1)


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
    """Argmax Q (:func:`greedy_choice`); ties go to the prior's best action (``tie_prior``) or are drawn
    uniformly with this strategy's generator."""

    name = "greedy"

    def __init__(self, rng=None, min_prob: float = 1e-6, tie_prior: bool = False) -> None:
        super().__init__(rng, min_prob)
        self.min_prob = 0.0  # an exact argmax: never explores
        self.q_scale = GREEDY_SCALE
        self.tie_prior = bool(tie_prior)
        self.uses_prior = self.tie_prior

    def probabilities(self, q: np.ndarray, prior: np.ndarray | None = None,
                      mask: np.ndarray | None = None) -> np.ndarray:
        if self.tie_prior and prior is None:
            raise ValueError(f"strategy {self.name!r} needs prior logits")
        z = np.where(np.ones(np.shape(q), bool) if mask is None else mask, q, -np.inf)
        tied = z == z.max(axis=1, keepdims=True)
        if self.tie_prior:
            first = np.where(tied, prior, -np.inf).argmax(axis=1)
            tied = np.zeros_like(tied)
            tied[np.arange(len(first)), first] = True
        return tied / tied.sum(axis=1, keepdims=True)

    def select(self, q: np.ndarray, prior: np.ndarray | None = None,
               mask: np.ndarray | None = None) -> np.ndarray:
        if self.tie_prior and prior is None:
            raise ValueError(f"strategy {self.name!r} needs prior logits")
        return greedy_choice(q, mask, self.rng.random(len(q)), prior=prior if self.tie_prior else None)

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

    @property
    def rng(self) -> np.random.Generator:
        """The generator the first behaviour draws from (the layer gives every behaviour the same one)."""
        return self._rngs[0]

    def kernel_params(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, bool]:
        """The per-behaviour constants the selection kernel draws with: ``(q_scale, prior_scale, epsilon,
        floor, uses_prior)``, the first fields of its ``Selection`` record."""
        return self._qs, self._ps, self._eps, self._floor, self.uses_prior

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
