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

import numpy as np
from numba import njit

from swarmpqa._kernels import assemble_obs, cast, motion
from swarmpqa._step_kernels import clear_worlds, rules, weighted_sum
from swarmpqa.rewards import _terms

# ``after_physics``' packed constants (the names document the packing)
INTS = ("n", "lifelong", "crash_ends", "max_steps", "off_hit", "off_head", "off_speed", "off_goal", "off_nb",
        "off_mask")
FLOATS = ("goal_radius", "two_radius", "step_length", "d_min", "d_max", "k_static", "k_dynamic", "arrival",
          "collision", "step_cost", "max_range", "neighbor_range", "diagonal")


@njit(cache=True)
def after_physics(slots, before, hit_static, hit_robot, positions, headings, velocities, goals, in_space, geometry,
                  sonar, steps, path_length, min_separation, num_steps, clear, front, weights, codes, lo, hi, ci, cf,
                  obs, floats, flags, outcome, period_steps):
    """Motion bookkeeping, sensing, clearance, reward terms and reward, observations and period rules of the
    rows ``slots`` that moved (``before`` their positions before the step; ``hit_*`` their contacts).

    Writes what the separate kernels give: ``obs`` ``(m, D)``; ``floats`` ``(m, 7)``: the reward terms, the
    reward, the ended period's path length and separation; ``flags`` ``(m, 3)``: terminated, truncated,
    period end; ``outcome``; ``period_steps``. Returns the number of rows with an outcome.
    """
    n, lifelong, crash_ends, max_steps = ci[0], ci[1] != 0, ci[2] != 0, ci[3]
    off_hit, off_head, off_speed, off_goal, off_nb, off_mask = ci[4:10]
    goal_radius, two_radius, step_length, d_min, d_max = cf[0], cf[1], cf[2], cf[3], cf[4]
    k_static, k_dynamic, arrival, collision, step_cost = cf[5], cf[6], cf[7], cf[8], cf[9]
    max_range, neighbor_range, diagonal = cf[10], cf[11], cf[12]
    m = slots.shape[0]
    n_rays = sonar.ray_angles.shape[0]
    k = sonar.k
    moved, dist_before, dist_after = np.empty(m), np.empty(m), np.empty(m)
    arrived = np.empty(m, np.bool_)
    motion(slots, before, positions, goals, goal_radius, velocities, moved, dist_before, dist_after, arrived, steps,
           path_length)
    ranges = np.empty((m, n_rays))
    kinds = np.empty((m, n_rays), np.int64)
    ids = np.empty((m, n_rays), np.int64)
    nb_idx = np.empty((m, k), np.int64)
    nb_dist = np.empty((m, k))
    clearance = np.empty(m)
    cast(positions, headings, in_space, slots, n, geometry, sonar, ranges, kinds, ids, nb_idx, nb_dist, clearance)
    gaps = np.empty((m, k))
    for o in range(m):
        for j in range(k):
            gaps[o, j] = nb_dist[o, j] - two_radius
    clear_worlds(slots, n, clearance, nb_dist, two_radius, step_length, clear)
    terms = floats[:, :4]
    _terms(ranges, kinds, gaps, front, hit_static, hit_robot, arrived, dist_before, dist_after, d_min, d_max,
           k_static, k_dynamic, step_length, arrival, collision, step_cost, terms)
    weighted_sum(terms, weights, floats[:, 4])
    assemble_obs(slots, positions, headings, velocities, goals, ranges, kinds, nb_idx, moved, max_range, step_length,
                 neighbor_range, diagonal, off_hit, off_head, off_speed, off_goal, off_nb, off_mask, lo, hi, obs)
    return rules(slots, n, arrived, hit_static, hit_robot, gaps, lifelong, crash_ends, max_steps, codes, num_steps,
                 min_separation, steps, path_length, flags[:, 0], flags[:, 1], outcome, flags[:, 2], period_steps,
                 floats[:, 5], floats[:, 6])
