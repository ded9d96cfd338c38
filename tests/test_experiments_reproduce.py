"""A run directory's ``config.json`` reproduces its runs: the recorded arguments mean the recorded specs,
the full resolved config of every policy is recorded field by field and resolves the same again, and a
spec reloaded from the file reruns to the same numbers as the stored result."""

from __future__ import annotations

import json

import pytest

from experiments import files, runner
from experiments.crowd.evaluation import without_timings


def _stored(out, spec):
    return runner.ResultStore(out).load(spec)


def _as_stored(result):
    """A fresh result as the run file holds it (JSON: tuples as lists, NaN as null)."""
    return json.loads(json.dumps(files.json_ready(result)))


def test_crowd_config_json_reproduces_the_run(tmp_path):
    from experiments.crowd import args as crowd_args
    from experiments.crowd.report import policy_configs, write_run_config
    from experiments.crowd.run import run_crowd

    args = crowd_args.parse_args(["--quick", "--agents", "2", "--densities", "0.1", "--scenario", "random",
                                  "--policy", "layered,apf", "--strategies", "pqa,ra"])
    specs = crowd_args.make_specs(args)
    write_run_config(tmp_path, args, specs)
    runner.execute(specs, run_crowd, tmp_path, progress=False)
    config = json.loads((tmp_path / "config.json").read_text())

    layered = next(p for p in config["policies"] if p["method"] == "layered:pqa")
    for section, field in (("learning", "k"), ("learning", "gamma"), ("learning", "learning_rate"),
                           ("state", "range_edges"), ("state", "static_danger_edges"), ("state", "goal_edges"),
                           ("pqa", "rank_decay"), ("selection", "static_strategy"), ("coordination", "coordinator")):
        assert field in layered["config"][section], field  # every field, by section
    assert layered["config"]["selection"]["static_strategy"] == "pqa" and layered["class"] == "LayeredQAgent"
    ra = next(p for p in config["policies"] if p["method"] == "layered:ra")
    assert ra["config"]["selection"]["static_strategy"] == "random"  # RA: uniform random selection
    apf = next(p for p in config["policies"] if p["method"] == "apf")
    assert {"k_att", "noise"} <= set(apf["config"]) and "influence" in apf["from_env"]
    assert apf["config"]["influence"] > 0  # the value the policy took from the env, not None

    again = crowd_args.specs_from_config(config)
    assert again == specs
    assert json.loads(json.dumps(files.json_ready(policy_configs(again)))) == config["policies"]
    for spec in (again[0], again[-1]):
        assert without_timings(_as_stored(run_crowd(spec))) == without_timings(_stored(tmp_path, spec)["result"])


def test_paper_config_json_reproduces_the_run(tmp_path):
    from experiments.paper import args as paper_args
    from experiments.paper.report import write_run_config
    from experiments.paper.run import run_paper

    args = paper_args.parse_args(["--quick", "--densities", "0.1", "--strategies", "pqa,ra", "--start-points", "1",
                                  "--periods", "3"])
    specs = paper_args.make_specs(args)
    write_run_config(tmp_path, args, specs)
    runner.execute(specs, run_paper, tmp_path, progress=False)
    config = json.loads((tmp_path / "config.json").read_text())
    assert config["policies"]["pqa"]["config"]["selection"]["static_strategy"] == "pqa"
    assert {"k", "gamma"} <= set(config["policies"]["ra"]["config"]["learning"])
    assert "range_edges" in config["policies"]["ra"]["config"]["state"]
    again = paper_args.specs_from_config(config)
    assert again == specs
    assert _as_stored(run_paper(again[0])) == _stored(tmp_path, again[0])["result"]


def test_a_config_json_whose_arguments_no_longer_mean_its_runs_is_refused(tmp_path):
    from experiments.paper import args as paper_args
    from experiments.paper.report import write_run_config

    args = paper_args.parse_args(["--quick", "--densities", "0.1", "--strategies", "pqa,ra", "--start-points", "1"])
    write_run_config(tmp_path, args, paper_args.make_specs(args))
    config = json.loads((tmp_path / "config.json").read_text())
    config["args"]["periods"] += 1
    with pytest.raises(ValueError, match="first difference at run 0"):
        paper_args.specs_from_config(config)
