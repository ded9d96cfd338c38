"""The batched env: world w of a batch follows the single env seeded ``seed + w`` exactly; autoreset; bad input."""

from __future__ import annotations

import numpy as np
import pytest

import swarmpqa
from swarmpqa.codes import OUTCOMES

CASES = [
    dict(n_agents=4, obstacle_density=0.2, max_steps=60),  # crashes end periods, worlds reset often
    dict(n_agents=6, obstacle_density=0.1, crash_ends_period=False, lifelong=True, max_steps=10_000),
    dict(n_agents=5, scenario="doorway", obstacle_density=0.1, crash_ends_period=False, max_steps=90),
    dict(n_agents=3, obstacle_density=0.2, sensor_layout="paper", max_steps=70),  # 5 front + 2 rear rays
]


def run_both(options, num_envs, seed, steps, action_seed=3, metrics=False):
    """Step a vector env and ``num_envs`` single envs with the same actions; yield both sides per step."""
    venv = swarmpqa.vector_env(num_envs, metrics=metrics, **options)
    singles = [swarmpqa.parallel_env(**options) for _ in range(num_envs)]
    obs, _ = venv.reset(seed=seed)
    first = [env.reset(seed=seed + w)[0] for w, env in enumerate(singles)]
    yield "reset", obs, first
    rng = np.random.default_rng(action_seed)
    for _ in range(steps):
        actions = rng.integers(6, size=(num_envs, options["n_agents"]))
        out = venv.step(actions)
        single_out = []
        for w, env in enumerate(singles):
            step = env.step({a: int(actions[w, env.agent_index[a]]) for a in env.agents})
            reset = None if env.agents else env.reset()[0]
            single_out.append((step, reset))
        yield "step", out, single_out


def check_step(venv_out, single_out, env_names, n):
    obs, rew, term, trunc, infos = venv_out
    for w, ((s_obs, s_rew, s_term, s_trunc, s_infos), s_reset) in enumerate(single_out):
        acted = {int(a.split("_")[1]) for a in s_obs}
        assert set(np.flatnonzero(infos["alive"][w]).tolist()) == acted
        after = infos["final_obs"][w] if s_reset is not None else obs[w]
        assert infos["_final_obs"][w] == (s_reset is not None)
        for a in s_obs:
            i = int(a.split("_")[1])
            np.testing.assert_array_equal(after[i], s_obs[a])
            assert rew[w, i] == s_rew[a]
            assert term[w, i] == s_term[a] and trunc[w, i] == s_trunc[a]
            assert infos["reward_terms"][w, i].tolist() == [s_infos[a]["reward_terms"][k] for k in env_names]
            outcome = s_infos[a]["outcome"]
            assert infos["outcome"][w, i] == (0 if outcome is None else 1 + OUTCOMES.index(outcome))
            m = s_infos[a].get("metrics")
            assert infos["period_end"][w, i] == (m is not None)
            kinds = [e["partner"] for e in s_infos[a]["events"]]
            assert infos["contacts"][w, i].tolist() == [kinds.count(k) for k in ("robot", "obstacle", "wall")]
            if "period_metrics" in infos:
                assert infos["period_metrics"].get((w, i)) == m
            if m is not None:
                assert infos["period_steps"][w, i] == m["steps"]
                assert infos["period_path_length"][w, i] == m["path_length"]
        for i in set(range(n)) - acted:
            assert rew[w, i] == 0 and not term[w, i] and not trunc[w, i]
        if s_reset is not None:
            for a, o in s_reset.items():
                np.testing.assert_array_equal(obs[w, int(a.split("_")[1])], o)
        else:
            dead = [i for i in range(n) if f"robot_{i}" not in s_obs]
            assert not obs[w, dead].any()


@pytest.mark.parametrize("options", CASES)
@pytest.mark.parametrize(("num_envs", "seed", "metrics"), [(1, 0, False), (3, 11, True), (4, 5, False)])
def test_batched_worlds_match_single_envs(options, num_envs, seed, metrics):
    names = swarmpqa.parallel_env(**options).reward_terms.names
    resets = 0
    for kind, got, want in run_both(options, num_envs, seed, steps=150, metrics=metrics):
        if kind == "reset":
            for w, first in enumerate(want):
                for a, o in first.items():
                    np.testing.assert_array_equal(got[w, int(a.split("_")[1])], o)
            continue
        check_step(got, want, names, options["n_agents"])
        resets += int(got[4]["_final_obs"].sum())
    if options.get("max_steps", 0) < 100:
        assert resets > 0  # the comparison covered autoresets


