"""Library examples: the swarm env trained by other MARL libraries, end to end, run from the repository root.

    python -m examples.sb3_ppo            # Stable-Baselines3 PPO, parameter-shared through SuperSuit
    python -m examples.benchmarl_mappo    # BenchMARL's MAPPO, on the PettingZoo env or the batched one

Each validates every flag before it trains, writes its model and an ``eval.json`` (with package versions)
under ``--out``, and is smoke-tested by the suite (``tests/test_external_sb3.py``,
``tests/test_external_benchmarl.py``).
"""
