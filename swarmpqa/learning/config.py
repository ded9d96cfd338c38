"""The frozen, validated configuration of the layered Q-learner (:class:`LayeredQConfig`).

Every knob of :mod:`swarmpqa.learning` lives in one of its six sections
(:mod:`swarmpqa.learning.config_sections`: learning, selection, pqa, safety, state, coordination), each of
which rejects a bad value with a ``ValueError`` that names the field (``"LayeredQConfig.gamma must be in
[0, 1), got 1.5"``). Distances are world units (the env's pixels), angles degrees.
:meth:`LayeredQConfig.to_dict` / :meth:`from_dict` give a JSON round trip by section (used by
``save``/``load``; the flat record of older checkpoints reads too), the learner as published is
:data:`PAPER_RULES` over the defaults, and :func:`strategy_preset` maps the strategy names the experiments
use onto the per-behaviour strategies.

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

from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from swarmpqa import validation as check
from swarmpqa.learning import config_sections as sections
from swarmpqa.learning.config_sections import FLAT_FIELDS as FLAT_FIELDS  # re-exported: the --learner keys
from swarmpqa.learning.config_sections import SECTION_OF, SECTIONS

PRESETS = ("random", "boltzmann", "pqa", "epsilon_greedy", "greedy", "pqa_all")
# the strategy vocabulary of the factories and the experiments (see the module docstring)
STRATEGY_NAMES = ("pqa", "ra", "boltzmann", "epsilon_greedy", "greedy", "pqa_all", "pqa_fixed", "ra_fixed")
STRATEGY_ALIASES = {"random": "ra", "random_fixed": "ra_fixed"}
_FIXED_SUFFIX = "_fixed"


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


@dataclass(frozen=True, init=False)
class LayeredQConfig:
    """All knobs of the layered Q-learner (defaults: the competent learner measured in the crowd study),
    in six frozen sections (:mod:`swarmpqa.learning.config_sections`):

    ``learning`` (:class:`LearningConfig`: ``gamma``, ``k``, ``learning_rate``, ``shared_table``,
    ``off_policy``), ``selection`` (:class:`SelectionConfig`: the four strategies, ``epsilon``,
    ``min_prob``, ``evaluation``, ``greedy_scope``, ``greedy_fallback``), ``pqa`` (:class:`PQAConfig`: the
    rank rule and the priors), ``safety`` (:class:`SafetyConfig`: ``shield``, ``turnaround``,
    ``goal_max_turn_deg``), ``state`` (:class:`StateConfig`: the bin edges and sectors of every state) and
    ``coordination`` (:class:`CoordinationConfig`: the behaviours, the coordinator, the override and the
    danger levels). Each section's docstring says what its fields mean.

    Built from sections, from flat field names, or both (a flat name sets that field of its section, over
    the section given or the default one)::

        LayeredQConfig(safety=sections.SafetyConfig(shield=False))
        LayeredQConfig(shield=False, k=20)            # the same sections, by flat names
        LayeredQConfig(state={"range_edges": (8.0, 20.0)})

    Every field reads flat too (``config.shield`` is ``config.safety.shield``), so a component reads the
    field it needs by the name a user types. A bad value raises a ``ValueError`` naming the field
    (``"LayeredQConfig.gamma must be in [0, 1), got 1.5"``); an unknown name lists the known ones.
    """

    learning: sections.LearningConfig
    selection: sections.SelectionConfig
    pqa: sections.PQAConfig
    safety: sections.SafetyConfig
    state: sections.StateConfig
    coordination: sections.CoordinationConfig

    def __init__(self, learning: sections.LearningConfig | Mapping[str, Any] | None = None,
                 selection: sections.SelectionConfig | Mapping[str, Any] | None = None,
                 pqa: sections.PQAConfig | Mapping[str, Any] | None = None,
                 safety: sections.SafetyConfig | Mapping[str, Any] | None = None,
                 state: sections.StateConfig | Mapping[str, Any] | None = None,
                 coordination: sections.CoordinationConfig | Mapping[str, Any] | None = None, **flat: Any) -> None:
        given = {"learning": learning, "selection": selection, "pqa": pqa, "safety": safety, "state": state,
                 "coordination": coordination}
        unknown = sorted(set(flat) - set(SECTION_OF))
        if unknown:
            raise ValueError(f"unknown LayeredQConfig keys {unknown}; known: {sorted([*SECTIONS, *SECTION_OF])}")
        changes: dict[str, dict[str, Any]] = {sec: {} for sec in SECTIONS}
        for key, value in flat.items():
            changes[SECTION_OF[key]][key] = value
        for sec, cls in SECTIONS.items():
            object.__setattr__(self, sec, _section(sec, cls, given[sec], changes[sec]))
        self._check_levels()

    def _check_levels(self) -> None:
        """The danger levels the coordination names must exist among the state's danger edges."""
        n_static = len(self.state.static_danger_edges) + 1
        n_dynamic = len(self.state.dynamic_edges) + 1
        c = self.coordination
        for name, hi in (("fixed_static_level", max(n_static - 1, 1)), ("fixed_dynamic_level", max(n_dynamic - 1, 1)),
                         ("override_level", max(n_static, n_dynamic) - 1)):
            check.integer(getattr(c, name), _name(name), lo=0 if name == "override_level" else 1, hi=hi)

    # ------------------------------------------------------------------ helpers
    def strategy_of(self, behaviour: str) -> str:
        """The strategy name of ``behaviour`` (``static``, ``dynamic``, ``goal`` or ``coordinator``)."""
        return getattr(self.selection, f"{behaviour}_strategy")

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """A JSON-ready dict by section (``{"learning": {"gamma": 0.9, ...}, ...}``) that :meth:`from_dict`
        turns back into an equal config."""
        out = {sec: {f.name: _jsonable(getattr(part, f.name)) for f in fields(part)}
               for sec, part in ((sec, getattr(self, sec)) for sec in SECTIONS)}
        out["coordination"]["coordinator_reward"] = dict(self.coordination.coordinator_reward)
        return out

    def flat_dict(self) -> dict[str, Any]:
        """Every field by its flat name (the format checkpoints had before the sections; :meth:`from_dict`
        reads it too)."""
        return {k: v for part in self.to_dict().values() for k, v in part.items()}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LayeredQConfig:
        """Build from a dict by section (as :meth:`to_dict` writes it), by flat field name (as checkpoints
        held it before the sections), or a mix; unknown keys raise ``ValueError``."""
        if not isinstance(data, Mapping):
            raise ValueError(f"LayeredQConfig must come from a mapping, got {type(data).__name__}")
        sections: dict[str, Any] = {}
        flat: dict[str, Any] = {}
        for key, value in data.items():
            if key in SECTIONS:
                if not isinstance(value, Mapping):
                    raise ValueError(f"LayeredQConfig.{key} must be a mapping of its fields, got {value!r:.80}")
                sections[key] = {k: _tuples(v) for k, v in value.items()}
            else:
                flat[key] = _tuples(value)
        return cls(**sections, **flat)

    @classmethod
    def paper(cls) -> LayeredQConfig:
        """The learner as published (:data:`PAPER_RULES` over the defaults)."""
        return preset_config("paper")

    def replace(self, **changes: Any) -> LayeredQConfig:
        """A validated copy with ``changes``: flat field names, or sections (a section given as a mapping
        changes those fields of this config's section); unknown names raise ``ValueError``."""
        parts: dict[str, Any] = {sec: getattr(self, sec) for sec in SECTIONS}
        for sec in SECTIONS:
            if sec in changes:
                new = changes.pop(sec)
                parts[sec] = ({**_fields_of(parts[sec]), **new} if isinstance(new, Mapping) else new)
        return LayeredQConfig(**parts, **changes)

    @staticmethod
    def sections() -> dict[str, tuple[str, ...]]:
        """The field names of every section, in order (for ``--help`` and the README's table)."""
        return {sec: tuple(f.name for f in fields(cls)) for sec, cls in SECTIONS.items()}


