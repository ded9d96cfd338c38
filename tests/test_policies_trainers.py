"""The three trainers of the protocol (MAPPO on TorchRL, SB3 PPO, DQN) on the batched env: they report from
0 to the budget, train repeatably from a seed without touching the caller's generators, hand out snapshots
that are copies, and their final policies save and load to the same greedy actions."""

from __future__ import annotations

import random
import tempfile

import numpy as np
import pytest

import swarmpqa
from policies import training
from swarmpqa.policy import make_policy, policy_entry

torch = pytest.importorskip("torch")

OPTIONS = dict(n_agents=3, obstacle_density=0.1, max_steps=40)
NEEDS = {"mappo": "torchrl", "sb3_ppo": "stable_baselines3", "dqn": "torch"}
SMALL = {"mappo": {"steps_per_batch": 32, "minibatch_size": 16, "hidden": (16,)},
         "sb3_ppo": {"n_steps": 32, "batch_size": 32, "hidden": (16,)},
         "dqn": {"hidden": (16,), "learning_starts": 50, "batch_size": 16}}


def _venv(name):
    seeds = iter(range(1000, 10**6))
    venv = swarmpqa.vector_env(2, autoreset=policy_entry(name).autoreset,  # what the trainer expects
                               tasks=lambda w: (next(seeds), {"keep_map": True}), **OPTIONS)
    venv.reset(seed=[3, 3])
    return venv


def _train(name, budget=600, seed=0, callback=None):
    pytest.importorskip(NEEDS[name])
    reports = []

    def on_report(progress, snapshot):
        reports.append((progress, snapshot))
        if callback:
            callback(progress, snapshot)

    return training.train(name, _venv(name), seed, budget, on_report, **SMALL[name]), reports


def _probe():
    env = swarmpqa.parallel_env(**OPTIONS)
    obs, _ = env.reset(seed=3)
    return env, obs


def _greedy(policy, obs):
    policy.train(False)
    return policy.act(obs)


@pytest.mark.parametrize("name", list(NEEDS))
def test_trainer_reports_from_zero_to_the_budget_and_records_its_periods(name):
    result, reports = _train(name)
    progress = [p for p, _ in reports]
    assert progress[0].agent_steps == 0 and progress[0].updates == 0
    steps = [p.agent_steps for p in progress]
    assert steps == sorted(steps) and steps[-1] >= 600 and steps[-2] < 600  # stops at the first update past it
    assert result.progress == progress[-1] and [p.updates for p in progress] == list(range(len(progress)))
    assert result.progress.periods > 0 and len(result.finished) >= 3 * result.progress.periods
    assert sum(r["steps"] for r in result.finished) <= result.progress.agent_steps
    # no reset beyond one per finished world episode (a library resetting on its own would waste tasks)
    assert result.progress.periods <= len(result.tasks) <= result.progress.periods + 2


