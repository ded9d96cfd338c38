"""swarmpqa: multi-robot adaptive path planning with layered Q-learning (PQA) in a PettingZoo world."""

# first, before any kernel runs: importing it drops cached kernels compiled from older sources (see the module)
from swarmpqa import _kernel_cache  # noqa: F401
from swarmpqa.config import SwarmConfig, config_from_kwargs
from swarmpqa.env import SwarmEnv, aec_env, parallel_env
from swarmpqa.layout import ObsLayout
from swarmpqa.vector import SwarmVectorEnv, vector_env

__version__ = "0.1.0"
__all__ = ["SwarmConfig", "SwarmEnv", "SwarmVectorEnv", "ObsLayout", "config_from_kwargs", "aec_env", "parallel_env",
           "vector_env", "__version__"]
