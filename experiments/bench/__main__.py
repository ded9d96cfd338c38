"""``python -m experiments.bench``: the env benchmark (:mod:`experiments.bench.env`)."""

from experiments.bench.env import main

if __name__ == "__main__":
    main()