def _name(name: str) -> str:
    return f"LayeredQConfig.{name}"


def _fields_of(part: Any) -> dict[str, Any]:
    return {f.name: getattr(part, f.name) for f in fields(part)}


def _section(sec: str, cls: type, given: Any, changes: dict[str, Any]) -> Any:
    """The section ``sec``: ``given`` (an instance, a mapping of its fields or ``None``) with ``changes``."""
    if given is None:
        base: dict[str, Any] = {}
    elif isinstance(given, cls):
        if not changes:
            return given
        base = _fields_of(given)
    elif isinstance(given, Mapping):
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(given) - names)
        if unknown:
            raise ValueError(f"unknown LayeredQConfig.{sec} keys {unknown}; known: {sorted(names)}")
        base = dict(given)
    else:
        raise ValueError(f"LayeredQConfig.{sec} must be a {cls.__name__} or a mapping of its fields, "
                         f"got {type(given).__name__}")
    return cls(**{**base, **changes})


def _tuples(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


def _jsonable(value: Any) -> Any:
    return [_jsonable(v) for v in value] if isinstance(value, (tuple, list)) else value


def _flat_property(sec: str, name: str) -> property:
    def get(self: LayeredQConfig) -> Any:
        return getattr(getattr(self, sec), name)

    get.__name__ = name
    return property(get, doc=f"``{sec}.{name}`` (see :class:`{SECTIONS[sec].__name__}`)")


for _field, _sec in SECTION_OF.items():
    setattr(LayeredQConfig, _field, _flat_property(_sec, _field))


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
