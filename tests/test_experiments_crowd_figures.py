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


def test_congestion_figures_share_one_legend_and_one_look_per_method(tmp_path, monkeypatch):
    """Every panel shows the same methods, so the figure has one legend under the panels, and each method keeps
    its line style, marker and colour in every panel -- also where another method is missing from a panel."""
    from experiments import plots

    drawn = []
    monkeypatch.setattr(plots, "_save", lambda fig, path: drawn.append(fig) or path)
    rows = []
    for scenario, methods in (("random", ("layered:pqa", "layered:ra", "apf")), ("doorway", ("layered:ra", "apf"))):
        for method in methods:
            for n in (8, 16):
                row = {"method": method, "scenario": scenario, "density": 0.1, "n_agents": n}
                for metric in ("completion", "contacts_robot", "min_separation", "met_rate", "team_success"):
                    row.update({metric: 0.5, f"{metric}_lo": 0.4, f"{metric}_hi": 0.6})
                rows.append(row)
    figs = figures.congestion_figures(tmp_path, rows)
    assert len(figs) == len(drawn) == 5
    fig = drawn[0]
    assert len(fig.legends) == 1 and not any(ax.get_legend() for ax in fig.axes)
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["layered:pqa", "layered:ra", "apf"]
    looks = [{line.get_label(): (line.get_linestyle(), line.get_marker(), line.get_color()) for line in ax.lines}
             for ax in fig.axes if ax.get_visible()]
    assert set(looks[1]) == {"layered:ra", "apf"}
    assert all(looks[0][m] == looks[1][m] for m in looks[1])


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
