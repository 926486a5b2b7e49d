"""A run directory cut at one of its checkpoints: the start of a paired experiment.

Why: one seed's learning curve is chaotic — a small change anywhere sends the run elsewhere — so a lever tried on
a new run from scratch is compared with a control that diverged from it on the first episode. Two branches of one
run, cut at the same checkpoint and resumed with ``--lockstep true`` (one with the lever, one without), start from
the same learner, the same replay contents and the same replay sampler state; what differs afterwards is the lever
(and the chaos it sets off from there on, which a second pair, from another seed, then measures).

What the branch holds: the checkpoint and every older one, the training episodes the learner had counted when the
checkpoint was written (a prefix of the store: episodes are written in the order they are counted), the evaluation
episodes written among them, the metrics rows up to the checkpoint, config.json, prior.json and the cached
checkpoint evaluations of the checkpoints it keeps. Episode and checkpoint files are hard-linked where the file
system allows (they are never written again once renamed into place, so sharing them is safe; vision runs are
gigabytes), else copied. TensorBoard event files are not carried: metrics.jsonl holds the same history.

A resumed branch is not the continuation the source run took: actors and their envs start again from the run's
seeds on every start, so compare two branches with each other, never a branch with its source.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from pathlib import Path

from wildwalk.errors import WildwalkError

BRANCH_FILE = "branch.json"  # where a branch came from (a branch of a branch lists the whole chain)


def _link_or_copy(src: Path, dst: Path) -> None:
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


def branch_run(source: str | os.PathLike, dest: str | os.PathLike, checkpoint: str | None = None,
               env_steps: int | None = None) -> dict:
    """Make ``dest`` a run directory that holds ``source`` as it was at one checkpoint (by file name, or the last
    one at or before ``env_steps``); returns what it holds. Refuses, before writing anything, a ``dest`` that is
    not empty and a checkpoint that no prefix of the stored episodes adds up to (episodes removed by hand, or a
    store written by another order of counting)."""
    from wildwalk.replay.store import EpisodeStore
    from wildwalk.training.checkpoint import CheckpointDir
    from wildwalk.training.metrics import read_metrics

    src, dst = Path(source), Path(dest)
    if not (src / "config.json").exists():
        raise WildwalkError(f"{src} is not a run directory (no config.json)")
    if dst.exists() and any(dst.iterdir()):
        raise WildwalkError(f"{dst} is not empty: a branch is made into a new directory")
    if (checkpoint is None) == (env_steps is None):
        raise WildwalkError("name a checkpoint or env steps to branch at (one of them)")
    # (path, env steps, SGD steps), oldest first: names count SGD steps, so env steps never decrease along it.
    found = []
    if (src / "checkpoints").is_dir():  # (CheckpointDir would create it: nothing is written into the source)
        ckpt_dir = CheckpointDir(src / "checkpoints", keep=0)
        for path in ckpt_dir.paths():
            counters = ckpt_dir.load(path.name)[0]["counters"]
            found.append((path, int(counters["env_steps"]), int(counters["sgd_steps"])))
    if not found:
        raise WildwalkError(f"{src}/checkpoints holds no checkpoint to branch at")
    if checkpoint is not None:
        match = [f for f in found if f[0].name == Path(checkpoint).name]
        if not match:
            raise WildwalkError(f"no checkpoint {checkpoint!r} in {src}/checkpoints "
                                f"(there are {', '.join(f[0].name for f in found)})")
        chosen = match[0]
    else:
        before = [f for f in found if f[1] <= env_steps]
        if not before:
            raise WildwalkError(f"no checkpoint of {src} at or before {env_steps:,} env steps "
                                f"(the first is at {found[0][1]:,})")
        chosen = before[-1]  # of several at the same env steps (written during owed SGD steps), the last
    name, cut_env, cut_sgd = chosen[0].name, chosen[1], chosen[2]

    # The store's prefix that the checkpoint's env-step count is the sum of.
    headers = list(EpisodeStore(src / "episodes").headers())
    total, keep = 0, 0
    for i, (_, length, info) in enumerate(headers):
        if total == cut_env:
            break
        if not info.get("eval", False):
            total += length
        keep = i + 1
    if total != cut_env:
        raise WildwalkError(f"{name} counts {cut_env:,} env steps, but no prefix of {src}/episodes adds up to "
                            f"that (the training episodes stored sum to {total:,} where they pass it): the store "
                            "does not hold what this checkpoint learned from, so a branch would not start from "
                            "the same replay")
    # Equal sums can hide a missing episode (equal lengths): the metrics name each episode the learner counted.
    metrics = read_metrics(src / "metrics.jsonl")
    counted = {row["episode_id"] for row in metrics
               if row.get("eval") is False and "episode_id" in row and (row.get("env_steps") or 0) <= cut_env}
    training = [info for _, _, info in headers[:keep] if not info.get("eval", False)]
    stored = {info.get("episode_id") for info in training}
    if counted and stored != counted:
        missing = sorted(counted - stored)
        raise WildwalkError(f"{name} counts {cut_env:,} env steps, but no prefix of {src}/episodes adds up to "
                            f"the episodes the learner had counted then ({len(missing)} of them not among the "
                            f"stored ones, e.g. {missing[:1] or sorted(stored - counted)[:1]}): a branch would "
                            "not start from the same replay")

    # Checkpoints up to this one; a resume loads the newest name, which is therefore the chosen one.
    keep_ckpts = [path for path, steps, sgd in found if steps <= cut_env and sgd <= cut_sgd]

    rows = [row for row in metrics if (row.get("env_steps") is None or row["env_steps"] <= cut_env)
            and (row.get("sgd_steps") is None or row["sgd_steps"] <= cut_sgd)]

    (dst / "episodes").mkdir(parents=True, exist_ok=True)
    (dst / "checkpoints").mkdir(exist_ok=True)
    for path, _, _ in headers[:keep]:
        _link_or_copy(path, dst / "episodes" / path.name)
    for path in keep_ckpts:
        _link_or_copy(path, dst / "checkpoints" / path.name)
    for extra in ("config.json", "prior.json"):
        if (src / extra).exists():
            shutil.copy2(src / extra, dst / extra)
    (dst / "metrics.jsonl").write_text("".join(json.dumps(row) + "\n" for row in rows))
    cache_path = src / "checkpoint_evals.json"
    if cache_path.exists():
        kept = {p.name for p in keep_ckpts}
        cache = {key: {n: row for n, row in by_name.items() if n in kept}
                 for key, by_name in json.loads(cache_path.read_text()).items()}
        (dst / "checkpoint_evals.json").write_text(json.dumps(cache, indent=2, sort_keys=True) + "\n")
    parent = json.loads((src / BRANCH_FILE).read_text()) if (src / BRANCH_FILE).exists() else None
    record = {"source": str(src.resolve()), "checkpoint": name, "env_steps": cut_env, "sgd_steps": cut_sgd,
              "episodes": len(training), "eval_episodes": keep - len(training),
              "checkpoints": len(keep_ckpts), "metrics_rows": len(rows),
              "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "parent": parent}
    (dst / BRANCH_FILE).write_text(json.dumps(record, indent=2, sort_keys=True) + "\n")
    return record
