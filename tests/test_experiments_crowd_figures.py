"""Tests of experiments.crowd.figures: figures only from data there is, each without a matplotlib warning;
the replay's GIF (title, counter, every step) and its sentence."""

from __future__ import annotations

import pytest

from experiments import runner
from experiments.crowd import figures
from experiments.crowd.run import run_crowd
from experiments.crowd.spec import CrowdSpec

pytestmark = pytest.mark.filterwarnings("error")


def test_no_figure_without_data(tmp_path):
    assert figures.learning_figure(tmp_path, [], [], [], 10, 5) is None
    assert figures.congestion_figures(tmp_path, [{"n_agents": 8}]) == {}
    assert figures.replay_figures(tmp_path, [{"result": {}}], make_gif=False)[0] == {}


def test_replay_of_a_recorded_episode_matches(tmp_path):
    spec = CrowdSpec("layered", "pqa", "random", 0.1, 2, 0, 1, 1, 30, eval_every=1, record=True)
    records = runner.execute([spec], run_crowd, tmp_path, progress=False)
    figs, note = figures.replay_figures(tmp_path, records, make_gif=True)
    assert set(figs) == {"trajectory", "gif"} and "matched the recorded positions exactly" in note
    steps = len(records[0]["result"]["replay"]["actions"])
    from PIL import Image

    with Image.open(figs["gif"]) as im:
        assert im.n_frames == steps + 1 and im.size == (600, 400 + 44 + 26)  # every step, header and legend
    assert f"({steps + 1} frames, every step, 15 frames/s)" in note and f"({steps} steps; robots: " in note
    assert [p for p, _ in figures.captions(figs)] == list(figs.values())


def _curve_row(method, point, steps, seconds, completion, density=0.1):
    return {"method": method, "scenario": "random", "density": density, "n_agents": 2, "point": point,
            "period": point, "agent_steps": steps, "train_seconds": seconds, "completion": completion,
            "completion_lo": completion, "completion_hi": completion, "steps_to_goal": 10.0,
            "steps_to_goal_lo": 10.0, "steps_to_goal_hi": 10.0}


def test_experience_figure_draws_learners_against_agent_steps_and_seconds(tmp_path):
    fixed = [_curve_row("apf", 0, 0, 0.0, 0.3)]
    assert figures.experience_figure(tmp_path, fixed) is None  # nothing learns: no figure
    curve = fixed + [_curve_row(m, k, k * n, k * 0.5, 0.2 * k) for m, n in (("layered:pqa", 900), ("mappo", 300))
                     for k in range(4)]
    path = figures.experience_figure(tmp_path, curve)
    from PIL import Image

    with Image.open(path) as im:
        assert path.name == "learning_experience.png" and im.format == "PNG" and im.size[0] > im.size[1]
