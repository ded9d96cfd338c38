"""What the library examples share: a command line read off their frozen ``Args`` dataclass, and the
greedy evaluation of the trained policy next to the random one, written to ``eval.json`` and printed.

Each example keeps only what is its own: its ``Args`` fields (with their defaults and ``help`` in the
field's metadata), the ``--quick`` values of its smoke test, and how it trains.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, TypeVar

from experiments.cli import checked
from experiments.provenance import PACKAGES, package_versions

A = TypeVar("A")


def parse_args(cls: type[A], argv: list[str] | None, description: str, quick: Mapping[str, Any],
               quick_help: str) -> A:
    """``cls`` (a frozen dataclass) from the command line: one ``--flag`` per field (``max_steps`` ->
    ``--max-steps``; a ``bool`` field is a switch, a ``tuple[int, ...]`` takes one or more ints), its
    default the field's, its help the field's ``metadata["help"]``; ``--quick`` sets the fields in
    ``quick`` (the smoke test). A value the dataclass rejects is a usage error naming the field."""
    p = argparse.ArgumentParser(description=description)
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        flag, kind, helptext = "--" + f.name.replace("_", "-"), hints[f.name], f.metadata.get("help")
        if kind is bool:
            p.add_argument(flag, action="store_true", help=helptext)
        elif typing.get_origin(kind) is tuple:
            p.add_argument(flag, type=typing.get_args(kind)[0], nargs="+", default=list(f.default),
                           help=helptext)
        elif f.default is None:
            p.add_argument(flag, default=None, help=helptext)
        else:
            p.add_argument(flag, type=kind, default=f.default, help=helptext)
    p.add_argument("--quick", action="store_true", help=quick_help)
    ns = vars(p.parse_args(argv))
    if ns.pop("quick"):
        ns.update(quick)
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in ns.items()}
    return checked(p, lambda: cls(**values))


def evaluate(args: Any, out: Path, name: str, policy: Any, env: Any, *, extras: tuple[str, ...],
             trained: dict[str, Any], trained_text: str, registry_name: str) -> dict[str, Any]:
    """Evaluate ``policy`` (saved to ``out/policy``) greedily on ``args.eval_episodes`` seeded maps no
    training saw, beside the random policy; write ``eval.json`` (arguments, package versions including
    ``extras``, ``trained``'s entries, both summaries) and print the comparison."""
    from policies.common import rollout, summarise
    from policies.random import make as make_random

    policy.train(False)
    policy.save(out / "policy")
    seeds = 10_000 + args.seed * 1000  # evaluation maps never seen in training
    result = {
        "args": dataclasses.asdict(args), "provenance": package_versions((*PACKAGES, *extras)), **trained,
        name: summarise(rollout(env, policy, args.eval_episodes, seed=seeds)),
        "random": summarise(rollout(env, make_random(env, seed=args.seed), args.eval_episodes, seed=seeds)),
        "policy_dir": str(out / "policy"),
    }
    (out / "eval.json").write_text(json.dumps(result, indent=1))
    print(f"{trained_text}; greedy evaluation on {args.eval_episodes} maps:")
    for arm in (name, "random"):
        r = result[arm]
        print(f"  {arm:7s} success {r['success']:.2f}  collision {r['collision']:.2f}  timeout "
              f"{r['timeout']:.2f}  return {r['return']:.2f}")
    print(f"policy: {out / 'policy'} (make_policy('{registry_name}', env, path=...)); "
          f"results: {out / 'eval.json'}")
    return result