def test_positions_match_through_resets():
    options = CASES[0]
    venv = swarmpqa.vector_env(2, **options)
    envs = [swarmpqa.parallel_env(**options) for _ in range(2)]
    venv.reset(seed=4)
    for w, e in enumerate(envs):
        e.reset(seed=4 + w)
    rng = np.random.default_rng(0)
    for _ in range(200):
        actions = rng.integers(6, size=(2, 4))
        venv.step(actions)
        for w, e in enumerate(envs):
            e.step({a: int(actions[w, e.agent_index[a]]) for a in e.agents})
            if not e.agents:
                e.reset()
            np.testing.assert_array_equal(venv.positions[w], e.positions)
            np.testing.assert_array_equal(venv.goals[w], e.goals)


def test_spaces_and_shapes():
    venv = swarmpqa.vector_env(3, n_agents=2, obstacle_density=0.0)
    obs, infos = venv.reset(seed=0)
    d = venv.obs_layout.size
    assert obs.shape == (3, 2, d) and obs.dtype == np.float32
    assert venv.observation_space.shape == (3, 2, d) and venv.observation_space.contains(obs)
    assert venv.single_observation_space.shape == (d,) and venv.single_action_space.n == 6
    assert venv.action_space.shape == (3, 2)
    obs, rew, term, trunc, infos = venv.step(venv.action_space.sample())
    assert rew.shape == term.shape == trunc.shape == (3, 2)
    assert infos["reward_terms"].shape == (3, 2, 4) and infos["_final_obs"].shape == (3,)
    assert infos["alive"].all() and venv.metadata["autoreset_mode"] == "same-step"


def test_without_autoreset_finished_worlds_wait_for_reset_worlds():
    venv = swarmpqa.vector_env(2, n_agents=2, obstacle_density=0.2, max_steps=5, autoreset=False)
    venv.reset(seed=1)
    for _ in range(5):
        venv.step(np.zeros((2, 2), np.int64))
    assert not venv.alive.any()  # every period ended by the step limit at the latest
    obs, rew, term, trunc, infos = venv.step(np.zeros((2, 2), np.int64))
    assert not infos["alive"].any() and not obs.any() and not rew.any()
    obs, _ = venv.reset_worlds([1], seed=[7])  # an int would seed world w with seed + w
    assert venv.alive.tolist() == [[False, False], [True, True]]
    single = swarmpqa.parallel_env(n_agents=2, obstacle_density=0.2, max_steps=5)
    first, _ = single.reset(seed=7)
    np.testing.assert_array_equal(obs[1], np.stack([first["robot_0"], first["robot_1"]]))


def test_seed_sequences_and_reproducibility():
    a = swarmpqa.vector_env(2, n_agents=3)
    b = swarmpqa.vector_env(2, n_agents=3)
    oa, _ = a.reset(seed=[10, 11])
    ob, _ = b.reset(seed=10)
    np.testing.assert_array_equal(oa, ob)
    with pytest.raises(ValueError, match="seed"):
        a.reset(seed=[1])


@pytest.mark.parametrize(("actions", "match"), [
    (np.zeros((2, 3), np.int64), "shape"),
    (np.zeros((2, 2)), "integers"),
    (np.full((2, 2), 6), "world 0 robot 0"),
    (np.array([[0, 0], [0, -1]]), "world 1 robot 1"),
])
def test_bad_actions_raise_before_anything_changes(actions, match):
    venv = swarmpqa.vector_env(2, n_agents=2)
    venv.reset(seed=0)
    before = venv.positions.copy()
    with pytest.raises(ValueError, match=match):
        venv.step(actions)
    np.testing.assert_array_equal(venv.positions, before)


def test_bad_construction_and_reset_input():
    with pytest.raises(ValueError, match="num_envs"):
        swarmpqa.vector_env(0)
    with pytest.raises(ValueError, match="n_agents"):
        swarmpqa.vector_env(2, n_agents=0)
    venv = swarmpqa.vector_env(2, n_agents=2)
    with pytest.raises(ValueError, match="goals"):
        venv.reset(options={"goals": np.zeros((2, 2))})
    with pytest.raises(ValueError, match="worlds"):
        venv.reset_worlds([2])
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros((2, 2), np.int64))


