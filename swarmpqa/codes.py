"""The env's contract in one place: the codes and names every other module speaks.

The env, the batched env, the learner, the policies and the experiments all import these from here and
from nowhere else, so that a code has one definition and no module needs another's machinery to read it
(the learner does not import the metrics, the trainers do not import the physics).

- **Outcomes** of a robot's period: :data:`OUTCOMES`, in code order; the batched env's ``infos["outcome"]``
  is ``0`` (:data:`NO_OUTCOME`) or ``1 + OUTCOMES.index(name)`` (:data:`OUTCOME_CODES`); the single env's
  ``infos[agent]["outcome"]`` is the name or ``None``.
- **Contact partners**: :data:`ROBOT`, :data:`OBSTACLE`, :data:`WALL` (``infos["partner"]``, the last
  axis of ``infos["contacts"]`` is ``code - 1``; names in :data:`PARTNER_NAMES`, as in the single env's
  ``events``).
- **Hit kinds** of a sonar ray (the observation's ``hit_kind`` slice): :data:`HIT_NOTHING`,
  :data:`HIT_WALL`, :data:`HIT_OBSTACLE`, :data:`HIT_ROBOT`, named by :data:`HIT_KINDS`.
- **Observation parts**, in order (:data:`OBS_PARTS`; :class:`swarmpqa.layout.ObsLayout` gives their
  offsets and widths).
- **Info keys**: :data:`INFO_KEYS` of ``infos[agent]`` in the single env (``metrics`` on the step a period
  ends), :data:`VECTOR_INFO_KEYS` of the batched env's ``infos`` (``period_metrics`` with
  ``metrics=True``, ``reset_error`` when an autoreset failed).
"""

from __future__ import annotations

OUTCOMES = ("goal", "collision", "timeout")
NO_OUTCOME = 0
OUTCOME_CODES = {name: k + 1 for k, name in enumerate(OUTCOMES)}
OUTCOME_GOAL, OUTCOME_COLLISION, OUTCOME_TIMEOUT = (OUTCOME_CODES[name] for name in OUTCOMES)

ROBOT, OBSTACLE, WALL = 1, 2, 3
PARTNER_NAMES = {ROBOT: "robot", OBSTACLE: "obstacle", WALL: "wall"}

HIT_NOTHING, HIT_WALL, HIT_OBSTACLE, HIT_ROBOT = 0, 1, 2, 3
HIT_KINDS = ("nothing", "wall", "obstacle", "robot")

OBS_PARTS = ("ranges", "hit_kind", "heading", "speed", "goal", "neighbors", "neighbor_mask")

INFO_KEYS = ("reward_terms", "events", "outcome", "metrics")
VECTOR_INFO_KEYS = ("alive", "reward_terms", "outcome", "partner", "period_end", "period_steps",
                    "period_path_length", "period_min_separation", "contacts", "period_metrics", "episode_steps",
                    "final_obs", "_final_obs", "reset_error")
