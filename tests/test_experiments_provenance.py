"""Tests of experiments.provenance: config.json contents and the reuse/revision note of a summary."""

from __future__ import annotations

import json

import numpy as np

from experiments import provenance


def test_write_config_has_provenance(tmp_path):
    p = provenance.write_config(tmp_path, "toy", {"seeds": 2}, runs=["a"])
    data = json.loads(p.read_text())
    assert data["experiment"] == "toy" and data["args"] == {"seeds": 2} and data["runs"] == ["a"]
    assert data["packages"]["numpy"] == np.__version__ and "commit" in data["git"]


def test_reuse_note_counts_reused_runs_and_names_their_revision():
    recs = [{"key": "a", "provenance": {"git": "abc123"}}, {"key": "b", "provenance": {"git": "abc123"}}]
    assert provenance.code_revisions(recs) == ["abc123"]
    assert provenance.reuse_note(recs, set()) == "All 2 runs ran in this invocation (revision abc123)."
    note = provenance.reuse_note(recs, {"a"})
    assert note.startswith("1 of 2 runs were reused") and "abc123" in note and "Note" not in note
    mixed = recs + [{"key": "c", "provenance": {"git": "def456"}}]
    assert "2 code revisions" in provenance.reuse_note(mixed, {"a", "b"})
