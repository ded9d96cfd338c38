"""Tests of experiments.crowd.figures: figures only from data there is; the replay sentence."""

from __future__ import annotations

from experiments import runner
from experiments.crowd import figures
from experiments.crowd.run import run_crowd
from experiments.crowd.spec import CrowdSpec


def test_no_figure_without_data(tmp_path):
    assert figures.learning_figure(tmp_path, [], [], [], 10, 5) is None
    assert figures.congestion_figures(tmp_path, [{"n_agents": 8}]) == {}
    assert figures.replay_figures(tmp_path, [{"result": {}}], make_gif=False)[0] == {}


def test_replay_of_a_recorded_episode_matches(tmp_path):
    spec = CrowdSpec("layered", "pqa", "random", 0.1, 2, 0, 1, 1, 30, eval_every=1, record=True)
    records = runner.execute([spec], run_crowd, tmp_path, progress=False)
    figs, note = figures.replay_figures(tmp_path, records, make_gif=True)
    assert set(figs) == {"trajectory", "gif"} and "matched the recorded positions exactly" in note
