"""The crowd study: every robot a layered-Q learner, every other robot a moving obstacle to it.

    python -m experiments.crowd --agents 8                      # the default study (minutes on 2 cores)
    python -m experiments.crowd --agents 1,2,4,8,16,32          # congestion sweep
    python -m experiments.crowd --policy layered,mappo,sb3_ppo,dqn   # deep MARL trained in every run too

Modules, in the order the data flows through them (each imports only modules before it):
:mod:`~experiments.crowd.spec` (what a run is, its env and seeds), :mod:`~experiments.crowd.args` (the
command line and the list of specs it means), :mod:`~experiments.crowd.evaluation` (the greedy
evaluation on the held-out tasks), :mod:`~experiments.crowd.trained` (one run of a deep policy trained in
agent-steps on the batched env), :mod:`~experiments.crowd.run` (one run: train, evaluate, tidy rows),
:mod:`~experiments.crowd.metrics` (the metrics vocabulary), :mod:`~experiments.crowd.tables` (per-seed
metrics, intervals, tests), :mod:`~experiments.crowd.figures`, :mod:`~experiments.crowd.summary` (the prose),
:mod:`~experiments.crowd.report` (writes it all) and ``__main__``.
"""
