"""Many runs of the layered learner flown at once: every run a lane of one batched env and one learner batch.

A study's run is a sequence of episodes -- training periods, greedy evaluations of a frozen copy -- that
the run's *plan* asks for one at a time. A plan is a generator: it yields a :class:`Flight` (which learner
flies which task, learning or not) and receives the :class:`~experiments.episodes.Episode` it gave; what
it returns is the run's result. A plan may also hand a sub-plan to fly beside it (:class:`Fork`: an
evaluation of a frozen copy, which cannot change what the run trains after it) and wait for its sub-plans
(:class:`Join`). Two drivers fly plans:

* :func:`fly_alone` -- one plan on one :class:`~swarmpqa.env.SwarmEnv` through the PettingZoo dicts and
  :func:`~experiments.episodes.run_episode`, the loop every other policy is measured with;
* :func:`fly` -- many plans at once: run ``k`` flies in world ``k`` of one :func:`swarmpqa.vector_env`
  (its map kept, its tasks reset by seed; the worlds may draw their maps from different settings, the
  env's ``world_configs``), every learner sits in a slot of one
  :class:`~swarmpqa.learning.batch.LearnerBatch`, and each step is one env step and a few kernel calls for
  all runs together. Runs move on independently: one may be training while another flies an evaluation,
  and a run's forks fly in more worlds on its map (when the env has them) while the run trains on: the
  steps a study takes are then its longest training chain's, not the sum of every run's flights.

Both give every run the same result (``tests/test_experiments_flights.py`` compares them table for table):
each learner meets exactly the observations, draws and updates it would alone, its rows in the order it
would see them, and the contexts it would keep (a robot's context is the one its learner's last update
computed for it, as the dict methods keep it). Only the measured seconds differ: :func:`fly` shares each
batched step's time out over the runs by their rows.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Generator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from experiments import _flight_kernels as _fk
from experiments.collector import few_collections
from experiments.episodes import PARTNERS, Episode, _robot_row, _team_row, run_episode, snapshot
from swarmpqa.codes import OUTCOMES
from swarmpqa.learning.batch import Context, LearnerBatch
from swarmpqa.learning.behaviours import TERMS
from swarmpqa.vector import SwarmVectorEnv

Plan = Generator["Flight | Fork | Join", "Episode | None", Any]  # each Flight is sent its Episode, the rest None
_CONTACT_COLS = [("robot", "obstacle", "wall").index(p) for p in PARTNERS]  # vector env's kinds -> PARTNERS


@dataclass(frozen=True)
class Flight:
    """One episode a plan asks for: ``agent`` flies task ``seed`` (a reset seed on the run's kept map),
    learning when ``learn`` (its training mode; otherwise it is in evaluation mode); ``record`` keeps the
    positions and actions; ``probe`` (a :class:`~swarmpqa.learning.diagnostics.Probe`) counts the flight;
    ``snapshots`` asks for frozen copies of the agent when the flight's agent-steps reach these counts
    (:func:`~experiments.episodes.run_episode`)."""

    agent: Any
    seed: int
    learn: bool
    record: bool = False
    probe: Any = None
    snapshots: tuple[int, ...] = ()


@dataclass
class Timed(Episode):
    """An :class:`Episode` with the seconds its flight took (measured, or a share of batched steps)."""

    seconds: float = 0.0


@dataclass(frozen=True)
class Fork:
    """A plan's request to fly the sub-plan ``plan`` beside itself: :func:`fly` starts it in a free lane of the
    run (another world on the run's map) and goes on with the parent at once; without a free lane, and in
    :func:`fly_alone`, the sub-plan flies first, to its end, in the parent's lane. Either way the parent
    receives ``None``. A sub-plan must not depend on what its parent flies after the fork (an evaluation of a
    frozen copy does not); it leaves its results where the parent reads them after a :class:`Join`."""

    plan: Plan


@dataclass(frozen=True)
class Join:
    """A plan's request to wait until every sub-plan it forked has finished (the parent then receives ``None``)."""


JOIN = Join()


# ---------------------------------------------------------------------------------------------- one run
def fly_alone(plan: Plan, env: Any, map_seed: int) -> Any:
    """Fly ``plan`` on ``env`` (reset once with ``map_seed`` to build the run's map) through the dicts, each
    :class:`Fork` where the plan asks for it."""
    env.reset(seed=map_seed)
    return _fly_alone(plan, env)


def _fly_alone(plan: Plan, env: Any) -> Any:
    try:
        request = next(plan)
        while True:
            if isinstance(request, Fork):
                _fly_alone(request.plan, env)
                request = plan.send(None)
            elif isinstance(request, Join):
                request = plan.send(None)
            else:
                request = plan.send(_flight_alone(request, env))
    except StopIteration as stop:
        return stop.value


def _flight_alone(flight: Flight, env: Any) -> Timed:
    agent = flight.agent
    own = getattr(agent, "probe", None)
    if flight.probe is not None:
        agent.probe = flight.probe
    t0 = time.perf_counter()
    ep = run_episode(env, agent, seed=flight.seed, options={"keep_map": True}, learn=flight.learn,
                     record=flight.record, snapshots=flight.snapshots)
    seconds = time.perf_counter() - t0
    if flight.probe is not None and not flight.learn:  # no learn calls: the runner names the outcomes
        names = env.possible_agents
        flight.probe.end_episode({names[r["robot"]]: r["outcome"] for r in ep.robots})
    agent.probe = own
    return Timed(**vars(ep), seconds=seconds)


# ---------------------------------------------------------------------------------------------- many runs
def fly(runs: Sequence[tuple[int, Plan]], venv: SwarmVectorEnv, timing: dict | None = None) -> list[Any]:
    """Fly every ``(map_seed, plan)`` of ``runs`` at once, run ``k`` in world ``k`` of ``venv`` and its
    :class:`Fork`\\ s in worlds ``k + R``, ``k + 2R``, ... (``venv``: a batched env of a multiple of
    ``R = len(runs)`` worlds, world ``k + iR`` drawing run ``k``'s maps, ``autoreset=False``,
    ``metrics=True``); return the plans' results in order. The runs' learners may differ in configuration
    (strategy, overrides): each configuration has its own :class:`LearnerBatch`, and all share the env's
    steps. ``timing`` (a dict) is filled with the seconds spent in the learners' kernel calls (``learner``),
    in the env's steps (``env``), in all (``total``) and the agent-steps flown (``agent_steps``)."""
    R = len(runs)
    if not R or venv.num_envs % R or venv.autoreset or not venv.metrics:
        raise ValueError("fly needs a vector env of one world per run (or of a multiple of the runs), "
                         "autoreset=False and metrics=True")
    with few_collections():
        engine = _Engine(venv, [plan for _, plan in runs])
        # every lane's map: its run's (and a first placement, as the single env)
        venv.reset(seed=[int(runs[k % R][0]) for k in range(venv.num_envs)])
        engine.start()
        t0 = time.perf_counter()
        while engine.step():
            pass
    if timing is not None:
        timing.update(engine.timing, total=time.perf_counter() - t0)
    return engine.results


class _Engine:
    """The step loop of :func:`fly` (see the module docstring).

    Lane ``k`` is world ``k`` of the env and slot ``k`` of its configuration's learner batch for the training
    learner, slot ``L + k`` for the frozen copy an evaluation flies. Run ``r`` (of ``R``) flies in lane ``r``
    and its :class:`Fork`\\ s in the free lanes among ``r + R``, ``r + 2R``, ...: each lane holds a stack of
    plans, the one on top flying (a sub-plan flown in its parent's lane sits above the parent). Each step's
    rows are the live robots of every lane in flight, grouped by (batch, training or evaluation), lanes in
    order within a group, robots in order within a lane: each group is one selection and (training) one
    update call, and each batch one context call after the env step -- its training rows' next contexts for
    the update and its evaluation rows' for the next selection, which every group keeps for its robots still
    flying (new flights' rows get theirs at their first selection).
    """

    def __init__(self, venv: SwarmVectorEnv, plans: list[Plan]) -> None:
        self.venv = venv
        self.plans = plans
        L, n = self.L, self.n = venv.num_envs, venv.n_agents
        self.R = len(plans)
        self.flights: list[Flight | None] = [None] * L
        self.results: list[Any] = [None] * self.R
        self.stacks: list[list[Plan]] = [[] for _ in range(L)]  # each lane's plans, the flying one last
        self.forks = [0] * self.R  # each run's sub-plans flying in other lanes
        self.joining: dict[int, int] = {}  # run -> its lane waiting at a Join
        self.resets: list[tuple[int, int]] = []  # (lane, seed) of the flights to start
        self.batches: list[LearnerBatch] = []
        self.lane_batch = np.full(L, -1, np.int64)
        self.group = np.full(L, -1, np.int64)  # 2 * batch + (0 training, 1 evaluation); -1: no flight
        self.flying = 0  # lanes with a plan
        self.fresh = np.ones(L, bool)  # no context kept yet for the lane's robots
        self.terms = np.array([venv.reward_names.index(t) for t in TERMS], np.int64)  # the env's columns of TERMS
        self.obs = np.zeros((L, n, venv.obs_layout.size), np.float32)
        self.pending: dict[int, tuple[Context, np.ndarray, np.ndarray]] = {}  # group -> its rows' next contexts
        # the episode under way in every lane
        self.steps = np.zeros(L, np.int64)
        self.seconds = np.zeros(L)
        self.returns = np.zeros((L, n))
        self.contacts = np.zeros((L, n, 3), np.int64)
        self.outcome = np.zeros((L, n), np.int64)  # OUTCOMES code + 1 at the robot's period end
        self.done_at = np.zeros((L, n), np.int64)
        self.metrics: list[dict] = [{} for _ in range(L)]
        self.starts, self.goals, self.headings = np.zeros((L, n, 2)), np.zeros((L, n, 2)), np.zeros((L, n))
        self.records: dict[int, tuple[list, list]] = {}  # lane -> positions, actions of a recorded flight
        self.agent_steps = np.zeros(L, np.int64)  # robots that acted, summed over the flight's steps
        self.snapshots: dict[int, tuple[list, list]] = {}  # lane -> (counts still wanted, copies taken)
        # the probes' counters, per lane: robot-steps by behaviour, switches, (outcome, behaviour) at period ends
        self.nb = 0
        self.counts = np.zeros((L, 0), np.int64)
        self.switches = np.zeros(L, np.int64)
        self.ended = np.zeros((L, len(OUTCOMES), 0), np.int64)
        self.last = np.full((L, n), -1, np.int64)  # behaviour of each robot's previous step
        self.timing = {"learner": 0.0, "env": 0.0, "agent_steps": 0}

    # ------------------------------------------------------------------ flights
    def start(self) -> None:
        for r, plan in enumerate(self.plans):
            self._push(r, plan)
        self._start_flights()

    def _advance(self, lanes: list[int], episodes: list[Episode]) -> None:
        """Hand each lane's finished episode to its plan and reset the worlds of the next flights."""
        for k, ep in zip(lanes, episodes):
            self.flights[k], self.group[k] = None, -1
            self._resume(k, ep)
        self._start_flights()

    def _push(self, k: int, plan: Plan) -> None:
        """Start ``plan`` on top of lane ``k``'s stack."""
        if not self.stacks[k]:
            self.flying += 1
        self.stacks[k].append(plan)
        self._resume(k, None, first=True)

    def _resume(self, k: int, value: Episode | None, first: bool = False) -> None:
        """Send ``value`` to the plan on top of lane ``k`` (``first``: start it) and follow its requests until
        it asks for a flight (queued in :attr:`resets`), waits at a :class:`Join`, or the lane runs empty."""
        stack, r = self.stacks[k], k % self.R
        while True:
            try:
                request = next(stack[-1]) if first else stack[-1].send(value)
            except StopIteration as stop:
                stack.pop()
                if stack:  # a sub-plan flown in its parent's lane: the parent goes on
                    first, value = False, None
                    continue
                self._emptied(k, r, stop.value)
                return
            first, value = False, None
            if isinstance(request, Fork):
                lane = next((j for j in range(r + self.R, self.L, self.R) if not self.stacks[j]), None)
                if lane is None:  # every lane of the run busy: the sub-plan flies here first
                    stack.append(request.plan)
                    first = True
                else:
                    self.forks[r] += 1
                    self._push(lane, request.plan)
            elif isinstance(request, Join):
                if self.forks[r]:
                    self.joining[r] = k
                    return
            else:
                self._attach(k, request)
                self.flights[k] = request
                self.group[k] = 2 * self.lane_batch[k] + (0 if request.learn else 1)
                self.resets.append((k, int(request.seed)))
                return

    def _emptied(self, k: int, r: int, value: Any) -> None:
        """Lane ``k`` of run ``r`` has no plan left: the run's result (its own lane) or one fork fewer."""
        self.flying -= 1
        if k == r:
            self.results[r] = value
            return
        self.forks[r] -= 1
        if not self.forks[r] and r in self.joining:
            self._resume(self.joining.pop(r), None)

    def _start_flights(self) -> None:
        """Reset the worlds of the flights asked for (:attr:`resets`) and clear their lanes' tallies."""
        if not self.resets:
            return
        self.resets.sort()
        worlds, seeds = [k for k, _ in self.resets], [s for _, s in self.resets]
        self.resets = []
        w = np.array(worlds)
        obs, _ = self.venv.reset_worlds(w, seed=seeds, options={"keep_map": True})
        self.obs[w] = obs[w]
        self.fresh[w] = True
        for a in (self.steps, self.seconds, self.returns, self.contacts, self.outcome, self.done_at, self.agent_steps):
            a[w] = 0
        self.last[w] = -1
        self.starts[w], self.goals[w] = self.venv.positions[w], self.venv.goals[w]
        self.headings[w] = self.venv.batch.headings.reshape(self.L, self.n)[w]
        for k in worlds:
            self.metrics[k] = {}
            if self.flights[k].record:
                self.records[k] = ([self.starts[k].copy()], [])
            if self.flights[k].snapshots:
                self.snapshots[k] = (list(self.flights[k].snapshots), [])

    def _attach(self, k: int, flight: Flight) -> None:
        agent = flight.agent
        if bool(agent.training) != bool(flight.learn):
            raise ValueError("a Flight's agent must be in training mode exactly when it learns")
        if self.lane_batch[k] < 0:
            for g, batch in enumerate(self.batches):
                if batch.serves(agent):
                    self.lane_batch[k] = g
                    break
            else:
                self.batches.append(LearnerBatch(agent, capacity=2 * self.L))
                self.lane_batch[k] = len(self.batches) - 1
                nb = len(agent.behaviours)
                if self.nb and nb != self.nb:
                    raise ValueError("every learner of a flight batch needs the same behaviours")
                self.nb = nb
                if self.counts.shape[1] != nb:
                    self.counts = np.zeros((self.L, nb), np.int64)
                    self.ended = np.zeros((self.L, len(OUTCOMES), nb), np.int64)
        batch = self.batches[self.lane_batch[k]]
        slot = k if flight.learn else self.L + k
        if batch.agents[slot] is not agent:
            batch.attach(slot, agent)

    # ------------------------------------------------------------------ one step of every run
    def step(self) -> bool:
        """One env step of every lane in flight; False when every plan has finished."""
        t0 = time.perf_counter()
        if not self.flying:
            return False
        lane, robot, key, per_lane, alone, bounds, learning_rows = _fk.rows_of(
            self.venv.batch.in_space.reshape(self.L, self.n), self.group)
        t_learn = time.perf_counter()
        actions, behaviour, stepped = self._select(lane, robot, key, alone, bounds.tolist())
        t_env = time.perf_counter()
        obs, rew, term, trunc, infos = self.venv.step(actions)
        t_back = time.perf_counter()
        self._learn(stepped, lane, robot, learning_rows, alone, obs, term, trunc, infos)
        t_done = time.perf_counter()
        self.timing["learner"] += (t_env - t_learn) + (t_done - t_back)
        self.timing["env"] += t_back - t_env
        self.timing["agent_steps"] += len(lane)
        self.obs = obs
        self._book(lane, robot, behaviour, learning_rows, actions, rew, term, trunc, infos)
        self.agent_steps += per_lane
        self.seconds += per_lane * ((time.perf_counter() - t0) / len(lane))
        for k, (want, taken) in self.snapshots.items():
            while want and self.agent_steps[k] >= want[0]:
                taken.append((int(self.agent_steps[k]), float(self.seconds[k]), snapshot(self.flights[k].agent)))
                want.pop(0)
        lanes = _fk.finished_lanes(per_lane, self.venv.batch.in_space.reshape(self.L, self.n))
        if lanes:
            self._advance(lanes, [self._episode(k) for k in lanes])
        return True

    def _select(self, lane: np.ndarray, robot: np.ndarray, key: np.ndarray, alone: np.ndarray, bounds: list[int]
                ) -> tuple[np.ndarray, np.ndarray, dict]:
        """Every live robot's action, group by group (``key``: sorted learner group and training flag, the
        groups' rows between consecutive ``bounds``; ``alone``: the rows that are their lane's only one, a
        one-row product): the ``(L, n)`` actions, each row's driving behaviour, and per learner batch the
        step's groups -- training, then evaluation: the two groups of a batch are adjacent -- with what the
        batch's next context call and update need."""
        actions = np.zeros((self.L, self.n), np.int64)
        behaviour = np.empty(len(lane), np.int64)
        stepped: dict[int, list] = {}
        for a, b in zip(bounds[:-1], bounds[1:]):
            group = int(key[a])
            g, learn = divmod(group, 2)
            learn = learn == 0
            ln, rb = lane[a:b], robot[a:b]  # a lane's rows all lie in its one group
            slots = ln if learn else ln + self.L
            ctx = self._context(group, ln, rb, slots, alone[a:b])
            bh, acts = self.batches[g].select(ctx, slots, learn)
            actions[ln, rb] = acts
            behaviour[a:b] = bh
            stepped.setdefault(g, []).append((group, a, b, slots, ctx, bh, acts))
        return actions, behaviour, stepped

    def _learn(self, stepped: dict, lane: np.ndarray, robot: np.ndarray, learning: np.ndarray, alone: np.ndarray,
               obs: np.ndarray, term: np.ndarray, trunc: np.ndarray, infos: Mapping[str, Any]) -> None:
        """Each learner batch's next contexts of the step's rows in one call -- a training row's for its update
        (formed over this step's rows), an evaluation row's for the next selection (over the next step's) --
        and the training group's update; each group keeps its next contexts for its next selection
        (``pending``)."""
        in_space = self.venv.batch.in_space.reshape(self.L, self.n)  # after the step
        for g, groups in stepped.items():
            batch = self.batches[g]
            a, c = groups[0][1], groups[-1][2]
            ln, rb = lane[a:c], robot[a:c]
            slots = groups[0][3] if len(groups) == 1 else np.concatenate([groups[0][3], groups[1][3]])
            x, terminal, done, terms, one = _fk.gather(ln, rb, learning[a:c], alone[a:c], in_space, obs, term,
                                                       trunc, infos["reward_terms"], self.terms)
            nxt = batch.context(x, slots, rb, one)
            for group, lo, hi, own, ctx, bh, acts in groups:
                rows = slice(lo - a, hi - a)
                mine = nxt if len(groups) == 1 else Context(*(v[rows] for v in nxt))
                if group % 2 == 0:  # training: the update of the step's rows
                    batch.update(ctx, bh, acts, terms[rows], mine, terminal[rows], own)
                self.pending[group] = (mine, done[rows], ln[rows])
            self.fresh[ln] = False

    def _context(self, group: int, lanes: np.ndarray, robots: np.ndarray, slots: np.ndarray, alone: np.ndarray
                 ) -> Context:
        """A group's rows' contexts: kept from the group's last context call for robots still flying, fresh for
        new flights."""
        batch = self.batches[group // 2]
        new = self.fresh[lanes]
        pending = self.pending.get(group)
        if pending is None or new.all():
            return batch.context(self.obs[lanes, robots], slots, robots, alone)
        nxt, done, was = pending
        # every row kept: the last call's own arrays, read-only from here
        kept = _fk.kept_rows(done, was, self.fresh, self.group, group, *nxt)
        if not new.any():
            return Context(*kept)
        fresh = batch.context(self.obs[lanes[new], robots[new]], slots[new], robots[new], alone[new])
        return Context(*(_fk.merged(new, a_kept, a_fresh) for a_kept, a_fresh in zip(kept, fresh)))

    def _book(self, lane, robot, behaviour, learn_row, actions, rew, term, trunc, infos) -> None:
        """The step's accounting for every lane's episode (returns, contacts, outcomes, metrics) and probes:
        one kernel call (:func:`experiments._flight_kernels.book`) but for the metrics dicts and records."""
        stepped = _fk.book((lane, robot, behaviour, learn_row),  # Rows
                           (rew, term, trunc, infos["outcome"], infos["contacts"]),  # Outcome
                           (self.steps, self.returns, self.contacts, self.outcome, self.done_at,  # Tallies
                            self.counts, self.switches, self.ended, self.last))
        for (k, i), m in infos.get("period_metrics", {}).items():
            self.metrics[k][i] = m
        for k, (positions, acts) in self.records.items():
            if stepped[k]:
                positions.append(self.venv.positions[k].copy())
                acts.append(np.where(alive_row(lane, robot, k, self.n), actions[k], -1))

    def _flush_probe(self, k: int, flight: Flight) -> None:
        probe = flight.probe
        if probe is not None:
            names = flight.agent.behaviours
            for b, c in enumerate(self.counts[k].tolist()):
                if c:
                    probe.active[names[b]] = probe.active.get(names[b], 0) + c
            probe.robot_steps += int(self.counts[k].sum())
            probe.switches += int(self.switches[k])
            for o, outcome in enumerate(OUTCOMES):
                for b, c in enumerate(self.ended[k, o].tolist()):
                    if c:
                        got = probe.ended[outcome]
                        got[names[b]] = got.get(names[b], 0) + c
        self.counts[k] = 0
        self.switches[k] = 0
        self.ended[k] = 0

    def _episode(self, k: int) -> Timed:
        """The finished episode of lane ``k``, summarised as :func:`~experiments.episodes.run_episode` does."""
        self._flush_probe(k, self.flights[k])
        robots = []
        contacts = self.contacts[k].tolist()
        returns = self.returns[k].tolist()
        done_at = self.done_at[k].copy()
        outcome = self.outcome[k].tolist()
        for i in range(self.n):
            counter = Counter({p: contacts[i][c] for p, c in zip(PARTNERS, _CONTACT_COLS) if contacts[i][c]})
            robots.append(_robot_row(i, "", self.metrics[k].get(i), OUTCOMES[outcome[i] - 1] if outcome[i] else None,
                                     done_at[i], counter, returns[i]))
        steps = int(self.steps[k])
        ep = Timed(robots, _team_row(robots, steps), done_at=done_at, starts=self.starts[k].copy(),
                   goals=self.goals[k].copy(), headings=self.headings[k].copy(), seconds=float(self.seconds[k]))
        ep.snapshots = self.snapshots.pop(k, ([], []))[1]
        record = self.records.pop(k, None)
        if record is not None:
            ep.positions = np.stack(record[0])
            ep.actions = np.stack(record[1]) if record[1] else np.zeros((0, self.n), np.int64)
        return ep


def alive_row(lane: np.ndarray, robot: np.ndarray, k: int, n: int) -> np.ndarray:
    """``(n,)`` bool: the robots of lane ``k`` among the rows."""
    out = np.zeros(n, bool)
    out[robot[lane == k]] = True
    return out
