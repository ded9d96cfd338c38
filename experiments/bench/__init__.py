"""Benchmarks: scripts that print figures, run by hand and recorded in ``BENCHMARKS.md`` with their command.

======================================= ==========================================================================
command                                 what it measures
======================================= ==========================================================================
``python -m experiments.bench``         the env's agent-steps/s against MPE2 ``simple_spread`` (:mod:`.env`)
``python -m experiments.bench.vector``  the batched env against VMAS; MAPPO frames/s on it
``python -m experiments.bench.floors``  chipmunk's steps and the sonar alone beside the batched step and VMAS
``python -m experiments.bench.learner`` the layered learner's select + update beside the env step
``python -m experiments.bench.flights`` the learners' share of the batched study's step
``python -m experiments.bench.trainers`` the deep trainers' agent-steps/s by worlds per collection
``python -m experiments.bench.memory``  RSS growth per 100k agent-steps and per 1,000 resets
``python -m experiments.bench.report``  how long a run directory's report takes to build
======================================= ==========================================================================

No benchmark is a test: the suite smoke-runs each at a tiny budget and checks what it prints, never a time.
"""
