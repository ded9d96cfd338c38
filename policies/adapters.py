"""PettingZoo-level adapters that let external MARL libraries drive the swarm env (torch-free).

External trainers want a fixed set of agents and plain numeric infos, while the swarm env retires
robots that finish (PettingZoo semantics) and puts nested dicts, lists and strings in ``infos``:

* :class:`NumericInfos` replaces each agent's info by flat floats (the reward terms plus ``success``
  and ``collision`` flags of the step), which TorchRL turns into specs and SB3 passes through;
* :func:`padded` = SuperSuit's ``black_death_v3`` over :class:`NumericInfos`: finished robots stay in
  the agent list with all-zero observations and zero reward until the whole episode ends, so every
  step has the same ``n`` agents (what SB3's vector env and TorchRL's stacked groups need).

SuperSuit's black death detail worth knowing: it ends the episode one step after the last robot
finished (its done test is ``(terminations & truncations).all()``, true only on that empty step), and
it ignores the actions of finished robots. That last step reaches :class:`NumericInfos` with no
robot left, which answers it with empty dicts itself instead of stepping a finished env.
"""

from __future__ import annotations

from typing import Any

from pettingzoo.utils.wrappers import BaseParallelWrapper

NUMERIC_INFO_KEYS = ("static", "dynamic", "goal", "task", "success", "collision")


def numeric_info(info: dict[str, Any]) -> dict[str, float]:
    """One agent's swarm info as flat floats (keys :data:`NUMERIC_INFO_KEYS`)."""
    terms = info.get("reward_terms", {})
    out = {k: float(terms.get(k, 0.0)) for k in NUMERIC_INFO_KEYS[:4]}
    out["success"] = float(info.get("outcome") == "goal")
    out["collision"] = float(info.get("outcome") == "collision")
    return out


class NumericInfos(BaseParallelWrapper):
    """Swarm env with flat float infos (see :func:`numeric_info`); everything else passes through."""

    def reset(self, seed: int | None = None, options: dict | None = None):
        obs, infos = self.env.reset(seed=seed, options=options)
        return obs, {a: numeric_info(i) for a, i in infos.items()}

    def step(self, actions):
        if not self.env.agents:  # SuperSuit's black death steps once more after the last robot left
            return {}, {}, {}, {}, {}
        obs, rew, term, trunc, infos = self.env.step(actions)
        return obs, rew, term, trunc, {a: numeric_info(i) for a, i in infos.items()}


def padded(env: Any) -> Any:
    """``black_death_v3(NumericInfos(env))``: a fixed agent set for libraries that need one."""
    import supersuit as ss

    return ss.black_death_v3(NumericInfos(env))