def test_readme_example_runs():
    venv = swarmpqa.vector_env(num_envs=4, n_agents=8, obstacle_density=0.1)
    obs, infos = venv.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(20):
        actions = rng.integers(6, size=(4, 8))
        obs, rewards, terminations, truncations, infos = venv.step(actions)
    assert obs.shape == (4, 8, venv.obs_layout.size) and infos["alive"].shape == (4, 8)


from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 10_000), num_envs=st.integers(1, 3), n_agents=st.integers(1, 4),
       density=st.sampled_from([0.0, 0.1, 0.2]), max_steps=st.integers(5, 40))
def test_invariants_of_every_step(seed, num_envs, n_agents, density, max_steps):
    """Obs in bounds, inert rows for robots not alive, done flags only on live rows, alive only shrinks
    within an episode, a world resets exactly when its last robot finished."""
    venv = swarmpqa.vector_env(num_envs, n_agents=n_agents, obstacle_density=density, max_steps=max_steps)
    obs, _ = venv.reset(seed=seed)
    rng = np.random.default_rng(seed)
    alive = venv.alive
    assert alive.all()
    for _ in range(2 * max_steps):
        obs, rew, term, trunc, infos = venv.step(rng.integers(6, size=(num_envs, n_agents)))
        acted = infos["alive"]
        np.testing.assert_array_equal(acted, alive)
        assert venv.observation_space.contains(obs)
        assert not (term & trunc).any() and not ((term | trunc) & ~acted).any()
        assert not rew[~acted].any() and not infos["reward_terms"][~acted].any()
        reset = infos["_final_obs"]
        after = venv.alive
        np.testing.assert_array_equal(reset, ~(acted & ~(term | trunc)).any(axis=1))
        assert after[reset].all()
        kept = ~reset
        np.testing.assert_array_equal(after[kept], (acted & ~(term | trunc))[kept])
        assert not obs[kept][~acted[kept]].any()  # robots gone earlier from a running world read zeros
        assert (infos["episode_steps"] <= max_steps).all()
        alive = after


def test_a_reset_rejected_on_a_new_map_names_the_world_and_leaves_it_as_it_was():
    venv = swarmpqa.vector_env(2, n_agents=1, obstacle_density=0.2)
    venv.reset(seed=3)
    before = venv.positions.copy()
    obstacle = venv.batch.worlds[1].obstacles[0]
    starts = np.array([[[300.0, 200.0]], [list(obstacle.center)]])  # world 1's start inside its own obstacle
    with pytest.raises(ValueError, match="world 1"):
        venv.reset(options={"starts": starts, "keep_map": True})
    np.testing.assert_array_equal(venv.positions[1], before[1])  # world 1 untouched
    with pytest.raises(ValueError, match="seed"):
        venv.reset(seed=-1)
    with pytest.raises(ValueError, match="leading axis"):
        venv.reset(options={"starts": np.zeros((1, 2))})


def _task_stream(first: int):
    """A task source handing out seeds first, first + 1, ... (keep the map) and logging who asked."""
    asked: list[tuple[int, int]] = []

    def tasks(world: int):
        asked.append((world, first + len(asked)))
        return asked[-1][1], {"keep_map": True}

    return tasks, asked


@pytest.mark.parametrize("autoreset", [True, False])
def test_a_task_source_feeds_every_seedless_reset_on_the_kept_map(autoreset):
    options = dict(n_agents=3, obstacle_density=0.2, max_steps=25)
    tasks, asked = _task_stream(100)
    venv = swarmpqa.vector_env(2, autoreset=autoreset, tasks=tasks, **options)
    venv.reset(seed=[9, 9])  # both worlds on the map of seed 9: a seeded reset does not ask the source
    assert asked == []
    venv.reset()  # the first tasks: world 0 gets seed 100, world 1 seed 101
    single = swarmpqa.parallel_env(**options)
    single.reset(seed=9)
    obstacles = [o.center for o in single.batch.worlds[0].obstacles]
    rng = np.random.default_rng(1)
    for _ in range(200):
        if not autoreset and not venv.alive.any(axis=1).all():
            venv.reset_worlds(~venv.alive.any(axis=1))
        venv.step(rng.integers(6, size=(2, 3)))
    assert len(asked) > 4 and [w for w, _ in asked[:2]] == [0, 1]
    for w in range(2):  # every world drew several tasks, and every episode stayed on the map of seed 9
        assert [ww for ww, _ in asked].count(w) >= 2
        assert [o.center for o in venv.batch.worlds[w].obstacles] == obstacles


