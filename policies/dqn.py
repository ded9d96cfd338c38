"""Deep Q-learning (DQN) for the swarm, in torch: parameter-shared or independent learners.

* ``shared=True`` (default): one Q-network and one replay buffer for all robots (parameter sharing:
  every robot's transitions train the same net, the usual choice for homogeneous swarms).
* ``shared=False``: independent DQN, one network, target and buffer per robot of ``possible_agents``.

Each learner has a uniform replay buffer (:class:`policies.replay.ReplayBuffer`), a target network
(hard copy every ``target_update`` gradient steps, or Polyak averaging with ``tau < 1``), double-DQN
targets and a Huber loss. Exploration is epsilon-greedy, decayed linearly over ``eps_decay_steps``
parallel env steps; ``train(False)`` makes it greedy and stops learning (the study's evaluation mode).
Runs on the CPU with ``torch.set_num_threads(num_threads)`` (1 by default) or on a GPU when one is
present (``device="auto"``); ``device="cpu"`` forces the CPU. All randomness comes from the policy's own
``numpy.random.Generator`` and a local ``torch.Generator`` for the weights: no global RNG is touched.

:meth:`DQNPolicy.act_rows` / :meth:`DQNPolicy.learn_rows` take observation rows instead of per-agent dicts
(what :mod:`policies.dqn_trainer` feeds from the batched env); ``act``/``learn`` are those on dicts.

:meth:`DQNPolicy.save` writes one checkpoint under a folder (:mod:`swarmpqa.checkpoint`: arrays and JSON
under one checksum, atomic, nothing pickled): config, counters, the generator's state, networks,
targets and optimisers (the replay buffer is not saved). :meth:`DQNPolicy.load` checks all of it
(shapes, dtypes, finite weights, optimiser groups) on copies before it changes the policy.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from policies.common import agent_names, check_seed, layer_widths, live_only, stack
from policies.qnet import QNetwork, pick_device
from policies.replay import ReplayBuffer
from policies.torch_state import module_arrays, module_state, optimizer_arrays, optimizer_state
from swarmpqa import validation as check
from swarmpqa.checkpoint import read_checkpoint, write_checkpoint
from swarmpqa.policy import PolicyBase

MAX_BUFFER = 10_000_000  # replay rows (x 2 float32 observations each)
CHECKPOINT, FORMAT = "dqn", "policies.dqn/2"


@dataclass(frozen=True)
class DQNConfig:
    """Hyper-parameters of :class:`DQNPolicy` (steps are parallel env steps unless said otherwise)."""

    shared: bool = True
    hidden: tuple[int, ...] = (128, 128)
    lr: float = 1e-3
    gamma: float = 0.99
    batch_size: int = 64
    buffer_size: int = 50_000
    learning_starts: int = 500      # transitions in a buffer before the first update
    train_every: int = 1
    gradient_steps: int = 1
    target_update: int = 250        # gradient steps between target updates
    tau: float = 1.0                # 1 = hard copy, < 1 = Polyak averaging
    eps_start: float = 1.0
    eps_end: float = 0.05
    eps_decay_steps: int = 5_000
    double: bool = True
    max_grad_norm: float = 10.0
    device: str = "auto"
    num_threads: int | None = 1

    def __post_init__(self) -> None:
        def put(name: str, value: Any) -> None:
            object.__setattr__(self, name, value)

        for name in ("shared", "double"):
            put(name, check.boolean(getattr(self, name), f"dqn.{name}"))
        put("hidden", layer_widths(self.hidden, "dqn.hidden"))
        # buffer_size rows of two float32 observations are allocated up front (per robot when not shared)
        put("buffer_size", check.integer(self.buffer_size, "dqn.buffer_size", lo=1, hi=MAX_BUFFER,
                                     why="the replay buffer is allocated up front"))
        for name in ("batch_size", "train_every", "gradient_steps", "target_update", "eps_decay_steps"):
            put(name, check.integer(getattr(self, name), f"dqn.{name}", lo=1))
        put("learning_starts", check.integer(self.learning_starts, "dqn.learning_starts", lo=0))
        for name in ("lr", "max_grad_norm"):
            put(name, check.number(getattr(self, name), f"dqn.{name}", lo=0, lo_open=True))
        put("tau", check.number(self.tau, "dqn.tau", lo=0, hi=1, lo_open=True))
        for name in ("gamma", "eps_start", "eps_end"):
            put(name, check.number(getattr(self, name), f"dqn.{name}", lo=0, hi=1))
        pick_device(self.device)  # one this torch has (a CUDA device on a CPU-only build is refused here)
        if self.num_threads is not None:
            put("num_threads", check.integer(self.num_threads, "dqn.num_threads", lo=1, hi=1024))

    @classmethod
    def from_options(cls, options: Mapping[str, Any]) -> DQNConfig:
        return check.from_options(cls, "dqn", options)


class _Learner:
    """One Q-network with its target, optimiser and replay buffer."""

    def __init__(self, low: np.ndarray, high: np.ndarray, n_actions: int, cfg: DQNConfig,
                 device: torch.device, generator: torch.Generator, rng: np.random.Generator) -> None:
        self.net = QNetwork(low, high, n_actions, cfg.hidden, generator).to(device)
        self.target = QNetwork(low, high, n_actions, cfg.hidden, generator).to(device)
        self.target.load_state_dict(self.net.state_dict())
        self.target.requires_grad_(False)
        self.optim = torch.optim.Adam(self.net.parameters(), lr=cfg.lr)
        self.buffer = ReplayBuffer(cfg.buffer_size, len(low), rng)


class DQNPolicy(PolicyBase):
    """DQN over all robots of a swarm env (see the module docstring)."""

    def __init__(self, agents: list[str], low: np.ndarray, high: np.ndarray, n_actions: int,
                 config: DQNConfig | None = None, seed: int | None = None, env: Any = None) -> None:
        self.env = env  # only to skip agents that left env.agents (see policies.common.live_only)
        self.config = cfg = config or DQNConfig()
        if cfg.num_threads is not None:
            torch.set_num_threads(cfg.num_threads)
        self.agents, self.n_actions = list(agents), int(n_actions)
        self.obs_dim = int(np.asarray(low).shape[0])
        self.device = pick_device(cfg.device)
        seed = check_seed(seed)
        self._rng = np.random.default_rng(seed)
        gen = torch.Generator().manual_seed(int(self._rng.integers(2**62)))
        n = 1 if cfg.shared else len(self.agents)
        self.learners = [_Learner(low, high, n_actions, cfg, self.device, gen, self._rng) for _ in range(n)]
        self._slot = {a: (0 if cfg.shared else i) for i, a in enumerate(self.agents)}
        self.env_steps = self.grad_steps = 0
        self.last_loss: float | None = None

    # ------------------------------------------------------------------------------- protocol
    def seed(self, seed: int | None) -> None:
        self._rng = np.random.default_rng(check_seed(seed))
        for learner in self.learners:
            learner.buffer.rng = self._rng

    @property
    def epsilon(self) -> float:
        """Current exploration rate (0 in evaluation mode)."""
        if not self.training:
            return 0.0
        c = self.config
        frac = min(self.env_steps / c.eps_decay_steps, 1.0)
        return c.eps_start + frac * (c.eps_end - c.eps_start)

    def q_values(self, observations: Mapping[str, Any]) -> dict[str, np.ndarray]:
        """Q-values per live agent, ``agent -> (n_actions,)``."""
        names, obs = stack(observations)
        if not names:
            return {}
        return dict(zip(names, self._q_rows(obs, self._slots_of(names))))

    def _q_rows(self, obs: np.ndarray, slots: np.ndarray) -> np.ndarray:
        out = np.empty((len(obs), self.n_actions), np.float32)
        with torch.no_grad():
            for slot in np.unique(slots).tolist():
                rows = slots == slot
                x = torch.as_tensor(np.asarray(obs[rows], np.float32), device=self.device)
                out[rows] = self.learners[slot].net(x).cpu().numpy()
        return out

    def act(self, observations: Mapping[str, Any], infos: Mapping[str, dict] | None = None) -> dict[str, int]:
        names, obs = stack(live_only(self.env, observations))
        if not names:
            return {}
        return dict(zip(names, self.act_rows(obs, self._slots_of(names)).tolist()))

    def act_rows(self, obs: np.ndarray, slots: np.ndarray) -> np.ndarray:
        """Epsilon-greedy actions ``(m,)`` for observation rows ``obs`` ``(m, obs_dim)`` flown by the learners
        ``slots`` ``(m,)`` (0 for all when shared, else the robot's index in ``agents``); draws in row order."""
        q = self._q_rows(obs, slots)
        eps = self.epsilon
        actions = np.empty(len(obs), np.int64)
        for k in range(len(obs)):  # fixed order -> reproducible draws
            if eps > 0 and self._rng.random() < eps:
                actions[k] = int(self._rng.integers(self.n_actions))
            else:
                actions[k] = int(np.argmax(q[k]))
        return actions

    def learn(self, observations, actions, rewards, next_observations, terminations, truncations,
              infos) -> None:
        if not self.training:
            return
        names = list(actions)
        slots = self._slots_of(names)
        obs = np.array([np.asarray(observations[a], np.float32) for a in names], np.float32).reshape(len(names), -1)
        nxt = np.array([np.asarray(next_observations.get(a, observations[a]), np.float32) for a in names],
                       np.float32).reshape(len(names), -1)
        self.learn_rows(obs, slots, np.array([int(actions[a]) for a in names]),
                        np.array([float(rewards.get(a, 0.0)) for a in names]), nxt,
                        np.array([bool(terminations.get(a, False)) for a in names]))

    def learn_rows(self, obs: np.ndarray, slots: np.ndarray, actions: np.ndarray, rewards: np.ndarray,
                   next_obs: np.ndarray, terminated: np.ndarray) -> None:
        """Learn from one parallel step given as rows (``(m, ...)`` each, ``slots`` as in :meth:`act_rows`):
        store the transitions (termination as done; truncation bootstraps), count the step, and update
        every ``train_every`` steps. A no-op in evaluation mode."""
        if not self.training:
            return
        for slot in np.unique(slots).tolist():
            rows = slots == slot
            self.learners[slot].buffer.add(obs[rows].astype(np.float32), actions[rows].astype(np.int64),
                                           rewards[rows].astype(float), next_obs[rows].astype(np.float32),
                                           terminated[rows].astype(float))
        self.env_steps += 1
        c = self.config
        if self.env_steps % c.train_every:
            return
        for learner in self.learners:
            if len(learner.buffer) >= max(c.learning_starts, 1):
                for _ in range(c.gradient_steps):
                    self.last_loss = self._update(learner)

    def _update(self, learner: _Learner) -> float:
        c = self.config
        o, a, r, n, d = (torch.as_tensor(x, device=self.device) for x in learner.buffer.sample(c.batch_size))
        with torch.no_grad():
            q_next = learner.target(n)
            if c.double:
                best = learner.net(n).argmax(dim=1, keepdim=True)
                v_next = q_next.gather(1, best).squeeze(1)
            else:
                v_next = q_next.max(dim=1).values
            target = r + c.gamma * (1.0 - d) * v_next
        q = learner.net(o).gather(1, a.view(-1, 1)).squeeze(1)
        loss = nn.functional.smooth_l1_loss(q, target)
        learner.optim.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(learner.net.parameters(), c.max_grad_norm)
        learner.optim.step()
        self.grad_steps += 1
        if self.grad_steps % c.target_update == 0:
            with torch.no_grad():
                for p, tp in zip(learner.net.parameters(), learner.target.parameters()):
                    tp.mul_(1.0 - c.tau).add_(p, alpha=c.tau)
        return float(loss.item())

    def _slots_of(self, names: list[str]) -> np.ndarray:
        """The learner of each agent (``ValueError`` for an agent this policy was not built for)."""
        for a in names:
            if a not in self._slot:
                raise ValueError(f"dqn policy was built for {self.agents}; unknown agent {a!r}")
        return np.array([self._slot[a] for a in names], np.int64)

    # ------------------------------------------------------------------------------- checkpoints
    def _meta(self) -> dict[str, Any]:
        return {"policy": "dqn", "config": asdict(self.config), "agents": self.agents,
                "obs_dim": self.obs_dim, "n_actions": self.n_actions}

    def save(self, path: str | Path) -> None:
        """Write one transactional checkpoint (``dqn.<slot>.ckpt``, see :mod:`swarmpqa.checkpoint`) under ``path``."""
        meta = self._meta() | {"env_steps": self.env_steps, "grad_steps": self.grad_steps,
                               "rng": self._rng.bit_generator.state, "optims": []}
        arrays: dict[str, np.ndarray] = {}
        for i, ln in enumerate(self.learners):
            arrays |= module_arrays(f"{i}.net", ln.net) | module_arrays(f"{i}.target", ln.target)
            groups, opt_arrays = optimizer_arrays(f"{i}.optim", ln.optim)
            meta["optims"].append(groups)
            arrays |= opt_arrays
        write_checkpoint(path, CHECKPOINT, FORMAT, meta, arrays)

    def load(self, path: str | Path) -> None:
        """Read what :meth:`save` wrote; everything is checked before the policy changes (``ValueError``)."""
        where = f"dqn checkpoint under {str(path)!r}"
        meta, arrays = read_checkpoint(path, CHECKPOINT, FORMAT)
        mine = self._meta()
        for key in ("agents", "obs_dim", "n_actions"):
            if meta.get(key) != mine[key]:
                raise ValueError(f"{where}: {key} = {meta.get(key)!r}, this policy has {mine[key]!r}")
        cfg = meta.get("config") if isinstance(meta.get("config"), dict) else {}
        if cfg.get("shared") != self.config.shared or tuple(cfg.get("hidden", ())) != self.config.hidden:
            raise ValueError(f"{where} was saved with a different 'shared'/'hidden' setting")
        counters = [meta.get("env_steps"), meta.get("grad_steps")]
        if not all(check.is_integer(c) and c >= 0 for c in counters):
            raise ValueError(f"{where}: bad step counters {counters}")
        optims = meta.get("optims")
        if not isinstance(optims, list) or len(optims) != len(self.learners):
            raise ValueError(f"{where}: expected {len(self.learners)} optimiser states")
        rng = copy.deepcopy(self._rng.bit_generator)
        try:
            rng.state = meta.get("rng")
        except (TypeError, ValueError, KeyError) as err:
            raise ValueError(f"{where} holds a bad generator state: {err}") from err
        names = {f"{i}.{part}" for i in range(len(self.learners)) for part in ("net", "target", "optim")}
        unknown = sorted(k for k in arrays if ".".join(k.split(".")[:2]) not in names)
        if unknown:
            raise ValueError(f"{where} holds unknown arrays {unknown[:4]}")
        if int(counters[1]) > 0 and not any(".optim." in k for k in arrays):  # Adam would silently start afresh
            raise ValueError(f"{where}: {counters[1]} updates were made but no optimiser state is saved")
        # build everything on copies; the policy changes only once all of it loaded
        staged = copy.deepcopy([(ln.net, ln.target, ln.optim) for ln in self.learners])
        for i, (net, target, optim) in enumerate(staged):
            net.load_state_dict(module_state(where, f"{i}.net", arrays, net, self.device))
            target.load_state_dict(module_state(where, f"{i}.target", arrays, target, self.device))
            state = optimizer_state(where, f"{i}.optim", optims[i], arrays, optim, self.device)
            try:
                optim.load_state_dict(state)
            except (KeyError, RuntimeError, ValueError) as err:
                raise ValueError(f"{where}: optimiser state does not fit: {err}") from err
        for ln, (net, target, optim) in zip(self.learners, staged):
            ln.net, ln.target, ln.optim = net, target, optim
        self._rng.bit_generator.state = rng.state
        self.env_steps, self.grad_steps = int(counters[0]), int(counters[1])


def make(env: Any, seed: int | None = None, path: str | Path | None = None, **options: Any) -> DQNPolicy:
    """Build a :class:`DQNPolicy` for ``env``; ``options`` are :class:`DQNConfig` fields. With ``path``
    the policy is the checkpoint saved there (its own config; ``options`` may only set ``device`` and
    ``num_threads``)."""
    agents = agent_names(env)
    space = env.observation_space(agents[0])
    if path is not None:
        meta, _ = read_checkpoint(path, CHECKPOINT, FORMAT)
        extra = sorted(set(options) - {"device", "num_threads"})
        if extra:
            raise ValueError(f"options {extra} apply only to a fresh dqn policy, not with path")
        saved = meta.get("config") if isinstance(meta.get("config"), dict) else {}
        try:
            config = DQNConfig.from_options({**saved, "hidden": tuple(saved.get("hidden", ())), **options})
        except TypeError as err:
            raise ValueError(f"dqn checkpoint under {str(path)!r} holds a bad config: {err}") from err
        policy = DQNPolicy(agents, space.low, space.high, int(env.action_space(agents[0]).n), config, seed=seed,
                           env=env)
        policy.load(path)
        return policy
    return DQNPolicy(agents, space.low, space.high, int(env.action_space(agents[0]).n),
                     DQNConfig.from_options(options), seed=seed, env=env)
