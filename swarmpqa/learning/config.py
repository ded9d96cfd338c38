"""The frozen, validated configuration of the layered Q-learner (:class:`LayeredQConfig`).

Every knob of :mod:`swarmpqa.learning` lives here; ``__post_init__`` rejects a bad value with a
``ValueError`` that names the field (``"LayeredQConfig.gamma must be in [0, 1), got 1.5"``). Distances are
world units (the env's pixels), angles degrees. :meth:`LayeredQConfig.to_dict` / :meth:`from_dict` give a
JSON round trip (used by ``save``/``load``), and :func:`strategy_preset` maps the strategy names the
experiments use onto the per-behaviour strategies.

Strategy presets (``strategy=`` of the factories; the name picks the *static-avoidance* strategy, the
behaviour in which the paper compares PQA with RA):

================== ============== ============== ==============
preset             static         dynamic        goal
================== ============== ============== ==============
``random`` (RA)    random         boltzmann      boltzmann
``boltzmann``      boltzmann      boltzmann      boltzmann
``pqa``            pqa            boltzmann      boltzmann
``epsilon_greedy`` epsilon_greedy boltzmann      boltzmann
``greedy``         greedy         greedy         greedy
``pqa_all``        pqa            pqa            pqa
================== ============== ============== ==============

The strategy vocabulary (:data:`STRATEGY_NAMES`, one list for ``make_policy("layered", strategy=...)`` and
the experiments' ``--strategies``): the presets above, ``ra`` for ``random`` (the paper's name; both are
accepted, :func:`canonical_strategy` gives the study's spelling), and ``pqa_fixed`` / ``ra_fixed``, the
same presets with the fixed-priority coordinator (an explicit ``coordinator=`` still wins).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from swarmpqa import validation as check
from swarmpqa.learning.priors import RANK_RULES

BEHAVIOURS = ("static", "dynamic", "goal")
STRATEGIES = ("random", "boltzmann", "pqa", "epsilon_greedy", "greedy")
PRESETS = ("random", "boltzmann", "pqa", "epsilon_greedy", "greedy", "pqa_all")
# the strategy vocabulary of the factories and the experiments (see the module docstring)
STRATEGY_NAMES = ("pqa", "ra", "boltzmann", "epsilon_greedy", "greedy", "pqa_all", "pqa_fixed", "ra_fixed")
STRATEGY_ALIASES = {"random": "ra", "random_fixed": "ra_fixed"}
_FIXED_SUFFIX = "_fixed"
COORDINATORS = ("learned", "fixed")
EVALUATIONS = ("greedy", "stochastic")
GREEDY_SCOPES = ("experienced", "all")
GREEDY_FALLBACKS = ("prior", "uniform")
DIRECTION_FRAMES = ("goal", "world")
TURNAROUND_RULES = ("dead_ahead", "any")
REWARD_TERMS = ("static", "dynamic", "goal", "task")


def canonical_strategy(name: str) -> str:
    """The study's spelling of a strategy name (``"random"`` -> ``"ra"``); unknown names raise."""
    canon = STRATEGY_ALIASES.get(name, name) if isinstance(name, str) else name
    if canon not in STRATEGY_NAMES:
        known = sorted({*STRATEGY_NAMES, *STRATEGY_ALIASES})
        raise ValueError(f"strategy must be one of {known}, got {name!r}")
    return canon


def strategy_preset(name: str) -> dict[str, str]:
    """Config fields of a strategy name: per-behaviour strategies (see the module docstring's table), plus
    ``coordinator`` for the ``*_fixed`` names."""
    canon = canonical_strategy(name)
    if canon.endswith(_FIXED_SUFFIX):
        return {**strategy_preset(canon.removesuffix(_FIXED_SUFFIX)), "coordinator": "fixed"}
    name = "random" if canon == "ra" else canon
    if name == "pqa_all":
        return {"static_strategy": "pqa", "dynamic_strategy": "pqa", "goal_strategy": "pqa"}
    if name == "greedy":
        return {"static_strategy": "greedy", "dynamic_strategy": "greedy", "goal_strategy": "greedy"}
    return {"static_strategy": name, "dynamic_strategy": "boltzmann", "goal_strategy": "boltzmann"}


