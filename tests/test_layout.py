"""The named observation layout."""

import numpy as np
import pytest

from swarmpqa.config import config_from_kwargs
from swarmpqa.layout import ObsLayout


def test_slices_tile_the_vector():
    lay = ObsLayout.from_config(config_from_kwargs(k_neighbors=3, n_rays=5))
    sl = list(lay.slices.values())
    assert sl[0].start == 0 and sl[-1].stop == lay.size
    assert all(a.stop == b.start for a, b in zip(sl, sl[1:]))
    assert lay.size == 5 + 5 + 2 + 1 + 3 + 12 + 3


def test_split_views_and_bounds():
    lay = ObsLayout.from_config(config_from_kwargs())
    obs = np.arange(lay.size, dtype=np.float32)
    parts = lay.split(obs)
    assert parts["ranges"].tolist() == list(range(7))
    assert parts["neighbors"].shape == (4, 4)
    lo, hi = lay.bounds()
    assert (lo < hi).all() and lo.shape == (lay.size,)
    with pytest.raises(ValueError, match="width"):
        lay.split(np.zeros(lay.size + 1))


def test_front_rays_follow_the_sensor_layout():
    front = ObsLayout.from_config(config_from_kwargs())
    assert front.front_rays == tuple(range(7)) and front.ray_angles == config_from_kwargs().sensors.ray_angles
    paper = ObsLayout.from_config(config_from_kwargs(sensor_layout="paper"))
    assert paper.front_rays == (1, 2, 3, 4, 5) and paper.n_rays == 7
    assert paper.size == front.size  # the same observation width, the rays just point elsewhere
    obs = np.arange(paper.size, dtype=np.float32)
    assert paper.split(obs)["ranges"][..., list(paper.front_rays)].tolist() == [1, 2, 3, 4, 5]
