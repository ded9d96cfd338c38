"""Tests of experiments.collector: the collector's thresholds inside a study's block, and restored after."""

from __future__ import annotations

import gc

import pytest

from experiments.collector import few_collections


def test_the_young_threshold_is_raised_inside_and_restored_after_even_on_an_error():
    before = gc.get_threshold()
    with few_collections(young=40_000):
        inside = gc.get_threshold()
        assert inside == (max(40_000, before[0]), *before[1:])
    assert gc.get_threshold() == before
    with pytest.raises(RuntimeError, match="boom"), few_collections():
        raise RuntimeError("boom")
    assert gc.get_threshold() == before


def test_a_higher_threshold_already_set_is_kept_and_cycles_are_still_collected():
    before = gc.get_threshold()
    try:
        gc.set_threshold(90_000, *before[1:])
        with few_collections(young=50_000):
            assert gc.get_threshold()[0] == 90_000
            with few_collections():  # nested: the outer block's setting stays
                assert gc.get_threshold()[0] == 90_000

            class Node:
                pass

            a, b = Node(), Node()
            a.other, b.other = b, a
            del a, b
            assert gc.collect() >= 2  # an explicit collection still finds the cycle
    finally:
        gc.set_threshold(*before)
