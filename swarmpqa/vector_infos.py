"""The infos dict of one :class:`swarmpqa.vector.SwarmVectorEnv` step (see that module's *Infos* section).

Every step and reset hands back new arrays (a caller may keep them), all zero, NaN or False until the
step fills them: :func:`fresh_infos` makes them, :data:`PER_ROBOT` names those the step fills row by row
(world-major robot rows), :func:`count_contacts` tallies a step's contact pairs by partner kind.
"""

from __future__ import annotations

import numpy as np

# the (num_envs, n_agents, ...) entries a step fills row by row
PER_ROBOT = ("alive", "reward_terms", "outcome", "partner", "period_end", "period_steps", "period_path_length",
             "period_min_separation")


def fresh_infos(num_envs: int, n_agents: int, n_terms: int, obs_size: int, episode_steps: np.ndarray,
                metrics: bool) -> dict:
    """The infos of a step in which nothing happened: ``episode_steps`` (copied) is each world's step count,
    ``metrics`` adds the empty ``period_metrics`` dict."""
    E, N = num_envs, n_agents
    return {
        "alive": np.zeros((E, N), bool),
        "reward_terms": np.zeros((E, N, n_terms)),
        "outcome": np.zeros((E, N), np.int8),
        "partner": np.zeros((E, N), np.int8),
        "period_end": np.zeros((E, N), bool),
        "period_steps": np.zeros((E, N), np.int64),
        "period_path_length": np.zeros((E, N)),
        "period_min_separation": np.full((E, N), np.nan),
        "contacts": np.zeros((E, N, 3), np.int64),
        **({"period_metrics": {}} if metrics else {}),
        "episode_steps": episode_steps.copy(),
        "final_obs": np.zeros((E, N, obs_size), np.float32),
        "_final_obs": np.zeros(E, bool),
    }


def count_contacts(pairs: np.ndarray, out: np.ndarray, alive: np.ndarray) -> None:
    """Add this step's contact ``pairs`` (rows ``(robot slot, partner kind)``, kinds 1 robot, 2 obstacle,
    3 wall) of every robot that acted (``alive``, per slot) to ``out[w, i, kind - 1]``."""
    acted = pairs[alive[pairs[:, 0]]]
    np.add.at(out.reshape(-1, out.shape[2]), (acted[:, 0], acted[:, 1] - 1), 1)
