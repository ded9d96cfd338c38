"""One episode (training period) of any :class:`swarmpqa.policy.Policy` on a swarm env, summarised.

Both experiments drive the env through :func:`run_episode`, so a layered Q-learner, DQN, APF or ORCA are
measured by exactly the same loop. The per-robot numbers come from the env's ``infos[a]["metrics"]``
(written on the step a robot's period ends); contacts are counted from the per-step ``events`` so that
runs with ``crash_ends_period=False`` see every bump, split by partner (wall, obstacle, robot).
"""

from __future__ import annotations

import copy
import math
import time
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

PARTNERS = ("obstacle", "wall", "robot")
ROBOT_FIELDS = ("success", "outcome", "partner", "steps", "path_length", "shortest_path", "path_efficiency",
                "min_separation")


@dataclass
class Episode:
    """What one episode left behind.

    ``robots``: one tidy row per robot (robot index, success, outcome, partner, steps, path length,
    shortest path, path efficiency, min separation, contacts by partner, return). ``team``: one row
    (completion, team success, makespan, steps, contacts). ``positions``: ``(T + 1, n, 2)`` robot centres
    after each step (only when recorded), ``done_at``: ``(n,)`` the step each robot left at, ``actions``:
    ``(T, n)`` ints (-1 for robots no longer live), ``starts``/``goals``/``headings`` at reset.
    ``snapshots``: frozen copies of the policy taken during the episode (``run_episode``'s ``snapshots``),
    as ``(agent-steps, seconds, copy)``: the episode's agent-steps and wall-clock seconds when it was taken.
    """

    robots: list[dict[str, Any]]
    team: dict[str, Any]
    positions: np.ndarray | None = None
    actions: np.ndarray | None = None
    done_at: np.ndarray | None = None
    starts: np.ndarray | None = None
    goals: np.ndarray | None = None
    headings: np.ndarray | None = None
    snapshots: list = field(default_factory=list)

    def trajectories(self) -> list[np.ndarray]:
        """Each robot's path, cut at the step it left the env: a list of ``(t_i + 1, 2)`` arrays."""
        if self.positions is None or self.done_at is None:
            raise ValueError("this episode was run without record=True")
        return [self.positions[: int(t) + 1, i] for i, t in enumerate(self.done_at)]


def frozen_copy(policy: Any, *envs: Any) -> Any:
    """A deep copy of ``policy`` switched to evaluation (``train(False)``), sharing ``envs`` (and their
    unwrapped envs) with the original instead of copying them: a policy may hold its env. Evaluating the
    copy leaves the original, its generators included, exactly as it was."""
    memo: dict[int, Any] = {}
    for env in envs:
        for e in (env, getattr(env, "unwrapped", env)):
            memo[id(e)] = e
    frozen = copy.deepcopy(policy, memo)
    frozen.train(False)
    return frozen


def snapshot(policy: Any, *envs: Any) -> Any:
    """A frozen copy of ``policy`` (:func:`frozen_copy`) without the diagnostics probe it may carry."""
    frozen = frozen_copy(policy, *envs)
    if hasattr(frozen, "probe"):
        frozen.probe = None
    return frozen


def run_episode(env: Any, policy: Any, *, seed: int | None = None, options: Mapping[str, Any] | None = None,
                learn: bool = True, record: bool = False, snapshots: Sequence[int] = ()) -> Episode:
    """Reset ``env`` (``seed``, ``options``), run ``policy`` until every robot has left, return the summary.

    With ``learn`` the policy's ``learn`` is called after every parallel step (a training period); without
    it the policy only acts (set ``policy.train(False)`` beforehand for a greedy evaluation). With
    ``record`` the positions after every step and the actions are kept for pictures and replays.
    ``snapshots`` (ascending agent-step counts) asks for a frozen copy of the policy (:func:`frozen_copy`,
    without its probe) after the first step at which the episode's agent-steps (robots that acted, summed
    over the steps) reach each count (with the seconds since the call began); counts the episode does not
    reach are not taken.
    """
    t0 = time.perf_counter()
    obs, infos = env.reset(seed=seed, options=dict(options) if options else None)
    policy.reset(obs, infos)
    log = _EpisodeLog(env, record)
    steps = agent_steps = 0
    want = list(snapshots)
    taken: list = []
    while env.agents:
        actions = policy.act(obs, infos)
        nxt, rew, term, trunc, infos = env.step(actions)
        if learn:
            policy.learn(obs, actions, rew, nxt, term, trunc, infos)
        steps += 1
        agent_steps += len(actions)
        while want and agent_steps >= want[0]:
            taken.append((agent_steps, time.perf_counter() - t0, snapshot(policy, env)))
            want.pop(0)
        log.add(env, actions, rew, term, trunc, infos, steps)
        obs = nxt
    robots = log.robot_rows()
    ep = Episode(robots, _team_row(robots, steps), done_at=log.done_at, starts=log.starts, goals=log.goals,
                 headings=log.headings, snapshots=taken)
    if record:
        ep.positions = np.stack(log.positions)
        ep.actions = np.stack(log.actions) if log.actions else np.zeros((0, len(log.names)), np.int64)
    return ep


