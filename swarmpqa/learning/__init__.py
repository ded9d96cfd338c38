"""The paper's layered Q-learner with PQA action selection, vectorised over a whole swarm (no torch).

Modules, one concern each:

* :mod:`~swarmpqa.learning.config` -- :class:`LayeredQConfig` (every knob, validated), strategy presets;
* :mod:`~swarmpqa.learning.config_sections` -- its six frozen sections (learning, selection, pqa, safety,
  state, coordination);
* :mod:`~swarmpqa.learning.features` -- observation dict -> array -> shared per-step features;
* :mod:`~swarmpqa.learning.discretize` -- state abstraction per behaviour (documented state counts);
* :mod:`~swarmpqa.learning.priors` -- PQA: repulsion direction -> action ranking -> prior weights;
* :mod:`~swarmpqa.learning.strategies` -- random, boltzmann, pqa, epsilon_greedy, greedy;
* :mod:`~swarmpqa.learning.qtable` -- tabular Q with the visit-count learning rate, batched updates;
* :mod:`~swarmpqa.learning.coordinators` -- learned and fixed-priority behaviour coordination;
* :mod:`~swarmpqa.learning.agent` -- :class:`LayeredQAgent` and the factories used by ``make_policy``;
* :mod:`~swarmpqa.learning.training` -- the two-phase schedule (:func:`pretrain_behaviours`);
* :mod:`~swarmpqa.learning.persistence` -- checkpoints (``save`` / ``load``).
"""

from swarmpqa.learning.agent import LayeredQAgent, make_layered, make_layered_pqa, make_layered_ra
from swarmpqa.learning.config import LayeredQConfig, strategy_preset
from swarmpqa.learning.config_sections import (
    CoordinationConfig,
    LearningConfig,
    PQAConfig,
    SafetyConfig,
    SelectionConfig,
    StateConfig,
)
from swarmpqa.learning.qtable import QTable
from swarmpqa.learning.strategies import make_strategy
from swarmpqa.learning.training import pretrain_behaviours

__all__ = ["CoordinationConfig", "LayeredQAgent", "LayeredQConfig", "LearningConfig", "PQAConfig", "QTable",
           "SafetyConfig", "SelectionConfig", "StateConfig", "make_layered", "make_layered_pqa", "make_layered_ra",
           "make_strategy", "pretrain_behaviours", "strategy_preset"]
