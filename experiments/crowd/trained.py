"""One run of a policy trained in agent-steps (:func:`~experiments.crowd.spec.trained_policies`) inside the study.

The policy trains through :func:`policies.training.train` on ``spec.train_worlds`` worlds of the batched
env (:func:`swarmpqa.vector_env`), every one of them on the run's map: each world episode is one
training period and takes the next task of the run's stream (:func:`~experiments.crowd.spec.training_tasks`:
the layered learner's periods' tasks, in the same order, and on from there), so the extra worlds add
experience of the same tasks rather than other maps. The greedy evaluation is the layered learner's
(:func:`experiments.crowd.evaluation.evaluate`: a snapshot of the weights flies the same held-out tasks on the
single env), at the first report at or after each point of ``spec.eval_points()`` (agent-steps); a
report that passes several points at once is evaluated once and counted at each. The final policy is
saved under ``<out>/checkpoints/<run key>/`` for ``--policy NAME:PATH``. With ``spec.mask`` the evaluations fly
the snapshot behind that mask (:class:`swarmpqa.masks.Masked`); training is unmasked.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from experiments.crowd.evaluation import evaluate, replay, task_id
from experiments.crowd.spec import CrowdSpec, env_options, make_env, run_seeds, trainer_options, training_tasks
from experiments.files import atomic_write_json
from experiments.runner import run_key
from policies.training import Progress, Snapshot, train
from swarmpqa.masks import Masked
from swarmpqa.policy import policy_entry
from swarmpqa.vector import vector_env


def checkpoint_dir(out_dir: str | Path, spec: CrowdSpec) -> Path:
    """Where the run of ``spec`` saves its final policy under the run directory ``out_dir``."""
    return Path(out_dir) / "checkpoints" / run_key(spec)


def _eval_task(env: Any, seed: int) -> tuple[Any, Any]:
    """Starts and goals of the evaluation task ``seed`` on the run's (kept) map."""
    env.reset(seed=seed, options={"keep_map": True})
    return env.positions.copy(), env.goals.copy()


def run_trained(spec: CrowdSpec, out_dir: str | Path | None = None) -> dict[str, Any]:
    """Train ``spec.policy`` for ``spec.train_steps`` agent-steps, evaluating it at ``spec.eval_points()``;
    the same tables as :func:`experiments.crowd.run.run_crowd` (training rows: one per finished robot
    period, from the batched env, without the single env's shortest-path metrics)."""
    seeds = run_seeds(spec)
    env = make_env(spec)
    env.reset(seed=seeds["map"])
    tasks = training_tasks(spec)

    def next_task(world: int) -> tuple[int, dict[str, Any]]:
        return next(tasks), {"keep_map": True}

    autoreset = policy_entry(spec.policy).autoreset  # what the policy's trainer expects
    venv = vector_env(spec.train_worlds, autoreset=autoreset, tasks=next_task, **env_options(spec))
    venv.reset(seed=[seeds["map"]] * spec.train_worlds)  # every world on the run's map (its tasks come next)

    points = spec.eval_points()
    robots, teams, progress = [], [], []
    state: dict[str, Any] = {"next": 0, "replay": None}

    def on_report(at: Progress, snapshot: Snapshot) -> None:
        due = [k for k in range(state["next"], len(points)) if at.agent_steps >= points[k]]
        if not due:
            return
        last = due[-1] == len(points) - 1
        policy = snapshot(env)
        if spec.mask:  # a deployment shield: the trainer trained it bare
            policy = Masked(policy, env, spec.mask)
        head = {"period": at.periods, "agent_steps": at.agent_steps}
        r, t, eps = evaluate(env, policy, seeds, head, record=spec.record and last, copy=False)
        for k in due:
            robots.extend({**row, "point": k} for row in r)
            teams.extend({**row, "point": k} for row in t)
            progress.append({"point": k, **head, "train_seconds": at.seconds})
        if last and eps[0].positions is not None:
            state["replay"] = replay(eps[0], seeds)
        state["next"] = due[-1] + 1

    result = train(spec.policy, venv, seeds["learner"], spec.train_steps, on_report, **trainer_options(spec))
    robots += [{"phase": "train", **row, "episode": row["period"]} for row in result.finished]
    trained_on = {task_id(s, g) for s, g in result.tasks}
    eval_tasks = [task_id(*_eval_task(env, s)) for s in seeds["eval"]]
    out: dict[str, Any] = {"tables": {"robots": robots, "teams": teams, "progress": progress},
                           "replay": state["replay"],
                           "heldout": {"eval_tasks": len(eval_tasks),
                                       "seen_in_training": sum(t in trained_on for t in eval_tasks)},
                           "training": {"agent_steps": result.progress.agent_steps,
                                        "periods": result.progress.periods, "updates": result.progress.updates}}
    if out_dir is not None:
        folder = checkpoint_dir(out_dir, spec)
        result.snapshot(env).save(folder)
        atomic_write_json(folder / TRAINED_ON, {k: getattr(spec, k) for k in TRAINED_ON_FIELDS})
        out["checkpoint"] = str(folder.relative_to(Path(out_dir)))
    return out


TRAINED_ON = "trained_on.json"  # beside a study's checkpoint: the setting and budget it was trained on
TRAINED_ON_FIELDS = ("policy", "scenario", "density", "n_agents", "max_steps", "seed", "train_steps", "train_worlds")


def trained_on(folder: str | Path) -> dict[str, Any] | None:
    """What a checkpoint folder saved by the study was trained on (``None`` when it does not say)."""
    import json

    try:
        got = json.loads((Path(folder) / TRAINED_ON).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return got if isinstance(got, dict) else None