def test_task_source_follows_the_single_env_step_for_step():
    options = dict(n_agents=3, obstacle_density=0.1, max_steps=30)
    tasks, asked = _task_stream(500)
    venv = swarmpqa.vector_env(1, tasks=tasks, **options)
    venv.reset(seed=[4])
    obs, _ = venv.reset()
    env = swarmpqa.parallel_env(**options)
    env.reset(seed=4)
    s_obs, _ = env.reset(seed=500, options={"keep_map": True})
    rng = np.random.default_rng(2)
    for _ in range(120):
        for a, o in s_obs.items():
            np.testing.assert_array_equal(obs[0, env.agent_index[a]], o)
        actions = rng.integers(6, size=(1, 3))
        obs, *_ = venv.step(actions)
        s_obs, *_ = env.step({a: int(actions[0, env.agent_index[a]]) for a in env.agents})
        if not env.agents:
            s_obs, _ = env.reset(seed=asked[-1][1], options={"keep_map": True})
    assert len(asked) > 2


def test_bad_task_sources_are_named():
    with pytest.raises(ValueError, match="tasks must be a callable"):
        swarmpqa.vector_env(1, n_agents=2, tasks=5)
    venv = swarmpqa.vector_env(2, n_agents=2, tasks=lambda w: (-1, {}))
    with pytest.raises(ValueError, match=r"tasks\(0\) must return"):
        venv.reset()
    venv = swarmpqa.vector_env(2, n_agents=2, tasks=lambda w: (3, {"start_distance": -1}))
    with pytest.raises(ValueError, match=r"tasks\(0\).*start_distance"):
        venv.reset()


def test_a_failing_task_source_strands_no_world_and_loses_no_step():
    """The source fails at its first call (an autoreset): that step's outputs are returned, the next step
    raises before the physics moves (every world as it was, against a twin that never stepped it), and
    reset_worlds brings the stranded worlds back."""
    calls = []

    def tasks(w):
        calls.append(w)
        return ("bad", None) if len(calls) == 1 else (7 + len(calls), {"keep_map": True})

    venv = swarmpqa.vector_env(2, n_agents=2, max_steps=5, tasks=tasks)
    venv.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(5):
        out = venv.step(rng.integers(6, size=(2, 2)))
    assert "reset_error" in out[4] and "tasks(0) must return" in out[4]["reset_error"]
    assert out[0].shape == (2, 2, venv.obs_layout.size) and out[3].any()  # the step's outputs are there
    before = (venv.positions.copy(), venv.batch.num_steps.copy(), venv.alive)
    for _ in range(2):
        with pytest.raises(ValueError, match=r"worlds \[0, 1\] finished but their autoreset failed"):
            venv.step(np.zeros((2, 2), np.int64))
        assert np.array_equal(venv.positions, before[0]) and np.array_equal(venv.batch.num_steps, before[1])
        assert np.array_equal(venv.alive, before[2])
    venv.reset_worlds([0, 1], seed=[1, 2])
    assert venv.alive.all() and "reset_error" not in venv.step(np.zeros((2, 2), np.int64))[4]


def test_empty_resets_and_oversized_batches_are_clear():
    venv = swarmpqa.vector_env(2, n_agents=2)
    with pytest.raises(RuntimeError, match="call reset"):
        venv.reset_worlds([])
    obs, _ = venv.reset(seed=0)
    again, infos = venv.reset_worlds([])
    assert np.array_equal(obs, again) and not infos["alive"].any()
    for args, match in (((2**63, 1), "num_envs must be an int in"), ((10**9, 2), "num_envs must be an int in"),
                        ((60_000, 32), "num_envs x n_agents must be"), ((0, 2), "num_envs")):
        with pytest.raises(ValueError, match=match):
            swarmpqa.vector_env(*args)
