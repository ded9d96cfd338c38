"""``python -m experiments.bench.floors``: each part is real work on the batch (chipmunk's steps move the twin's
bodies; the sonar reads the timed batch without changing it), and the table's columns add up."""

from __future__ import annotations

import math

import numpy as np
import pytest

from experiments.bench import floors


def test_chipmunk_steps_move_only_the_worlds_marked():
    import swarmpqa
    from swarmpqa.world import _solver

    venv = swarmpqa.vector_env(3, n_agents=2, obstacle_density=0.0, crash_ends_period=False, lifelong=True)
    venv.reset(seed=0)
    venv.batch.clear[:] = False  # take the solver step (a glide leaves the bodies' velocities at zero)
    venv.step(np.zeros((3, 2), np.int64))  # every body now has its commanded velocity
    before = [[tuple(b.position) for b in w.bodies] for w in venv.batch.worlds]
    stepped = np.array([True, False, True])
    floors.chipmunk_steps(venv.batch._bodies_plain[0], stepped, _solver.CHIPMUNK.space_step, 0.5, 2)
    after = [[tuple(b.position) for b in w.bodies] for w in venv.batch.worlds]
    assert [before[w] != after[w] for w in range(3)] == [True, False, True]


def test_parts_time_real_work_and_the_sonar_leaves_the_timed_batch_as_it_was():
    parts = floors.Parts(2, n_agents=2)
    timers = parts.timers()
    assert set(timers) == {"step", "chipmunk", "sonar", "one_map"}
    assert all(f() > 0 for f in timers.values())
    batch = parts.timed.batch
    pose = batch.positions.copy(), batch.headings.copy()
    parts.sonar()
    parts.one_map()
    assert np.array_equal(batch.positions, pose[0]) and np.array_equal(batch.headings, pose[1])
    got = floors.measure(2, 2, repeats=1, seconds=0.01, peer=False)
    assert got["step"] > 0 and got["chipmunk"] > 0 and got["sonar"] > 0 and math.isnan(got["vmas"])


def test_table_columns_follow_from_the_parts(capsys):
    row = {"step": 30.0, "chipmunk": 10.0, "sonar": 8.0, "one_map": 5.0, "vmas": 60.0}
    floors.print_table([(1024, row)], 8)
    cells = [c.strip() for c in capsys.readouterr().out.splitlines()[-1].strip("|").split("|")]
    # the rest = 30 - 18; step / VMAS = 2x; ceiling = 60 / 18; rest for 3x = 20 - 18
    assert cells == ["1024", "30.0", "10.0", "8.0", "5.0", "12.0", "60.0", "2.00x", "3.33x", "2.0"]


def test_main_measures_the_peer_and_rejects_bad_flags(capsys):
    pytest.importorskip("vmas")
    floors.main(["--worlds", "2", "--agents", "2", "--repeats", "1", "--seconds", "0.01"])
    row = capsys.readouterr().out.splitlines()[-1]
    assert row.startswith("| 2 |") and "nan" not in row
    with pytest.raises(SystemExit):
        floors.main(["--worlds", "0"])