@pytest.mark.parametrize("name", list(NEEDS))
def test_training_leaves_the_temp_dir_as_it_found_it(name, tmp_path, monkeypatch):
    """Training makes no folders as it goes (SB3's default logger made an empty ``SB3-<date>`` folder in the
    temp dir at every update); a cache a library makes once per process (torch's) is left to it."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    _train(name, budget=100)
    before = sorted(tmp_path.iterdir())
    _train(name, budget=200)
    assert sorted(tmp_path.iterdir()) == before


@pytest.mark.parametrize("name", list(NEEDS))
def test_training_repeats_from_a_seed_and_leaves_the_global_generators_alone(name):
    env, obs = _probe()
    np.random.seed(7)  # noqa: NPY002 - the caller's global generators must come back as they were
    random.seed(7)
    torch.manual_seed(7)
    state = (np.random.get_state()[1].copy(), random.getstate(), torch.random.get_rng_state())  # noqa: NPY002
    a, _ = _train(name, seed=4)
    assert (np.random.get_state()[1] == state[0]).all() and random.getstate() == state[1]  # noqa: NPY002
    assert torch.equal(torch.random.get_rng_state(), state[2])
    b, _ = _train(name, seed=4)
    assert a.finished == b.finished and a.progress.agent_steps == b.progress.agent_steps
    assert _greedy(a.snapshot(env), obs) == _greedy(b.snapshot(env), obs)


@pytest.mark.parametrize("name", list(NEEDS))
def test_snapshots_are_copies_and_the_final_policy_round_trips(name, tmp_path):
    env, obs = _probe()
    first = {}

    def keep_first(progress, snapshot):
        if progress.updates == 0:
            first["policy"] = snapshot(env)
            first["actions"] = _greedy(snapshot(env), obs)

    result, _ = _train(name, callback=keep_first)
    assert _greedy(first["policy"], obs) == first["actions"]  # training went on; the snapshot did not change
    final = result.snapshot(env)
    final.save(tmp_path / name)
    loaded = make_policy(name, env, seed=1, path=tmp_path / name)
    assert _greedy(loaded, obs) == _greedy(final, obs)
    if name == "mappo":
        assert all(np.array_equal(final.logits(obs)[a], loaded.logits(obs)[a]) for a in obs)


def test_trainers_reject_options_they_do_not_have_and_the_wrong_env():
    pytest.importorskip("torchrl")
    with pytest.raises(ValueError, match="unknown mappo option"):
        training.train("mappo", _venv("mappo"), 0, 10, lambda p, s: None, lr_typo=1.0)
    with pytest.raises(ValueError, match="autoreset=False"):
        training.train("mappo", _venv("sb3_ppo"), 0, 10, lambda p, s: None)
    with pytest.raises(ValueError, match="mappo.hidden"):
        training.train("mappo", _venv("mappo"), 0, 10, lambda p, s: None, hidden=())


def test_mappo_leaves_the_padding_of_finished_robots_out_of_its_loss():
    pytest.importorskip("torchrl")
    from tensordict import TensorDict

    from policies.mappo_trainer import GROUP, MAPPOTrainConfig, _masked_mean
    losses = torch.tensor([[1.0, 5.0, 9.0], [2.0, 4.0, 6.0]])
    done = torch.tensor([[False, True, False], [False, False, True]])[..., None]  # ended before the step
    sample = TensorDict({GROUP: TensorDict({"done": done}, batch_size=(2, 3))}, batch_size=(2,))
    assert _masked_mean(losses, sample, True).item() == pytest.approx((1 + 9 + 2 + 4) / 4)
    assert _masked_mean(losses, sample, False).item() == pytest.approx(27 / 6)
    every_done = TensorDict({GROUP: TensorDict({"done": torch.ones(2, 3, 1, dtype=torch.bool)}, batch_size=(2, 3))},
                            batch_size=(2,))
    assert _masked_mean(losses, every_done, True).item() == 0.0  # no robot acted: no gradient, no NaN
    with pytest.raises(ValueError, match="mappo.critic_loss"):
        MAPPOTrainConfig(critic_loss="huber")
    with pytest.raises(ValueError, match="mappo.mask_finished"):
        MAPPOTrainConfig(mask_finished="yes")
    with pytest.raises(ValueError, match="mappo.init"):
        MAPPOTrainConfig(init="xavier")


def test_mappo_orthogonal_init_is_sb3s():
    pytest.importorskip("torchrl")
    from policies.mappo_trainer import _mlp, _orthogonal
    net = _mlp(10, 6, 4, (32, 32), centralised=False)
    _orthogonal(net, 0.01)
    with torch.no_grad():
        hidden, head = net.params["2", "weight"], net.params["4", "weight"]
        assert torch.allclose(hidden @ hidden.T, 2 * torch.eye(32), atol=1e-5)  # orthogonal, gain sqrt(2)
        assert torch.allclose(head @ head.T, 1e-4 * torch.eye(6), atol=1e-8)  # the policy head's gain 0.01
        assert all(float(net.params[k, "bias"].abs().max()) == 0.0 for k in ("0", "2", "4"))


@pytest.mark.parametrize("name", list(NEEDS))
def test_a_device_this_machine_lacks_is_refused_naming_the_field(name):
    pytest.importorskip(NEEDS[name])
    field = {"mappo": "mappo.device", "sb3_ppo": "sb3_ppo.device", "dqn": "dqn.device"}[name]
    for bad in ("nope", "cuda:99"):
        with pytest.raises(ValueError, match=field):
            training.train(name, _venv(name), 0, 10, lambda p, s: None, **SMALL[name], device=bad)
    if name != "dqn":  # DQN's device field has its own type check in DQNConfig
        with pytest.raises(ValueError, match=field):
            training.train(name, _venv(name), 0, 10, lambda p, s: None, **SMALL[name], device=3)


@pytest.mark.parametrize("name", list(NEEDS))
def test_training_on_a_gpu_gives_snapshots_that_fly_on_the_cpu(name):
    pytest.importorskip(NEEDS[name])
    if not torch.cuda.is_available():
        pytest.skip(f"no CUDA device here (torch {torch.__version__}, CUDA build: {torch.version.cuda or 'no'})")
    venv = _venv(name)
    result = training.train(name, venv, 0, 300, lambda p, s: None, **SMALL[name], device="cuda")
    assert result.progress.agent_steps >= 300
    env = swarmpqa.parallel_env(**OPTIONS)
    obs, _ = env.reset(seed=0)
    policy = result.snapshot(env)
    policy.train(False)
    assert set(policy.act(obs)) == set(env.agents)
