"""Tests of policies.dqn (needs torch)."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from policies.common import rollout, summarise  # noqa: E402
from policies.dqn import DQNConfig, DQNPolicy, make  # noqa: E402
from policies.random import make as make_random  # noqa: E402
from swarmpqa import parallel_env  # noqa: E402

FAST = {"learning_starts": 32, "batch_size": 16, "hidden": (32,)}
OPEN_FIELD = {"start_distance": 60.0}


def _env(n=2, **kw):
    return parallel_env(n_agents=n, obstacle_density=0.0, max_steps=kw.pop("max_steps", 40), **kw)


def _params(net):
    return torch.cat([p.detach().flatten() for p in net.parameters()])


@pytest.mark.slow
def test_learns_the_open_field_goal_task():
    env = parallel_env(n_agents=4, obstacle_density=0.0, max_steps=80)
    policy = make(env, seed=0, eps_decay_steps=800, learning_starts=200, target_update=100)
    rollout(env, policy, episodes=25, seed=1000, learn=True, reset_options=OPEN_FIELD)
    assert policy.grad_steps > 300
    policy.train(False)
    dqn = summarise(rollout(env, policy, episodes=8, seed=0, reset_options=OPEN_FIELD))
    rnd = summarise(rollout(env, make_random(env, seed=0), episodes=8, seed=0, reset_options=OPEN_FIELD))
    assert dqn["success"] >= 0.7 and dqn["success"] >= rnd["success"] + 0.4
    assert dqn["steps"] < 40  # goes fairly straight: 60 units is 12 steps of 5


def test_same_seed_same_network_and_actions_without_touching_the_global_rng():
    env = _env()
    obs, _ = env.reset(seed=0)
    state = torch.random.get_rng_state()
    a, b, c = make(env, seed=3, **FAST), make(env, seed=3, **FAST), make(env, seed=4, **FAST)
    assert torch.equal(_params(a.learners[0].net), _params(b.learners[0].net))
    assert not torch.equal(_params(a.learners[0].net), _params(c.learners[0].net))
    assert [a.act(obs) for _ in range(10)] == [b.act(obs) for _ in range(10)]
    rollout(env, a, episodes=1, seed=0, learn=True)
    assert torch.equal(torch.random.get_rng_state(), state)


def test_learning_fills_the_buffer_and_updates_the_net_only_in_training_mode():
    env = _env()
    policy = make(env, seed=0, **FAST)
    before = _params(policy.learners[0].net).clone()
    rollout(env, policy, episodes=2, seed=0, learn=True)
    assert len(policy.learners[0].buffer) >= 2 * policy.env_steps - 2 > 0  # ~2 robots per step
    assert policy.grad_steps > 0 and not torch.equal(before, _params(policy.learners[0].net))
    policy.train(False)
    assert policy.epsilon == 0.0
    size, steps, params = len(policy.learners[0].buffer), policy.grad_steps, _params(policy.learners[0].net)
    rollout(env, policy, episodes=1, seed=5, learn=True)           # learn() is a no-op in evaluation
    assert len(policy.learners[0].buffer) == size and policy.grad_steps == steps
    assert torch.equal(params, _params(policy.learners[0].net))


def test_termination_is_stored_as_done_and_truncation_bootstraps():
    env = _env(n=1, max_steps=3)
    policy = make(env, seed=0, **FAST)
    obs, infos = env.reset(seed=0, options={"starts": [[100, 100]], "goals": [[500, 300]], "headings": [0]})
    while env.agents:
        acts = policy.act(obs)
        nxt, r, te, tr, infos = env.step(acts)
        policy.learn(obs, acts, r, nxt, te, tr, infos)
        obs = nxt
    buf = policy.learners[0].buffer
    assert len(buf) == 3 and buf.dones[:3].tolist() == [0, 0, 0]   # a timeout is not a terminal state
    obs, infos = env.reset(seed=0, options={"starts": [[100, 100]], "goals": [[104, 100]], "headings": [0]})
    acts = {"robot_0": 0}
    nxt, r, te, tr, infos = env.step(acts)
    assert te["robot_0"]
    policy.learn(obs, acts, r, nxt, te, tr, infos)
    assert buf.dones[3] == 1.0


def test_independent_learners_train_only_on_their_own_robot():
    env = _env()
    policy = make(env, seed=0, shared=False, **FAST)
    assert len(policy.learners) == 2
    obs, _ = env.reset(seed=0)
    other = _params(policy.learners[1].net).clone()
    for _ in range(40):
        acts = {"robot_0": policy.act(obs)["robot_0"]}
        policy.learn({"robot_0": obs["robot_0"]}, acts, {"robot_0": 0.1}, {"robot_0": obs["robot_0"]},
                     {"robot_0": False}, {"robot_0": False}, {})
    assert len(policy.learners[0].buffer) == 40 and len(policy.learners[1].buffer) == 0
    assert policy.grad_steps > 0 and torch.equal(other, _params(policy.learners[1].net))
    with pytest.raises(ValueError, match="unknown agent"):
        policy.learn({"robot_9": obs["robot_0"]}, {"robot_9": 0}, {}, {}, {}, {}, {})


@pytest.mark.parametrize("shared", [True, False])
def test_save_load_round_trip(tmp_path, shared):
    env = _env()
    obs, _ = env.reset(seed=0)
    trained = make(env, seed=0, shared=shared, **FAST)
    rollout(env, trained, episodes=1, seed=0, learn=True)
    trained.save(tmp_path / "ck")
    fresh = make(env, seed=9, shared=shared, **FAST)
    fresh.load(tmp_path / "ck")
    q1, q2 = trained.q_values(obs), fresh.q_values(obs)
    assert all(np.allclose(q1[a], q2[a]) for a in obs)
    assert (fresh.env_steps, fresh.grad_steps) == (trained.env_steps, trained.grad_steps)
    trained.train(False)
    fresh.train(False)
    assert trained.act(obs) == fresh.act(obs)


def test_load_rejects_mismatched_or_corrupt_checkpoints(tmp_path):
    env = _env()
    make(env, seed=0, **FAST).save(tmp_path / "ck")
    with pytest.raises(ValueError, match="hidden"):
        make(env, seed=0, **(FAST | {"hidden": (16,)})).load(tmp_path / "ck")
    with pytest.raises(ValueError, match="agents"):
        make(_env(n=3), seed=0, **FAST).load(tmp_path / "ck")
    (slot,) = (tmp_path / "ck").iterdir()
    slot.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="no intact checkpoint"):
        make(env, seed=0, **FAST).load(tmp_path / "ck")
    with pytest.raises(ValueError, match="no intact checkpoint"):
        make(env, seed=0, **FAST).load(tmp_path / "nothing")


def _weights(policy):
    return [torch.cat([p.detach().flatten() for p in m.parameters()]).clone()
            for ln in policy.learners for m in (ln.net, ln.target)]


@pytest.mark.parametrize("attack", ["nan_weight", "bad_optimizer", "bad_generator", "wrong_shape", "flipped_byte",
                                    "one_moment_missing", "no_optimizer_state", "unknown_array"])
def test_bad_checkpoints_are_rejected_before_the_policy_changes(tmp_path, attack):
    from swarmpqa.checkpoint import read_checkpoint, write_checkpoint

    env = _env()
    trained = make(env, seed=0, **FAST)
    rollout(env, trained, episodes=1, seed=0, learn=True)
    trained.save(tmp_path / "ck")
    meta, arrays = read_checkpoint(tmp_path / "ck", "dqn", "policies.dqn/2")
    if attack == "nan_weight":
        arrays["0.net.body.0.weight"][0, 0] = np.nan
    elif attack == "bad_optimizer":
        arrays["0.optim.0.exp_avg"] = arrays["0.optim.0.exp_avg"][:1]
    elif attack == "bad_generator":
        meta["rng"] = {"bit_generator": "PCG64", "state": "zero"}
    elif attack == "wrong_shape":
        arrays["0.target.body.0.bias"] = np.zeros(3, np.float32)
    elif attack == "one_moment_missing":  # an incomplete Adam state: the next update would crash
        del arrays["0.optim.0.exp_avg_sq"]
    elif attack == "no_optimizer_state":  # a stepped optimiser without state: Adam would start afresh
        arrays = {k: v for k, v in arrays.items() if ".optim." not in k}
    elif attack == "unknown_array":
        arrays["0.extra.thing"] = np.zeros(2)
    if attack == "flipped_byte":
        (slot,) = (tmp_path / "ck").iterdir()
        data = bytearray(slot.read_bytes())
        data[-100] ^= 4
        slot.write_bytes(bytes(data))
    else:
        write_checkpoint(tmp_path / "bad", "dqn", "policies.dqn/2", meta, arrays)
    fresh = make(env, seed=9, **FAST)
    before, optim_before = _weights(fresh), fresh.learners[0].optim.state_dict()
    rng_before = fresh._rng.bit_generator.state
    with pytest.raises(ValueError, match="dqn checkpoint|no intact checkpoint"):
        fresh.load(tmp_path / ("ck" if attack == "flipped_byte" else "bad"))
    assert all(torch.equal(a, b) for a, b in zip(before, _weights(fresh)))
    assert fresh.learners[0].optim.state_dict()["state"] == optim_before["state"] == {}
    assert fresh._rng.bit_generator.state == rng_before and fresh.env_steps == 0


def test_config_validation_names_the_field():
    for bad, field in (({"gamma": 1.5}, "dqn.gamma"), ({"lr": 0}, "dqn.lr"), ({"hidden": ()}, "dqn.hidden"),
                       ({"batch_size": 0}, "dqn.batch_size"), ({"tau": 2.0}, "dqn.tau"),
                       ({"shared": "yes"}, "dqn.shared"), ({"num_threads": 0}, "dqn.num_threads")):
        with pytest.raises(ValueError, match=field):
            DQNConfig(**bad)
    with pytest.raises(ValueError, match="unknown dqn option"):
        make(_env(), epsilon=0.1)
    assert isinstance(make(_env(), seed=0, device="cpu"), DQNPolicy)
