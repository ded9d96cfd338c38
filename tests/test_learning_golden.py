"""Whole-rollout golden values of the layered learner: actions and tables after seeded training.

The values were recorded on the learner's plain numpy formulation (before its hot path was compiled)
and must not move: every action a seeded learner takes during training and in a greedy evaluation
episode, and its Q-values and visit counts afterwards, are compared bit for bit through SHA-256 digests.
The cases cover both strategies of the studies (PQA, RA) on both sensor layouts, and the rarer paths of
the learner (per-robot tables, on-policy updates, the fixed coordinator, frozen stochastic evaluation,
PQA in every behaviour with the prior tie-break, a constant learning rate, two-phase pre-training); the
two ``-fade`` cases (the default fading PQA prior) were recorded on the numpy formulation too.

The digests are of float64 bytes, so they hold on the platform the project is developed and tested on
(x86-64, the pinned numpy and its OpenBLAS); ``_digests`` prints the values of a case for inspection.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from swarmpqa import parallel_env
from swarmpqa.learning import make_layered, pretrain_behaviours


def _digest(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()[:16]


def _episode(env, agent, seed, log, learn=True):
    obs, infos = env.reset(seed=seed)
    agent.reset(obs, infos)
    while env.agents:
        actions = agent.act(obs, infos)
        log.extend((env.agent_index[a], v) for a, v in actions.items())
        log.append((-1, -1))  # step separator
        nxt, rew, term, trunc, infos = env.step(actions)
        if learn:
            agent.learn(obs, actions, rew, nxt, term, trunc, infos)
        obs = nxt


def _digests(layout: str, strategy: str, seed: int, n_agents: int = 8, episodes: int = 4,
             pretrain: bool = False, env_options: dict | None = None, **options) -> dict[str, str]:
    env = parallel_env(n_agents=n_agents, obstacle_density=0.1, sensor_layout=layout, max_steps=150,
                       **(env_options or {}))
    options.setdefault("prior_fade", 0.0)  # the recorded cases predate the fading prior; it has its own below
    agent = make_layered(env, seed=seed, strategy=strategy, **options)
    if pretrain:
        def make_env(subtask, s):
            return parallel_env(n_agents=1 if subtask == "static" else 3, sensor_layout=layout, max_steps=60,
                                obstacle_density=0.1 if subtask == "static" else 0.0)

        pretrain_behaviours(agent, make_env, periods=2, seed=seed)
    train_log: list[tuple[int, int]] = []
    for e in range(episodes):
        _episode(env, agent, 1000 * seed + e, train_log)
    agent.train(False)
    eval_log: list[tuple[int, int]] = []
    _episode(env, agent, 1000 * seed + 999, eval_log, learn=False)
    out = {"train_actions": _digest(np.array(train_log, np.int64)),
           "eval_actions": _digest(np.array(eval_log, np.int64)),
           "q": _digest(agent.qtable.q, agent.qtable.n)}
    if agent.coordinator.learns:
        out["coordinator_q"] = _digest(agent.coordinator.qtable.q, agent.coordinator.qtable.n)
    return out


CASES = {
    "front-pqa-0": (("front", "pqa", 0), {}),
    "front-pqa-1": (("front", "pqa", 1), {}),
    "front-ra-0": (("front", "ra", 0), {}),
    "front-ra-1": (("front", "ra", 1), {}),
    "paper-pqa-0": (("paper", "pqa", 0), {}),
    "paper-pqa-1": (("paper", "pqa", 1), {}),
    "paper-ra-0": (("paper", "ra", 0), {}),
    "paper-ra-1": (("paper", "ra", 1), {}),
    "front-pqa-crowd": (("front", "pqa", 2), {"n_agents": 32, "episodes": 2}),
    "paper-pqa-lifelong": (("paper", "pqa", 10), {"n_agents": 24, "episodes": 1, "env_options": {
        "crash_ends_period": False, "lifelong": True, "width": 1000.0, "height": 700.0}}),
    "front-pqa-per-robot": (("front", "pqa", 3), {"shared_table": False}),
    "paper-ra-on-policy": (("paper", "ra", 4), {"off_policy": False}),
    "front-pqa-fixed": (("front", "pqa_fixed", 5), {}),
    "paper-pqa-stochastic": (("paper", "pqa", 6), {"evaluation": "stochastic"}),
    "front-pqa_all-prior": (("front", "pqa_all", 7), {"greedy_fallback": "prior", "greedy_scope": "all"}),
    "paper-eps-lr": (("paper", "epsilon_greedy", 8), {"learning_rate": 0.3, "shared_table": False}),
    "front-pqa-pretrained": (("front", "pqa", 9), {"pretrain": True, "coordination_trains_behaviours": False}),
    "front-pqa-fade": (("front", "pqa", 11), {"prior_fade": 1.0}),
    "paper-pqa-fade": (("paper", "pqa", 12), {"prior_fade": 1.0}),
}

# train actions, evaluation actions, Q-values + visits, coordinator Q-values + visits (when it learns)
GOLDEN = {
    "front-pqa-0": ("8099c0a1c33b549f", "e58f9c8aeac393b4", "f8f161e3ea47a54d", "796e82476eaad7a6"),
    "front-pqa-1": ("db6c97e12e1c0f35", "716fcd8ff2f753f3", "1476cf43642e5709", "1a23fa55277e670e"),
    "front-pqa-crowd": ("742c3b087bf0abdf", "77696734dc27aafa", "f49d47470cfc8989", "8c2615f270c024b8"),
    "front-pqa-fixed": ("b7ff595bcafc5e88", "a4663c366fcc3be0", "2c0f387c3fff1b16"),
    "front-pqa-per-robot": ("55d2dad790fb8c68", "045663ab8aa054d4", "c1e19a524d5b3b89", "e85cfce81c8082ab"),
    "front-pqa-pretrained": ("70b302b26345667e", "dfb2e3abdff55623", "4d45b5ed71e66dbc", "1c9386b0317b1e38"),
    "front-pqa_all-prior": ("b93621d4499274b7", "bb1aa38cf97709e8", "5b53a35accc8d21c", "5b8bb5f4d6ee99dd"),
    "front-ra-0": ("0c77e48eee1ab378", "3df0522f91d82ce3", "bbd914e220055401", "004164cd9e9dad94"),
    "front-ra-1": ("555d74a0d41996ae", "2c401f5db03ca2f0", "64e08dd44c149ed3", "9d3ef573f7b26e1a"),
    "paper-eps-lr": ("8208e2e78a77e6fb", "37d1b6147a10d500", "d372fb78916a949d", "2d8b05ae032ff083"),
    "paper-pqa-0": ("9ecab85871c19142", "e00639fdb89a945d", "70e7eb40b4c2b03d", "fc0527d9ef846b52"),
    "paper-pqa-1": ("bcd8783072ca25b6", "95ad0d558beeb75d", "1a32d33bcfa8dbd9", "9bbbf6017cf816b4"),
    "paper-pqa-stochastic": ("f6060f745649c88b", "0b1f1481d61542de", "14b6cddb977c04d4", "3e9c6beb1dfe35b7"),
    "paper-pqa-lifelong": ("69ea8130897aceb9", "2e4ba05e5d97badf", "c8d9bf1768e921bd", "8e809284f32f09e9"),
    "paper-ra-0": ("ae22f4fb51617a64", "ceef8179061ae91a", "8e56897a74d18f05", "97956ee165d3e37a"),
    "paper-ra-1": ("88680c516a8f9c48", "d3cf1952650d432d", "4379efb14ad133a6", "0fbf32e55142754a"),
    "front-pqa-fade": ("1a040b1040657d6c", "f758015abd433f25", "8794870443c2c0eb", "934bd4a5b73da483"),
    "paper-pqa-fade": ("253bccae22ab51e5", "7f2789d9952b85bd", "84530325aaddc0d8", "829d083ff073d435"),
    "paper-ra-on-policy": ("52af47147f9d8ecf", "d9d7894325f3c5ec", "1a718361c53c1b60", "0dc3cb844e9d8de5"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_seeded_rollouts_reproduce_the_recorded_actions_and_tables(case):
    args, options = CASES[case]
    got = _digests(*args, **options)
    keys = ("train_actions", "eval_actions", "q", "coordinator_q")
    assert tuple(got[k] for k in keys if k in got) == GOLDEN[case]
