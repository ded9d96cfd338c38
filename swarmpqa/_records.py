"""How the compiled kernels take their arguments: records, passed as plain tuples.

A kernel's constants and state arrays come in small records, one per concern, each a named tuple whose
fields say what every value is (:class:`swarmpqa._kernels.Robots`, :class:`swarmpqa._kernels.ObsParams`,
:class:`swarmpqa._step_kernels.RuleParams`, :class:`swarmpqa.rewards.RewardParams`,
:class:`swarmpqa._fused_step.StepParams`; the learner's :class:`swarmpqa.learning._kernels.Table`,
:class:`swarmpqa.learning._select_kernels.Selection`, ...), built by keyword where a component is built
(per-step records of the learner's update in field order: built by keyword they cost ~1 us each).

At the call a record travels as a plain tuple (:func:`plain`) and the kernel unpacks it in field order into
locals of the fields' names (a test checks every such unpacking against the record's fields). The reason
is dispatch cost: numba types a plain tuple in C, a named tuple field by field in Python, ~0.25 us a
field; passed as named tuples the records of one step cost ~13 us, a sixth of a single env step at 8
robots (measured in ``BENCHMARKS.md``).
"""

from __future__ import annotations


def plain(record: tuple) -> tuple:
    """``record`` (a named tuple, possibly holding records) as nested plain tuples, fields in order."""
    return tuple(plain(v) if isinstance(v, tuple) else v for v in record)

