"""The infos dict of one :class:`swarmpqa.vector.SwarmVectorEnv` step (see that module's *Infos* section).

Every step and reset hands back new arrays (a caller may keep them), all zero, NaN or False until the
step fills them: :func:`fresh_infos` makes them, :data:`PER_ROBOT` names those the step fills row by row
(world-major robot rows, in the order :func:`scatter_rows` takes them), and :func:`scatter_rows` writes a
step's rows into the outputs and those entries, the contacts tallied by partner kind, in one compiled call;
:func:`live_actions` reads a step's actions of the robots that act, and finds the first bad one.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# the (num_envs, n_agents, ...) entries a step fills row by row, in the order of scatter_rows' ``out``
PER_ROBOT = ("reward_terms", "outcome", "partner", "period_end", "period_steps", "period_path_length",
             "period_min_separation", "contacts", "alive")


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


@njit(cache=True)
def scatter_rows(slots, rows, pairs, alive, in_space, out):
    """Write one step's rows into the step's outputs (zeroed, flat over world-major robot slots) and infos
    (the ``(num_envs, n_agents, ...)`` arrays of :func:`fresh_infos`), and flag the worlds the step finished.

    ``slots`` (ascending) are the robots that acted, ``rows`` their
    ``(obs, reward, terminated, truncated, terms, outcome, partner, period_end, period_steps, period_path,
    period_separation)`` columns (:class:`swarmpqa.worlds.StepRows`' fields), ``pairs`` the step's contact
    rows ``(slot, partner kind, id)``, ``alive`` and ``in_space`` the robots in their worlds before and after
    the step (flat). ``out`` is ``(obs, rewards, terminated, truncated, reward_terms, outcome,
    partner, period_end, period_steps, period_path_length, period_min_separation, contacts, alive,
    finished)``: the ended periods' entries are written where a period ended (an unfinite separation as
    NaN), each contact pair of a robot that acted counted under its partner kind (1 robot, 2 obstacle,
    3 wall: column kind - 1; a robot touching two obstacles counts two), ``finished[w]`` set for each world that
    had robots before the step and has none after it. Plain copies: the same numbers as numpy's scatter."""
    (obs_rows, reward, terminated, truncated, terms, outcome, partner, period_end, period_steps, period_path,
     period_sep) = rows
    (obs, rewards, term, trunc, reward_terms, outc, part, pend, psteps, ppath, psep, contacts, alive_out,
     finished) = out
    n = alive_out.shape[1]
    d, t = obs.shape[1], reward_terms.shape[2]
    for r in range(slots.shape[0]):
        s = slots[r]
        w, i = s // n, s % n
        for c in range(d):
            obs[s, c] = obs_rows[r, c]
        for c in range(t):
            reward_terms[w, i, c] = terms[r, c]
        rewards[s] = reward[r]
        term[s] = terminated[r]
        trunc[s] = truncated[r]
        outc[w, i] = outcome[r]
        part[w, i] = partner[r]
        if period_end[r]:
            pend[w, i] = True
            psteps[w, i] = period_steps[r]
            ppath[w, i] = period_path[r]
            v = period_sep[r]
            psep[w, i] = v if math.isfinite(v) else np.nan
    for p in range(pairs.shape[0]):
        s = pairs[p, 0]
        if alive[s]:
            contacts[s // n, s % n, pairs[p, 1] - 1] += 1
    for w in range(finished.shape[0]):
        before = False
        after = False
        for i in range(n):
            s = w * n + i
            alive_out[w, i] = alive[s]
            before = before or alive[s]
            after = after or in_space[s]
        finished[w] = before and not after


@njit(cache=True)
def live_actions(actions, alive, n_actions):
    """``(slots, live, bad)``: the robots that act (``alive``, flat), their entries of the flat integer
    ``actions`` as int64, and the first of them outside ``[0, n_actions)`` (-1 for none)."""
    m = 0
    for s in range(alive.shape[0]):
        m += alive[s]
    slots, live = np.empty(m, np.int64), np.empty(m, np.int64)
    bad = -1
    o = 0
    for s in range(alive.shape[0]):
        if alive[s]:
            a = actions[s]
            if bad < 0 and (a < 0 or a >= n_actions):
                bad = s
            slots[o], live[o] = s, a
            o += 1
    return slots, live, bad