MAX_EDGES = 8  # bin edges per tuple: tables grow with (edges + 1) ** rays, so longer tuples cannot fit memory


def _name(name: str) -> str:
    return f"LayeredQConfig.{name}"


def _fail(name: str, msg: str, value: Any) -> None:
    raise ValueError(f"LayeredQConfig.{name} {msg}, got {value!r}")


def _set(cfg: Any, name: str, value: Any) -> None:
    object.__setattr__(cfg, name, value)


def _num(cfg: Any, name: str, **bounds: Any) -> None:
    _set(cfg, name, check.number(getattr(cfg, name), _name(name), **bounds))


def _edges(cfg: Any, name: str) -> None:
    edges = check.sequence(getattr(cfg, name), _name(name), lambda x, n: check.number(x, n, lo=0, lo_open=True),
                       max_len=MAX_EDGES, what="positive bin edges")
    if any(b <= a for a, b in zip(edges, edges[1:])):
        _fail(name, "must be strictly increasing positive bin edges", edges)
    _set(cfg, name, edges)


def _int(cfg: Any, name: str, lo: int, hi: int) -> None:
    _set(cfg, name, check.integer(getattr(cfg, name), _name(name), lo=lo, hi=hi))


def _choice(cfg: Any, name: str, options: tuple[str, ...]) -> None:
    _set(cfg, name, check.choice(getattr(cfg, name), _name(name), options))


