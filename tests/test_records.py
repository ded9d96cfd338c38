"""Tests of swarmpqa._records: the kernels' records travel as plain tuples, and every kernel unpacks each
record it takes in the record's field order (so a field added, removed or moved cannot shift the others)."""

from __future__ import annotations

import ast
import inspect

import numpy as np
import pytest

import swarmpqa
from experiments import _flight_kernels
from swarmpqa import _fused_step, _kernels, _step_kernels, rewards, sensors
from swarmpqa._records import plain
from swarmpqa.learning import _context_kernels as _ck
from swarmpqa.learning import _kernels as _lk
from swarmpqa.learning import _select_kernels as _sel
from swarmpqa.learning.batch import Context
from swarmpqa.learning.qtable import QTable
from swarmpqa.world import _chipmunk, _grid_kernels, _solver

# kernel -> {parameter: the record it is}
TAKES = {
    _flight_kernels.book: {"rows": _flight_kernels.Rows, "step": _flight_kernels.Outcome,
                           "tallies": _flight_kernels.Tallies},
    _kernels.cast: {"geo": sensors.Geometry, "sonar": sensors.SonarParams, "out": _kernels.SonarOut},
    _kernels.assemble_obs: {"robots": _kernels.Robots, "params": _kernels.ObsParams},
    _step_kernels.rules: {"params": _step_kernels.RuleParams, "tallies": _step_kernels.Tallies,
                          "out": _step_kernels.PeriodRows},
    rewards._terms: {"params": rewards.RewardParams},
    _fused_step.after_physics: {"robots": _kernels.Robots, "tallies": _step_kernels.Tallies,
                                "params": _fused_step.StepParams, "out": _fused_step.StepOut,
                                "sonar": sensors.SonarParams},
    _grid_kernels.place_obstacle: {"fill": _grid_kernels.Fill},
    _solver._owner: {"bodies": _solver.Bodies},
    _solver._set: {"scratch": _solver.Scratch},
    _solver._collect: {"scratch": _solver.Scratch, "params": _solver.SolverParams},
    _solver._arbiters: {"chipmunk": _solver.Chipmunk, "scratch": _solver.Scratch},
    **{k: {"bodies": _solver.Bodies, "poses": _solver.Poses, "chipmunk": _solver.Chipmunk, "scratch": _solver.Scratch,
           "params": _solver.SolverParams} for k in (_solver._glide, _solver._solve)},
    _solver._command: {"bodies": _solver.Bodies, "poses": _solver.Poses, "chipmunk": _solver.Chipmunk,
                       "scratch": _solver.Scratch, "params": _solver.SolverParams},
    _solver.physics: {"out": _solver.SolverOut, "params": _solver.SolverParams},
    _solver.take_over: {"handover": _solver.Handover, "membership": _chipmunk.Membership,
                        "scratch": _solver.Scratch, "params": _solver.SolverParams},
    _lk.q_update: {"table": _lk.Table},
    _lk.features: {"params": _lk.FeatureParams},
    _lk.feature_row: {"params": _lk.FeatureParams},
    _ck.prepare: {"params": _lk.FeatureParams},
    _ck._finish: {"params": _ck.ContextParams},
    _lk.table_shape: {"table": _lk.Table},
    _sel._mode: {"coord": _sel.Coordination},
    _sel._choose_behaviour: {"coord": _sel.Coordination},
    _sel.select: {"sel": _sel.Selection, "rows": _sel.TableRows, "ctx": Context, "draws": _sel.Draws},
    _sel.update: {"table": _lk.Table, "step": _sel.Transition, "behaviours": _sel.BehaviourUpdate,
                  "coordinator": _sel.CoordinatorUpdate},
}


def unpackings(kernel) -> dict[str, list[tuple[str, ...]]]:
    """parameter -> the name tuples it is unpacked into (``a, b = param``) in the kernel's source."""
    fn = ast.parse(inspect.getsource(kernel.py_func)).body[0]
    params = {a.arg for a in fn.args.args}
    out: dict[str, list[tuple[str, ...]]] = {}
    for node in ast.walk(fn):
        if (isinstance(node, ast.Assign) and isinstance(node.value, ast.Name) and node.value.id in params
                and isinstance(node.targets[0], ast.Tuple)):
            out.setdefault(node.value.id, []).append(tuple(t.id for t in node.targets[0].elts))
    return out


@pytest.mark.parametrize("kernel", list(TAKES), ids=lambda k: k.py_func.__name__)
def test_every_record_is_unpacked_in_field_order(kernel):
    found = unpackings(kernel)
    assert set(found) == set(TAKES[kernel]), "a record parameter is unpacked but not listed here, or not unpacked"
    for param, record in TAKES[kernel].items():
        for names in found[param]:
            assert tuple(n.rstrip("_") for n in names) == record._fields, (kernel.py_func.__name__, param)


def test_plain_turns_nested_records_into_exact_tuples():
    obs = _kernels.ObsParams(1.0, 2.0, 3.0, 4.0, 0, 1, 2, 3, 4, 5, np.zeros(2), np.ones(2))
    rec = plain(_fused_step.StepParams(8, 1.0, 2.0, 3.0, np.ones(4), obs, rewards.RewardParams(
        np.arange(3), 1.0, 2.0, 0.1, 0.2, 5.0, 1.0, -1.0, -0.01), _step_kernels.RuleParams(8, False, True, 9,
                                                                                          np.zeros(3, np.int8))))
    assert type(rec) is tuple and type(rec[5]) is tuple and type(rec[7]) is tuple
    assert rec[5][:4] == (1.0, 2.0, 3.0, 4.0) and rec[7][:4] == (8, False, True, 9)


def test_the_env_hands_its_kernels_plain_records():
    env = swarmpqa.parallel_env(n_agents=3)
    env.reset(seed=0)
    batch = env.batch
    for rec in (batch._robots, batch._tallies, batch._obs_params, batch._rule_params, batch._step_params):
        assert type(rec) is tuple
    assert batch._robots[0] is batch.positions  # the state arrays themselves, updated in place


def test_a_q_table_hands_its_record_in_field_order():
    q = QTable(2, 5, 3, gamma=0.8)
    rec = _lk.Table(*q.record())
    assert rec.q_flat is q._q_flat and rec.n_flat is q._n_flat
    assert (rec.n_actions, rec.n_states, rec.gamma) == (3, 5, 0.8) and type(rec.gamma) is float
