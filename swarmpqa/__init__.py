"""swarmpqa: multi-robot adaptive path planning with layered Q-learning (PQA) in a PettingZoo world."""

from swarmpqa.config import SwarmConfig, config_from_kwargs
from swarmpqa.layout import ObsLayout

__version__ = "0.1.0"
__all__ = ["SwarmConfig", "config_from_kwargs", "ObsLayout", "__version__"]
