"""The policy registry: one entry per policy (factory, trainer, trainer config), the built-in policies
registered as a user's would be, and a new trainable policy added in a few lines and run through the crowd
study like the built-in ones."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from swarmpqa import policy as registry
from swarmpqa.policy import PolicyEntry, register_policy


@pytest.fixture
def clean_registry(monkeypatch):
    """The registry as it is, restored after the test."""
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    return registry._REGISTRY


def test_the_built_in_policies_are_entries_like_any_other():
    trained = registry.trainable_policies()
    assert set(trained) == {"mappo", "sb3_ppo", "dqn"}
    for name in registry.registered_policies():
        entry = registry.policy_entry(name)
        assert isinstance(entry, PolicyEntry) and (entry.trainer is not None) == (name in trained)
    assert not registry.policy_entry("mappo").autoreset and registry.policy_entry("dqn").autoreset


@pytest.mark.parametrize("kwargs, needle", [
    ({"factory": 3}, "PolicyEntry.factory"),
    ({"factory": "no_colon"}, "PolicyEntry.factory"),
    ({"factory": "policies.random:make", "trainer": "m:train"}, "come together"),
    ({"factory": "policies.random:make", "trainer_config": "m:config"}, "come together"),
    ({"factory": "policies.random:make", "trainer": 5, "trainer_config": "m:c"}, "PolicyEntry.trainer"),
    ({"factory": "policies.random:make", "autoreset": 1}, "autoreset"),
])
def test_a_bad_entry_names_its_field(kwargs, needle):
    with pytest.raises(ValueError, match=needle):
        PolicyEntry(**kwargs)


def test_register_policy_refuses_bad_names_and_duplicates(clean_registry):
    for bad in ("", "a:b", "a+shield", None):
        with pytest.raises(ValueError, match="policy name"):
            register_policy(bad, "policies.random:make")
    with pytest.raises(ValueError, match="already registered"):
        register_policy("apf", "policies.random:make")
    with pytest.raises(ValueError, match="not both"):
        register_policy("x", PolicyEntry("policies.random:make"), trainer="m:t")
    register_policy("apf", "policies.random:make", overwrite=True)
    assert registry.policy_entry("apf").factory == "policies.random:make"
    with pytest.raises(ValueError, match="unknown policy"):
        registry.policy_entry("no_such_policy")
    with pytest.raises(ValueError, match="has no trainer"):
        registry.trainer_of("apf")


# --- a new trainable policy, as a user would add one -------------------------------------------------


@dataclasses.dataclass(frozen=True)
class HeadingConfig:
    """The trainer's hyper-parameters (recorded field by field in config.json)."""

    turn: int = 0


TURNS_SEEN: list[int] = []


def heading_trainer(session, seed, turn=0):
    """'Learns' nothing: steps every world with the action ``turn`` until the budget is spent (the harness
    is under test, not learning); the snapshot is the random policy."""
    from policies.random import make

    TURNS_SEEN.append(turn)
    venv = session.env
    venv.reset()

    def snapshot(env):
        return make(env, seed=seed)

    session.report(snapshot)
    while not session.done:
        venv.step(np.full((venv.num_envs, venv.n_agents), turn))
        session.report(snapshot)
    return snapshot


def test_a_new_trainable_policy_runs_through_the_crowd_study(clean_registry, tmp_path):
    register_policy("heading", "policies.random:make", trainer=heading_trainer,
                    trainer_config=lambda budget, num_envs, n_agents, **o: HeadingConfig(**o))
    from experiments.crowd.__main__ import main

    out = tmp_path / "run"
    code = main(["--policy", "heading,apf", "--settings", "random:0.1:4", "--seeds", "1", "--quick",
                 "--train-steps", "300", "--trainer", "heading:turn=2", "--workers", "1", "--no-gif", "--no-progress",
                 "--out", str(out)])
    assert code == 0
    config = json.loads((out / "config.json").read_text())
    entry = next(p for p in config["policies"] if p["method"] == "heading")
    assert entry["class"] == "HeadingConfig" and entry["config"] == {"turn": 2}
    assert TURNS_SEEN == [2]  # the --trainer option reached the trainer
    rows = [ln.split(",") for ln in (out / "per_seed.csv").read_text().splitlines()]
    head, body = rows[0], rows[1:]
    heading = next(r for r in body if r[head.index("method")] == "heading")
    assert int(heading[head.index("agent_steps")]) >= 300  # it trained in the run, for its budget
    assert (out / "checkpoints").is_dir() and any((out / "checkpoints").iterdir())  # and was saved


def test_an_entry_point_may_name_a_whole_entry_with_a_trainer(clean_registry, monkeypatch, tmp_path):
    (tmp_path / "ep_user_pkg.py").write_text(
        "from swarmpqa.policy import PolicyEntry\n"
        "ENTRY = PolicyEntry('policies.random:make', trainer='ep_user_pkg:train', trainer_config='ep_user_pkg:cfg',"
        " autoreset=False)\n"
        "def train(session, seed):\n    raise RuntimeError('not called here')\n"
        "def cfg(budget, num_envs, n_agents):\n    return None\n", encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    # what the entry-point loader records for `ep_user = "ep_user_pkg:ENTRY"`
    clean_registry["ep_user"] = PolicyEntry("ep_user_pkg:ENTRY")
    monkeypatch.setattr(registry, "_from_entry_points", {"ep_user"})
    assert "ep_user" in registry.trainable_policies()
    entry = registry.policy_entry("ep_user")
    assert entry.trainer == "ep_user_pkg:train" and entry.autoreset is False
    assert registry.trainer_of("ep_user")[0].__name__ == "train"
    # one whose module is missing is listed, but not trainable, and says what it needs when built
    clean_registry["ep_missing"] = PolicyEntry("no_such_pkg_anywhere:make")
    registry._from_entry_points.add("ep_missing")
    assert "ep_missing" in registry.registered_policies() and "ep_missing" not in registry.trainable_policies()
    with pytest.raises(ImportError, match="no_such_pkg_anywhere"):
        registry.make_policy("ep_missing", None)