class _EpisodeLog:
    """What :func:`run_episode` gathers per robot step by step: returns, contacts by partner, the env's
    final metrics, outcomes and the step each robot left at; the starts, goals and headings of the reset;
    with ``record`` the positions after every step and the actions (-1 for a robot that did not act)."""

    def __init__(self, env: Any, record: bool) -> None:
        self.names = list(env.possible_agents)
        self.index = {a: i for i, a in enumerate(self.names)}
        self.contacts = {a: Counter() for a in self.names}
        self.returns = dict.fromkeys(self.names, 0.0)
        self.metrics: dict[str, Mapping[str, Any]] = {}
        self.outcomes: dict[str, str | None] = dict.fromkeys(self.names, None)
        self.done_at = np.zeros(len(self.names), dtype=int)
        self.starts = np.array(env.positions, float, copy=True)
        self.goals = np.array(env.goals, float, copy=True)
        self.headings = np.array(env.headings, float, copy=True)
        self.record = record
        self.positions = [self.starts.copy()] if record else []
        self.actions: list[np.ndarray] = []

    def add(self, env: Any, actions: Mapping, rew: Mapping, term: Mapping, trunc: Mapping, infos: Mapping,
            steps: int) -> None:
        """Tally one parallel step (the ``steps``-th)."""
        for a, r in rew.items():
            self.returns[a] += float(r)
        for a, info in infos.items():
            for ev in info.get("events", ()):
                self.contacts[a][ev.get("partner")] += 1
            if "metrics" in info:
                self.metrics[a] = info["metrics"]
        for a in actions:
            if term.get(a) or trunc.get(a):
                self.outcomes[a] = infos.get(a, {}).get("outcome") or ("timeout" if trunc.get(a) else "collision")
                self.done_at[self.index[a]] = steps
        if self.record:
            self.positions.append(np.array(env.positions, float, copy=True))
            row = np.full(len(self.names), -1, dtype=np.int64)
            for a, act in actions.items():
                row[self.index[a]] = int(act)
            self.actions.append(row)

    def robot_rows(self) -> list[dict[str, Any]]:
        """One row per robot of the finished episode (:func:`_robot_row`)."""
        return [_robot_row(i, a, self.metrics.get(a), self.outcomes[a], self.done_at[i], self.contacts[a],
                           self.returns[a]) for i, a in enumerate(self.names)]


def _robot_row(i: int, name: str, m: Mapping[str, Any] | None, outcome: str | None, done_at: int,
               contacts: Counter, ret: float) -> dict[str, Any]:
    m = dict(m or {})
    row: dict[str, Any] = {"robot": i}
    for k in ROBOT_FIELDS:
        v = m.get(k)
        if isinstance(v, (np.floating, np.integer, np.bool_)):
            v = v.item()
        row[k] = v
    row["outcome"] = row["outcome"] or outcome
    row["success"] = bool(row["success"]) if row["success"] is not None else row["outcome"] == "goal"
    if row["steps"] is None:
        row["steps"] = int(done_at)
    for p in PARTNERS:
        row[f"contacts_{p}"] = int(contacts.get(p, 0))
    row["timeout"] = row["outcome"] == "timeout"
    row["return"] = float(ret)
    return row


def _team_row(robots: list[dict[str, Any]], steps: int) -> dict[str, Any]:
    succ = [r["success"] for r in robots]
    team_success = all(succ)
    return {
        "n_robots": len(robots),
        "completion": float(np.mean(succ)) if succ else math.nan,
        "team_success": bool(team_success),
        "makespan": float(max(r["steps"] for r in robots)) if team_success else math.nan,
        "episode_steps": int(steps),
        "timeouts": int(sum(r["timeout"] for r in robots)),
        **{f"contacts_{p}": int(sum(r[f"contacts_{p}"] for r in robots)) for p in PARTNERS},
    }
