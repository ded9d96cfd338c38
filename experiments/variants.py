"""A variant of the layered learner in a study: its training schedule and its config overrides.

Both studies run the layered learner in one of two **schedules** (``swarmpqa.learning.training.SCHEDULES``):

* ``online`` -- every behaviour and the coordinator learn together on the full task from period one;
* ``two_phase`` -- the paper's structure: *phase one* trains goal approach, static avoidance and dynamic
  avoidance each in its own sub-task world (:func:`phase_one`, the study says which worlds), *phase two*
  is the study's ordinary training, in which the coordinator learns and the behaviours are fine-tuned or
  stay frozen (``phase_two``, one of ``swarmpqa.learning.training.PHASE_TWO``).

**Overrides** (``--learner KEY=VALUE``) set any field of
:class:`~swarmpqa.learning.config.LayeredQConfig` for one arm of a study, so an ablation is a study
run, not a separate code path; ``preset=paper`` starts from the learner as published
(``LayeredQConfig.paper()``) instead of the engineered defaults. Values read as ``true``/``false``,
integers, floats, ``a|b|c`` tuples of numbers, or strings. A variant is stored in its canonical text
(``"shield=False,turnaround=any"``, sorted by key) and named in tables after the method:
``layered:pqa+two_phase``, ``layered:pqa+two_phase(frozen)``, ``layered:pqa[shield=False]``,
``layered:pqa[paper]``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping
from typing import Any

from swarmpqa.learning.config import FLAT_FIELDS, PRESETS_OF_LEARNER, LayeredQConfig, make_config
from swarmpqa.learning.training import PHASE_TWO, SCHEDULES, pretrain_behaviours

ONLINE, TWO_PHASE = SCHEDULES
FINE_TUNE, FROZEN = PHASE_TWO
_FIELDS = frozenset(FLAT_FIELDS)
PRESET = "preset"  # the override key that picks a whole learner (``preset=paper``: the learner as published)


def fields_by_section() -> str:
    """The override keys grouped by the config's sections, for ``--help``:
    ``"learning: gamma, k, ...; selection: ..."`` (the strategy fields are ``--strategies``')."""
    return "; ".join(f"{sec}: {', '.join(n for n in names if not n.endswith('_strategy'))}"
                     for sec, names in LayeredQConfig.sections().items())


def literal(text: str) -> Any:
    """The value a ``KEY=VALUE`` item means: ``true``/``false``, ``a|b`` a tuple, an int, a float, else the text."""
    low = text.strip().lower()
    if low in ("true", "false"):
        return low == "true"
    if "|" in text:
        return tuple(literal(t) for t in text.split("|") if t.strip())
    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    return text.strip()


def parse_overrides(items: Iterable[str] | str) -> dict[str, Any]:
    """``["shield=false", "k=20"]`` (or ``"shield=false,k=20"``) as checked config overrides.

    Raises ``ValueError`` naming the item that is not ``KEY=VALUE``, names no config field, or gives a
    value the config rejects (strategy fields belong to ``--strategies``)."""
    if isinstance(items, str):
        items = items.split(",")
    out: dict[str, Any] = {}
    for item in items:
        if not str(item).strip():
            raise ValueError(f"learner overrides {','.join(map(str, items))!r} hold an empty item")
        key, sep, text = str(item).partition("=")
        key = key.strip()
        if key in out:
            raise ValueError(f"learner override {key!r} is given twice in one arm")
        if not sep or not key or not text.strip():
            raise ValueError(f"learner override {item!r} must read KEY=VALUE")
        if key == PRESET:
            if text.strip() not in PRESETS_OF_LEARNER:
                raise ValueError(f"learner override {item!r}: the preset must be one of {PRESETS_OF_LEARNER}")
            out[key] = text.strip()
            continue
        if key not in _FIELDS:
            raise ValueError(f"learner override {item!r}: {key!r} is not a LayeredQConfig field (or 'preset')")
        if key.endswith("_strategy"):
            raise ValueError(f"learner override {item!r}: choose strategies with --strategies")
        out[key] = literal(text)
    try:
        make_config(None, None, None, **out)  # a preset goes by name
    except ValueError as err:
        raise ValueError(f"learner override {','.join(map(str, items))!r}: {err}") from None
    return out


def same_as_default(overrides: Mapping[str, Any]) -> bool:
    """Whether ``overrides`` build exactly the default learner (an arm that would repeat the default's)."""
    return make_config(None, None, None, **overrides) == LayeredQConfig()


def canonical(overrides: Mapping[str, Any]) -> str:
    """The stored text of ``overrides``: ``key=value`` sorted by key, tuples as ``a|b``."""
    def text(v: Any) -> str:
        return "|".join(map(str, v)) if isinstance(v, tuple) else str(v)

    return ",".join(f"{k}={text(overrides[k])}" for k in sorted(overrides))


def check(policy: str, training: str, phase_one_periods: int, phase_two: str, learner: str,
          learner_policy: str) -> list[tuple[str, bool, str]]:
    """The checks of a spec's variant fields, as ``(field, ok, message)`` for the spec's own error."""
    layered = policy == learner_policy
    checks = [
        ("training", training in SCHEDULES and (layered or training == ONLINE),
         f"must be one of {SCHEDULES} ({ONLINE} for any policy but {learner_policy})"),
        ("phase_two", phase_two in PHASE_TWO and (training == TWO_PHASE or phase_two == FINE_TUNE),
         f"must be one of {PHASE_TWO} ({FINE_TUNE} unless training is {TWO_PHASE})"),
        ("phase_one_periods", isinstance(phase_one_periods, int) and not isinstance(phase_one_periods, bool)
         and phase_one_periods >= 0 and (training == TWO_PHASE) == (phase_one_periods > 0),
         f"must be an int, > 0 for {TWO_PHASE} training and 0 otherwise"),
        ("learner", isinstance(learner, str) and (layered or not learner),
         f"must be '' for any policy but {learner_policy}"),
    ]
    if isinstance(learner, str) and learner:
        try:
            ok = canonical(parse_overrides(learner)) == learner
            msg = "must be in canonical form (see experiments.variants.canonical)"
        except ValueError as err:
            ok, msg = False, str(err)
        checks.append(("learner", ok, msg))
    return checks


def learner_options(phase_two: str, learner: str) -> dict[str, Any]:
    """The config overrides a variant gives the learner's factory."""
    options = parse_overrides(learner) if learner else {}
    if phase_two == FROZEN:
        options["coordination_trains_behaviours"] = False
    return options


def suffix(training: str, phase_two: str, learner: str) -> str:
    """What the variant adds to a method's name (``""`` for the default variant)."""
    out = ""
    if training == TWO_PHASE:
        out += "+two_phase" + ("(frozen)" if phase_two == FROZEN else "")
    if learner:
        out += f"[{learner.replace(PRESET + '=', '')}]"  # [paper], [paper,shield=True], [shield=False]
    return out


def phase_one(policy: Any, make_world: Callable[[str, int], Any], periods: int, seed: int,
              reset_options: Mapping[str, Any] | None = None) -> tuple[list[dict[str, Any]], int, float]:
    """Run phase one on ``policy`` (a layered learner); return its rows (sub-task, period, steps,
    agent-steps, completion, collisions), its agent-steps and its seconds."""
    t0 = time.perf_counter()
    history = pretrain_behaviours(policy, make_world, periods, seed=seed, reset_options=reset_options)
    seconds = time.perf_counter() - t0
    rows = [{"subtask": task, **row} for task, task_rows in history.items() for row in task_rows]
    return rows, sum(r["agent_steps"] for r in rows), seconds
