"""The bookkeeping of one step after the physics, in one compiled call (the default sensor and rewards).

:meth:`swarmpqa.worlds.WorldBatch.step` runs, after the solver (or the glide) moved the robots, seven
small kernels -- motion bookkeeping, sonar casting, the clearance test, the reward terms, the scalar
reward, the observation rows, the period rules -- each with its own arrays to allocate and its own
dispatch. :func:`after_physics` calls the same kernels in the same order on the same data, so its numbers
are theirs (the trajectory tests run both), for the sensor model and reward terms of the package
(:class:`swarmpqa.sensors.SonarModel`, :class:`swarmpqa.rewards.RewardTerms`); other components take the
step one kernel at a time.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from swarmpqa._kernels import ObsParams, assemble_obs, cast, motion
from swarmpqa._step_kernels import RuleParams, clear_worlds, rules, weighted_sum
from swarmpqa.rewards import RewardParams, _terms


class StepParams(NamedTuple):
    """The constants of :func:`after_physics`: its own and each kernel's record."""

    n: int  # robots per world
    goal_radius: float
    two_radius: float  # twice the robot radius: centre distance minus it is the rim gap
    step_length: float
    weights: np.ndarray  # (4,) the reward terms' weights
    obs_params: ObsParams
    reward_params: RewardParams
    rule_params: RuleParams


class StepOut(NamedTuple):
    """What :func:`after_physics` writes for its ``m`` rows."""

    obs: np.ndarray  # (m, D) float32
    floats: np.ndarray  # (m, 7): the reward terms (4), the reward, the ended period's path length, separation
    flags: np.ndarray  # (m, 3) bool: terminated, truncated, period end
    outcome: np.ndarray  # (m,) int8
    period_steps: np.ndarray  # (m,) int64


@njit(cache=True)
def after_physics(slots, before, hit_static, hit_robot, robots, tallies, clear, geometry, sonar, params, out):
    """Motion bookkeeping, sensing, clearance, reward terms and reward, observations and period rules of the
    rows ``slots`` that moved (``before`` their positions before the step; ``hit_*`` their contacts).

    ``robots`` (:class:`swarmpqa._kernels.Robots`), ``tallies`` (:class:`swarmpqa._step_kernels.Tallies`) and
    ``clear`` (per world) are updated in place; ``params`` is a :class:`StepParams`, ``out`` a
    :class:`StepOut` (records as plain tuples: :mod:`swarmpqa._records`). Returns the number of rows with an
    outcome.
    """
    positions, headings, velocities, goals, in_space = robots
    steps, path_length, min_separation, num_steps = tallies
    n, goal_radius, two_radius, step_length, weights, obs_params, reward_params, rule_params = params
    obs, floats, flags, outcome, period_steps = out
    m = slots.shape[0]
    ray_angles, radius, max_range, width, height, k, nb_range, ob_cell, ob_nx, ob_ny, clearance_cap = sonar
    n_rays = ray_angles.shape[0]
    moved, dist_before, dist_after = np.empty(m), np.empty(m), np.empty(m)
    arrived = np.empty(m, np.bool_)
    motion(slots, before, positions, goals, goal_radius, velocities, moved, dist_before, dist_after, arrived, steps,
           path_length)
    ranges, kinds, ids = np.empty((m, n_rays)), np.empty((m, n_rays), np.int64), np.empty((m, n_rays), np.int64)
    nb_idx, nb_dist, clearance = np.empty((m, k), np.int64), np.empty((m, k)), np.empty(m)
    cast(positions, headings, in_space, slots, n, geometry, sonar, (ranges, kinds, ids, nb_idx, nb_dist, clearance))
    gaps = np.empty((m, k))
    for o in range(m):
        for j in range(k):
            gaps[o, j] = nb_dist[o, j] - two_radius
    clear_worlds(slots, n, clearance, nb_dist, two_radius, step_length, clear)
    terms = floats[:, :4]
    _terms(ranges, kinds, gaps, hit_static, hit_robot, arrived, dist_before, dist_after, reward_params, terms)
    weighted_sum(terms, weights, floats[:, 4])
    assemble_obs(slots, robots, ranges, kinds, nb_idx, moved, obs_params, obs)
    ends = (flags[:, 0], flags[:, 1], outcome, flags[:, 2], period_steps, floats[:, 5], floats[:, 6])  # PeriodRows
    return rules(slots, arrived, hit_static, hit_robot, gaps, rule_params, tallies, ends)