@dataclass(frozen=True)
class LayeredQConfig:
    """All knobs of the layered Q-learner (defaults: the competent learner measured in the crowd study).

    **Learning** (paper eq. 4-6): ``gamma`` discount; ``k`` the base of the behaviours' selection
    probabilities ``p ~ k**Q`` (k > 1: larger is greedier); ``learning_rate`` ``None`` for the paper's
    schedule ``a_n = 1 / (1 + n(s, a))`` (n counts the visit being made, so the first update uses 1/2),
    or a constant in (0, 1]; ``shared_table`` one set of tables for the whole swarm (every robot's
    experience trains every robot; the robots are identical) instead of one per robot; ``off_policy``
    every behaviour learns from every transition with its own reward (else only the active one).

    **Selection**: ``static_strategy`` / ``dynamic_strategy`` / ``goal_strategy`` each one of
    ``random, boltzmann, pqa, epsilon_greedy, greedy``; ``coordinator_strategy`` the same for the
    learned coordinator, whose PQA-style prior is the fixed-priority choice (``pqa``, the default);
    ``epsilon`` for epsilon-greedy; ``min_prob`` a floor that keeps every probability non-zero.
    ``evaluation`` is what ``train(False)`` does: ``greedy`` (the protocol's evaluation) or
    ``stochastic`` (the training strategies' own draws, frozen). A greedy choice is the best Q-value
    among the *experienced* actions of the state (``greedy_scope="experienced"``: an action never tried
    there has no estimate, and with rewards <= 0 its initial 0 would otherwise outrank every tried action)
    or among all (``"all"``); a state with no experienced action is a tie between all its allowed
    actions, broken by ``greedy_fallback``: a uniform draw from the evaluation generator (``uniform``,
    the usual argmax tie-break) or the behaviour's prior (``prior``: the PQA ranking, the goal bearing;
    deterministic, but a deterministic prior can lock a greedy robot into a loop).

    **PQA** (section II.B): ``rank_rule`` ``paper`` (cases 3 and 4 each give one fixed list: left turns
    first, or right turns first, -180 last) or ``bisector`` (rank by the angular distance between each
    action and the bisector of straight ahead and the repulsion: the same lists away from the case edges,
    -180 moving up near them); ``rank_decay`` in (0, 1): the action ranked r (0 = best) gets the weight
    ``rank_decay**r`` on top of ``k**Q``, faded by ``prior_fade`` = c: in a state visited n times the rank
    weight is ``rank_decay**(r * c / (c + n))`` -- a prior is a guess for states without experience, and a
    prior that never fades makes PQA repeat the same turns in a pocket for thousands of steps (single robot,
    20 % obstacles: 94 of 120 training periods at the step limit without fading, 3 with c = 1); 0 never
    fades (the prior keeps its full weight); ``turnaround_deg`` the half-width of the turn-around window
    around 180 degrees (15 gives the paper's 165-195); ``predict_steps`` how far ahead the dynamic prior
    predicts the neighbours.

    **Action rules** (which actions a behaviour may choose; every rule falls back to all actions when it
    leaves none): ``shield`` drops the actions whose one-step move would bring the robot within
    ``d_min`` of a sensed point (a sonar hit, or a neighbour at its predicted place): a one-step safety
    filter on the observation, as a potential-field controller has; ``turnaround`` when the avoidance
    behaviours may take the half turn: ``dead_ahead`` (PQA's case 2, or when no forward action is safe)
    or ``any``; ``goal_max_turn_deg`` the largest turn goal approach may choose (90: the half turn is
    an avoidance manoeuvre, and goal approach that may turn around undoes every avoidance turn at once).

    **States** (see :mod:`swarmpqa.learning.discretize` for the counts): ``range_edges`` bin edges of
    each sonar reading (rim distance); the robot's direction (the paper's internal state) in
    ``direction_frame`` ``goal`` (the goal bearing relative to the heading: the direction that matters
    for a task whose goal moves every period) or ``world`` (the world heading), in
    ``direction_sectors`` sectors (1 drops it); ``speed_edges`` of the speed (fraction of a step; empty
    drops it); ``dynamic_neighbors`` how many nearest robots the dynamic state encodes, each by
    ``dynamic_sectors`` bearing sectors x distance bins (``dynamic_edges``, centre to centre) x
    closing/receding; ``goal_sectors`` x ``goal_edges`` for goal approach. The coordinator's state is
    static danger (``static_danger_edges`` on the nearest static reading within ``danger_cone_deg`` of
    the heading: an obstacle beside the robot does not block its way) x robot danger (``dynamic_edges``
    on the nearest robot) x ``coordinator_goal_sectors``.

    **Layering**: ``behaviours`` the enabled subset of ``static, dynamic, goal``; ``coordinator``
    ``learned`` or ``fixed`` (subsumption: static when a static danger level reaches
    ``fixed_static_level``, else dynamic when the robot danger reaches ``fixed_dynamic_level``, else goal);
    ``coordinator_k`` the learned coordinator's ``k``; ``coordinator_prior`` the logit bonus of the
    fixed-priority choice (0 = learn from scratch); ``coordinator_reward`` weights of the reward terms
    the coordinator learns from (the task reward by default); ``coordinator_mask`` lets only applicable
    behaviours compete (static / dynamic avoidance where a static / robot danger is sensed, goal
    approach where it has a safe action); ``override_level`` the danger level from which the avoidance
    behaviour of that danger must drive (0: never; 2, the default: an obstacle within the first static
    edge ahead, or a robot within the first dynamic edge); ``coordination_trains_behaviours`` whether the
    behaviours keep learning after two-phase pre-training
    (:func:`swarmpqa.learning.training.pretrain_behaviours`), or stay frozen while the coordinator learns.
    """

    gamma: float = 0.9
    k: float = 10.0
    learning_rate: float | None = None
    shared_table: bool = True
    off_policy: bool = True
    static_strategy: str = "pqa"
    dynamic_strategy: str = "boltzmann"
    goal_strategy: str = "boltzmann"
    coordinator_strategy: str = "pqa"
    epsilon: float = 0.1
    min_prob: float = 1e-6
    evaluation: str = "greedy"
    greedy_scope: str = "experienced"
    greedy_fallback: str = "uniform"
    rank_rule: str = "paper"
    rank_decay: float = 0.3
    prior_fade: float = 1.0
    turnaround_deg: float = 15.0
    predict_steps: float = 2.0
    shield: bool = True
    turnaround: str = "dead_ahead"
    goal_max_turn_deg: float = 90.0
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
        _num(self, "gamma", lo=0, hi=1, hi_open=True)
        for name in ("k", "coordinator_k"):
            _num(self, name, lo=1, lo_open=True)
        if self.learning_rate is not None:
            _num(self, "learning_rate", lo=0, hi=1, lo_open=True)
        for name in ("static_strategy", "dynamic_strategy", "goal_strategy", "coordinator_strategy"):
            _choice(self, name, STRATEGIES)
        _num(self, "epsilon", lo=0, hi=1)
        _num(self, "min_prob", lo=0, hi=0.01, lo_open=True, hi_open=True)
        _choice(self, "evaluation", EVALUATIONS)
        _choice(self, "greedy_scope", GREEDY_SCOPES)
        _choice(self, "greedy_fallback", GREEDY_FALLBACKS)
        _choice(self, "rank_rule", RANK_RULES)
        _num(self, "rank_decay", lo=0, hi=1, lo_open=True, hi_open=True)
        _num(self, "prior_fade", lo=0)
        _num(self, "turnaround_deg", lo=0, hi=90, hi_open=True)
        _num(self, "predict_steps", lo=0)
        _choice(self, "turnaround", TURNAROUND_RULES)
        _num(self, "goal_max_turn_deg", lo=0, hi=180)
        for name in ("range_edges", "speed_edges", "dynamic_edges", "goal_edges", "static_danger_edges"):
            _edges(self, name)
        _choice(self, "direction_frame", DIRECTION_FRAMES)
        _int(self, "direction_sectors", 1, 36)
        _int(self, "dynamic_neighbors", 0, 3)
        _int(self, "dynamic_sectors", 1, 36)
        _int(self, "goal_sectors", 1, 36)
        _num(self, "danger_cone_deg", lo=0, hi=180)
        _int(self, "coordinator_goal_sectors", 1, 36)
        n_static_levels = len(self.static_danger_edges) + 1
        n_dyn_levels = len(self.dynamic_edges) + 1
        _int(self, "fixed_static_level", 1, n_static_levels - 1 if n_static_levels > 1 else 1)
        _int(self, "fixed_dynamic_level", 1, n_dyn_levels - 1 if n_dyn_levels > 1 else 1)
        _int(self, "override_level", 0, max(n_static_levels, n_dyn_levels) - 1)
        b = check.sequence(self.behaviours, _name("behaviours"), lambda x, n: check.choice(x, n, BEHAVIOURS), min_len=1,
                       max_len=len(BEHAVIOURS), what="behaviour names")
        if len(set(b)) != len(b):
            _fail("behaviours", f"must be a non-empty subset of {BEHAVIOURS} without repeats", b)
        _set(self, "behaviours", tuple(x for x in BEHAVIOURS if x in b))
        _choice(self, "coordinator", COORDINATORS)
        _num(self, "coordinator_prior", lo=0)
        cr = self.coordinator_reward
        if isinstance(cr, Mapping):
            items = tuple(cr.items())
        elif isinstance(cr, (tuple, list)) and all(isinstance(p, (tuple, list)) and len(p) == 2 for p in cr):
            items = tuple(tuple(p) for p in cr)
        else:
            _fail("coordinator_reward", "must map reward terms to weights", cr)
        if not items or len(items) > len(REWARD_TERMS):
            _fail("coordinator_reward", f"must map terms of {REWARD_TERMS} to finite weights", cr)
        items = tuple(sorted((check.choice(t, _name("coordinator_reward"), REWARD_TERMS),
                              check.number(w, _name(f"coordinator_reward[{t!r}]"))) for t, w in items))
        if len({t for t, _ in items}) != len(items):
            _fail("coordinator_reward", f"must map terms of {REWARD_TERMS} to finite weights", cr)
        _set(self, "coordinator_reward", items)
        for name in ("shared_table", "off_policy", "shield", "coordination_trains_behaviours",
                     "coordinator_mask"):
            _set(self, name, check.boolean(getattr(self, name), _name(name)))

    # ------------------------------------------------------------------ helpers
    def strategy_of(self, behaviour: str) -> str:
        """The strategy name of ``behaviour`` (``static``, ``dynamic``, ``goal`` or ``coordinator``)."""
        return getattr(self, f"{behaviour}_strategy")

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict that :meth:`from_dict` turns back into an equal config."""
        d = dataclasses.asdict(self)
        d["coordinator_reward"] = dict(self.coordinator_reward)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LayeredQConfig:
        """Build from a dict (as :meth:`to_dict` writes it); unknown keys raise ``ValueError``."""
        if not isinstance(data, Mapping):
            raise ValueError(f"LayeredQConfig must come from a mapping, got {type(data).__name__}")
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ValueError(f"unknown LayeredQConfig keys {unknown}; known: {sorted(names)}")
        kw = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        return cls(**kw)

    @classmethod
    def paper(cls) -> LayeredQConfig:
        """The learner as published (:data:`PAPER_RULES` over the defaults)."""
        return preset_config("paper")

    def replace(self, **changes: Any) -> LayeredQConfig:
        """A validated copy with ``changes`` (unknown names raise ``ValueError``)."""
        return self.from_dict({**self.to_dict(), **changes})


# The learner as published: every field whose engineered default (the competent learner the crowd study
# measures) is a rule the paper does not have, with the paper's value and where the paper says so. The
# shared table stays: the paper's learner is a single robot's, so one table per robot or one for identical
# robots are both readings of it for a swarm (and per-robot tables do not fit the memory of a large study).
PAPER_RULES: dict[str, tuple[Any, str]] = {
    "direction_frame": ("world", "II.A: the state is the sonar readings (S_ext) with the robot's own speed and "
                                 "heading (S_int), not the goal's bearing"),
    "speed_edges": ((0.5,), "II.A: the speed is part of the internal state S_int"),
    "shield": (False, "II.B, eq. 4: every state-action pair keeps a non-zero probability; no safety filter"),
    "turnaround": ("any", "II.B: the six actions, the -180 degree turn among them, in every state"),
    "goal_max_turn_deg": (180.0, "II.B: the same six actions for every behaviour"),
    "prior_fade": (0.0, "II.B: PQA weights eq. 4 by the rank, whatever the visits"),
    "override_level": (0, "Fig. 2: coordination is learned; no rule hands control to avoidance"),
    "danger_cone_deg": (180.0, "eq. 1: danger is read from the front half (the five front readings)"),
    "coordinator_prior": (0.0, "Fig. 2: the coordinator learns from its reward, without a fixed-rule prior"),
    "coordinator_mask": (False, "Fig. 2: the coordinator chooses among all behaviours"),
    "greedy_scope": ("all", "eq. 5-6: Q starts at 0; the best action is the argmax over all six"),
}
PRESETS_OF_LEARNER = ("engineered", "paper")  # what make_config's ``preset`` may name


def preset_config(name: str) -> LayeredQConfig:
    """The learner of a preset: ``engineered`` (the defaults) or ``paper`` (:data:`PAPER_RULES` applied)."""
    if name == "engineered":
        return LayeredQConfig()
    if name == "paper":
        return LayeredQConfig().replace(**{k: v for k, (v, _) in PAPER_RULES.items()})
    raise ValueError(f"preset must be one of {PRESETS_OF_LEARNER}, got {name!r}")


def make_config(config: LayeredQConfig | None = None, strategy: str | None = None,
                coordinator: str | None = None, preset: str | None = None, **options: Any) -> LayeredQConfig:
    """A config from a base (``config``, or the ``preset``'s: ``engineered`` or ``paper``), a strategy name,
    a coordinator name and field overrides (in that order: a ``coordinator`` given here overrides a
    ``*_fixed`` strategy's)."""
    if config is not None and preset is not None:
        raise ValueError("give a config or a preset, not both")
    base = config if config is not None else (preset_config(preset) if preset is not None else LayeredQConfig())
    if not isinstance(base, LayeredQConfig):
        raise ValueError(f"config must be a LayeredQConfig, got {type(base).__name__}")
    changes: dict[str, Any] = {}
    if strategy is not None:
        changes.update(strategy_preset(strategy))
    if coordinator is not None:
        changes["coordinator"] = coordinator
    changes.update(options)
    return base.replace(**changes) if changes else base
