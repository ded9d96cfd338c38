"""The sections of :class:`~swarmpqa.learning.config.LayeredQConfig`: small frozen configs, one concern each.

======================= ==================== =====================================================================
section                 class                what it decides
======================= ==================== =====================================================================
``learning``            :class:`LearningConfig`     the update (paper eq. 4-6): discount, ``k``, learning rate, tables
``selection``           :class:`SelectionConfig`    the training draw and the greedy choice of every behaviour
``pqa``                 :class:`PQAConfig`          the priority search's priors (paper section II.B)
``safety``              :class:`SafetyConfig`       which actions a behaviour may choose (shield, half turn)
``state``               :class:`StateConfig`        the state vocabularies of the behaviours and the coordinator
``coordination``        :class:`CoordinationConfig` the layering: which behaviours, and who picks the driving one
======================= ==================== =====================================================================

Every field name is unique across the sections, so a flat ``KEY=VALUE`` (``--learner shield=false``,
``make_policy("layered", env, k=20)``) names one field of one section (:data:`SECTION_OF`). Each section
checks its own fields in ``__post_init__`` and raises a ``ValueError`` that names the field by its flat name
(``"LayeredQConfig.gamma must be in [0, 1), got 1.5"``); the rules that span sections (a danger level must
exist among the state's danger edges) are :class:`~swarmpqa.learning.config.LayeredQConfig`'s.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from swarmpqa import validation as check
from swarmpqa.config import REWARD_TERMS  # the env's reward terms, which the coordinator may weigh
from swarmpqa.learning.priors import RANK_RULES

BEHAVIOURS = ("static", "dynamic", "goal")
STRATEGIES = ("random", "boltzmann", "pqa", "epsilon_greedy", "greedy")
COORDINATORS = ("learned", "fixed")
EVALUATIONS = ("greedy", "stochastic")
GREEDY_SCOPES = ("experienced", "all")
GREEDY_FALLBACKS = ("prior", "uniform")
DIRECTION_FRAMES = ("goal", "world")
TURNAROUND_RULES = ("dead_ahead", "any")
MAX_EDGES = 8  # bin edges per tuple: tables grow with (edges + 1) ** rays, so longer tuples cannot fit memory


def field_name(name: str) -> str:
    """The name a message gives a field: ``LayeredQConfig.<flat name>``, the name a user types."""
    return f"LayeredQConfig.{name}"


def fail(name: str, msg: str, value: Any) -> None:
    """Raise the ``ValueError`` of a bad field."""
    raise ValueError(f"{field_name(name)} {msg}, got {value!r}")


def _set(cfg: Any, name: str, value: Any) -> None:
    object.__setattr__(cfg, name, value)


def _num(cfg: Any, name: str, **bounds: Any) -> None:
    _set(cfg, name, check.number(getattr(cfg, name), field_name(name), **bounds))


def _edges(cfg: Any, name: str) -> None:
    edges = check.sequence(getattr(cfg, name), field_name(name),
                           lambda x, n: check.number(x, n, lo=0, lo_open=True), max_len=MAX_EDGES,
                           what="positive bin edges")
    if any(b <= a for a, b in zip(edges, edges[1:])):
        fail(name, "must be strictly increasing positive bin edges", edges)
    _set(cfg, name, edges)


def _int(cfg: Any, name: str, lo: int, hi: int) -> None:
    _set(cfg, name, check.integer(getattr(cfg, name), field_name(name), lo=lo, hi=hi))


def _choice(cfg: Any, name: str, options: tuple[str, ...]) -> None:
    _set(cfg, name, check.choice(getattr(cfg, name), field_name(name), options))


def _bools(cfg: Any, *names: str) -> None:
    for name in names:
        _set(cfg, name, check.boolean(getattr(cfg, name), field_name(name)))


@dataclass(frozen=True)
class LearningConfig:
    """**Learning** (paper eq. 4-6).

    ``gamma`` the discount; ``k`` the base of the behaviours' selection probabilities ``p ~ k**Q`` (k > 1:
    larger is greedier); ``learning_rate`` ``None`` for the paper's schedule ``a_n = 1 / (1 + n(s, a))`` (n
    counts the visit being made, so the first update uses 1/2), or a constant in (0, 1]; ``shared_table``
    one set of tables for the whole swarm (every robot's experience trains every robot; the robots are
    identical) instead of one per robot; ``off_policy`` every behaviour learns from every transition with
    its own reward (else only the active one).
    """

    gamma: float = 0.9
    k: float = 10.0
    learning_rate: float | None = None
    shared_table: bool = True
    off_policy: bool = True

    def __post_init__(self) -> None:
        _num(self, "gamma", lo=0, hi=1, hi_open=True)
        _num(self, "k", lo=1, lo_open=True)
        if self.learning_rate is not None:
            _num(self, "learning_rate", lo=0, hi=1, lo_open=True)
        _bools(self, "shared_table", "off_policy")


@dataclass(frozen=True)
class SelectionConfig:
    """**Selection**: the training draw and the greedy choice.

    ``static_strategy`` / ``dynamic_strategy`` / ``goal_strategy`` each one of ``random, boltzmann, pqa,
    epsilon_greedy, greedy``; ``coordinator_strategy`` the same for the learned coordinator, whose PQA-style
    prior is the fixed-priority choice (``pqa``, the default); ``epsilon`` for epsilon-greedy; ``min_prob`` a
    floor that keeps every probability non-zero. ``evaluation`` is what ``train(False)`` does: ``greedy``
    (the protocol's evaluation) or ``stochastic`` (the training strategies' own draws, frozen). A greedy
    choice is the best Q-value among the *experienced* actions of the state (``greedy_scope="experienced"``:
    an action never tried there has no estimate, and with rewards <= 0 its initial 0 would otherwise outrank
    every tried action) or among all (``"all"``); a state with no experienced action is a tie between all
    its allowed actions, broken by ``greedy_fallback``: a uniform draw from the evaluation generator
    (``uniform``, the usual argmax tie-break) or the behaviour's prior (``prior``: the PQA ranking, the goal
    bearing; deterministic, but a deterministic prior can lock a greedy robot into a loop).
    """

    static_strategy: str = "pqa"
    dynamic_strategy: str = "boltzmann"
    goal_strategy: str = "boltzmann"
    coordinator_strategy: str = "pqa"
    epsilon: float = 0.1
    min_prob: float = 1e-6
    evaluation: str = "greedy"
    greedy_scope: str = "experienced"
    greedy_fallback: str = "uniform"

    def __post_init__(self) -> None:
        for name in ("static_strategy", "dynamic_strategy", "goal_strategy", "coordinator_strategy"):
            _choice(self, name, STRATEGIES)
        _num(self, "epsilon", lo=0, hi=1)
        _num(self, "min_prob", lo=0, hi=0.01, lo_open=True, hi_open=True)
        _choice(self, "evaluation", EVALUATIONS)
        _choice(self, "greedy_scope", GREEDY_SCOPES)
        _choice(self, "greedy_fallback", GREEDY_FALLBACKS)


@dataclass(frozen=True)
class PQAConfig:
    """**PQA**, the priority search (paper section II.B), and the behaviours' priors.

    ``rank_rule`` ``paper`` (cases 3 and 4 each give one fixed list: left turns first, or right turns first,
    -180 last) or ``bisector`` (rank by the angular distance between each action and the bisector of straight
    ahead and the repulsion: the same lists away from the case edges, -180 moving up near them);
    ``rank_decay`` in (0, 1): the action ranked r (0 = best) gets the weight ``rank_decay**r`` on top of
    ``k**Q``, faded by ``prior_fade`` = c: in a state visited n times the rank weight is
    ``rank_decay**(r * c / (c + n))`` -- a prior is a guess for states without experience, and a prior that
    never fades makes PQA repeat the same turns in a pocket for thousands of steps (single robot, 20 %
    obstacles: 94 of 120 training periods at the step limit without fading, 3 with c = 1); 0 never fades
    (the prior keeps its full weight); ``turnaround_deg`` the half-width of the turn-around window around 180
    degrees (15 gives the paper's 165-195); ``predict_steps`` how far ahead the dynamic prior predicts the
    neighbours.
    """

    rank_rule: str = "paper"
    rank_decay: float = 0.3
    prior_fade: float = 1.0
    turnaround_deg: float = 15.0
    predict_steps: float = 2.0

    def __post_init__(self) -> None:
        _choice(self, "rank_rule", RANK_RULES)
        _num(self, "rank_decay", lo=0, hi=1, lo_open=True, hi_open=True)
        _num(self, "prior_fade", lo=0)
        _num(self, "turnaround_deg", lo=0, hi=90, hi_open=True)
        _num(self, "predict_steps", lo=0)


@dataclass(frozen=True)
class SafetyConfig:
    """**Action rules**: which actions a behaviour may choose (every rule falls back to all actions when it
    leaves none).

    ``shield`` drops the actions whose one-step move would bring the robot within ``d_min`` of a sensed point
    (a sonar hit, or a neighbour at its predicted place): a one-step safety filter on the observation, as a
    potential-field controller has; ``turnaround`` when the avoidance behaviours may take the half turn:
    ``dead_ahead`` (PQA's case 2, or when no forward action is safe) or ``any``; ``goal_max_turn_deg`` the
    largest turn goal approach may choose (90: the half turn is an avoidance manoeuvre, and goal approach
    that may turn around undoes every avoidance turn at once).
    """

    shield: bool = True
    turnaround: str = "dead_ahead"
    goal_max_turn_deg: float = 90.0

    def __post_init__(self) -> None:
        _bools(self, "shield")
        _choice(self, "turnaround", TURNAROUND_RULES)
        _num(self, "goal_max_turn_deg", lo=0, hi=180)


@dataclass(frozen=True)
class StateConfig:
    """**States** (see :mod:`swarmpqa.learning.discretize` for the counts).

    ``range_edges`` bin edges of each sonar reading (rim distance); the robot's direction (the paper's
    internal state) in ``direction_frame`` ``goal`` (the goal bearing relative to the heading: the direction
    that matters for a task whose goal moves every period) or ``world`` (the world heading), in
    ``direction_sectors`` sectors (1 drops it); ``speed_edges`` of the speed (fraction of a step; empty drops
    it); ``dynamic_neighbors`` how many nearest robots the dynamic state encodes, each by ``dynamic_sectors``
    bearing sectors x distance bins (``dynamic_edges``, centre to centre) x closing/receding;
    ``goal_sectors`` x ``goal_edges`` for goal approach. The coordinator's state is static danger
    (``static_danger_edges`` on the nearest static reading within ``danger_cone_deg`` of the heading: an
    obstacle beside the robot does not block its way) x robot danger (``dynamic_edges`` on the nearest
    robot) x ``coordinator_goal_sectors``.
    """

    range_edges: tuple[float, ...] = (10.0, 30.0)
    direction_frame: str = "goal"
    direction_sectors: int = 4
    speed_edges: tuple[float, ...] = ()
    dynamic_neighbors: int = 1
    dynamic_sectors: int = 8
    dynamic_edges: tuple[float, ...] = (20.0, 40.0)
    goal_sectors: int = 8
    goal_edges: tuple[float, ...] = (25.0, 100.0)
    static_danger_edges: tuple[float, ...] = (10.0, 30.0)
    danger_cone_deg: float = 60.0
    coordinator_goal_sectors: int = 4

    def __post_init__(self) -> None:
        for name in ("range_edges", "speed_edges", "dynamic_edges", "goal_edges", "static_danger_edges"):
            _edges(self, name)
        _choice(self, "direction_frame", DIRECTION_FRAMES)
        _int(self, "direction_sectors", 1, 36)
        _int(self, "dynamic_neighbors", 0, 3)
        _int(self, "dynamic_sectors", 1, 36)
        _int(self, "goal_sectors", 1, 36)
        _num(self, "danger_cone_deg", lo=0, hi=180)
        _int(self, "coordinator_goal_sectors", 1, 36)


@dataclass(frozen=True)
class CoordinationConfig:
    """**Layering**: the enabled behaviours and the coordinator that picks the driving one.

    ``behaviours`` the enabled subset of ``static, dynamic, goal``; ``coordinator`` ``learned`` or ``fixed``
    (subsumption: static when a static danger level reaches ``fixed_static_level``, else dynamic when the
    robot danger reaches ``fixed_dynamic_level``, else goal); ``coordinator_k`` the learned coordinator's
    ``k``; ``coordinator_prior`` the logit bonus of the fixed-priority choice (0 = learn from scratch);
    ``coordinator_reward`` weights of the reward terms the coordinator learns from (the task reward by
    default); ``coordinator_mask`` lets only applicable behaviours compete (static / dynamic avoidance where
    a static / robot danger is sensed, goal approach where it has a safe action); ``override_level`` the
    danger level from which the avoidance behaviour of that danger must drive (0: never; 2, the default: an
    obstacle within the first static edge ahead, or a robot within the first dynamic edge);
    ``coordination_trains_behaviours`` whether the behaviours keep learning after two-phase pre-training
    (:func:`swarmpqa.learning.training.pretrain_behaviours`), or stay frozen while the coordinator learns.
    The danger levels are checked against the state's danger edges by the whole config.
    """

    behaviours: tuple[str, ...] = BEHAVIOURS
    coordinator: str = "learned"
    coordinator_k: float = 1000.0
    coordinator_prior: float = 2.0
    coordinator_reward: tuple[tuple[str, float], ...] = (("task", 1.0),)
    coordinator_mask: bool = True
    override_level: int = 2
    fixed_static_level: int = 1
    fixed_dynamic_level: int = 1
    coordination_trains_behaviours: bool = True

    def __post_init__(self) -> None:
        b = check.sequence(self.behaviours, field_name("behaviours"), lambda x, n: check.choice(x, n, BEHAVIOURS),
                           min_len=1, max_len=len(BEHAVIOURS), what="behaviour names")
        if len(set(b)) != len(b):
            fail("behaviours", f"must be a non-empty subset of {BEHAVIOURS} without repeats", b)
        _set(self, "behaviours", tuple(x for x in BEHAVIOURS if x in b))
        _choice(self, "coordinator", COORDINATORS)
        _num(self, "coordinator_k", lo=1, lo_open=True)
        _num(self, "coordinator_prior", lo=0)
        _set(self, "coordinator_reward", _reward_weights(self.coordinator_reward))
        _bools(self, "coordinator_mask", "coordination_trains_behaviours")
        _int(self, "override_level", 0, MAX_EDGES)
        _int(self, "fixed_static_level", 1, MAX_EDGES)
        _int(self, "fixed_dynamic_level", 1, MAX_EDGES)


def _reward_weights(cr: Any) -> tuple[tuple[str, float], ...]:
    """``coordinator_reward`` as sorted ``(term, weight)`` pairs, from a mapping or pairs."""
    if isinstance(cr, Mapping):
        items = tuple(cr.items())
    elif isinstance(cr, (tuple, list)) and all(isinstance(p, (tuple, list)) and len(p) == 2 for p in cr):
        items = tuple(tuple(p) for p in cr)
    else:
        fail("coordinator_reward", "must map reward terms to weights", cr)
    if not items or len(items) > len(REWARD_TERMS):
        fail("coordinator_reward", f"must map terms of {REWARD_TERMS} to finite weights", cr)
    name = field_name("coordinator_reward")
    out = tuple(sorted((check.choice(t, name, REWARD_TERMS), check.number(w, f"{name}[{t!r}]")) for t, w in items))
    if len({t for t, _ in out}) != len(out):
        fail("coordinator_reward", f"must map terms of {REWARD_TERMS} to finite weights", cr)
    return out


# the sections in the order of the whole config's fields, by the name the whole config gives each
SECTIONS: dict[str, type] = {
    "learning": LearningConfig, "selection": SelectionConfig, "pqa": PQAConfig, "safety": SafetyConfig,
    "state": StateConfig, "coordination": CoordinationConfig,
}
# flat field name -> the section that holds it (every name is unique across the sections)
SECTION_OF: dict[str, str] = {f.name: sec for sec, cls in SECTIONS.items() for f in fields(cls)}
if len(SECTION_OF) != sum(len(fields(c)) for c in SECTIONS.values()):
    raise RuntimeError("a field name repeats across the LayeredQConfig sections")
FLAT_FIELDS: tuple[str, ...] = tuple(SECTION_OF)
