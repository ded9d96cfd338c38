"""Tests of policies.qnet (needs torch)."""

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from policies.qnet import QNetwork, pick_device  # noqa: E402


def _net(seed, low=(-1.0, 0.0, -3.0), high=(1.0, 2.0, 3.0)):
    return QNetwork(np.array(low), np.array(high), 4, (8,), torch.Generator().manual_seed(seed))


def test_inputs_are_rescaled_to_unit_range_by_the_bounds():
    net = _net(0)
    low, high = torch.tensor([[-1.0, 0.0, -3.0]]), torch.tensor([[1.0, 2.0, 3.0]])
    assert torch.allclose((low - net.offset) / net.scale, -torch.ones(3))
    assert torch.allclose((high - net.offset) / net.scale, torch.ones(3))
    assert net(torch.zeros(5, 3)).shape == (5, 4)


def test_unbounded_inputs_pass_through():
    net = QNetwork(np.array([-np.inf, 0.0]), np.array([np.inf, 1.0]), 2, (4,), torch.Generator())
    assert net.offset[0] == 0 and net.scale[0] == 1


def test_seeded_init_is_reproducible_and_leaves_the_global_rng_alone():
    state = torch.random.get_rng_state()
    a, b, c = _net(1), _net(1), _net(2)
    assert torch.equal(torch.random.get_rng_state(), state)
    pa, pb, pc = (torch.cat([p.flatten() for p in n.parameters()]) for n in (a, b, c))
    assert torch.equal(pa, pb) and not torch.equal(pa, pc)


def test_pick_device():
    assert pick_device("cpu").type == "cpu"
    assert pick_device("auto").type == ("cuda" if torch.cuda.is_available() else "cpu")
    with pytest.raises(ValueError, match="dqn.device"):
        pick_device("toaster")


@pytest.mark.skipif(torch.cuda.is_available(), reason="a CUDA device is present")
def test_pick_device_refuses_a_device_this_build_lacks():
    with pytest.raises(ValueError, match=r"dqn.device 'cuda:0'.*0 CUDA device"):
        pick_device("cuda:0")
    with pytest.raises(ValueError, match="mappo.device"):
        pick_device("cuda", "mappo.device")
    with pytest.raises(ValueError, match="only cpu, cuda and mps"):
        pick_device("meta")
