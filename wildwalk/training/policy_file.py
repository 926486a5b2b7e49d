"""A trained policy on its own: what ``wildwalk export`` writes, what ships in ``wildwalk.pretrained``, and the one
reader of a run's trained acting parameters — from its newest checkpoint or from such a file — that
:func:`wildwalk.builders.load_policy` turns into a policy for ``wildwalk eval`` / ``video`` / ``show``.

Why a separate file and not the checkpoint: a full learner checkpoint carries the critic, both target networks and
three Adam states — ten times the acting parameters (4.7 MB against 0.4 MB for the 256-256 blind networks). Acting
needs only the policy network and the image encoder ("encoder", "policy": exactly what the learner hands its
actors), so that is all a policy file holds, next to the run's counters and where it came from. A policy file
cannot resume training; a checkpoint can.

Layout of a policy directory (a run directory that has no ``checkpoints/`` but this file is one too):

    config.json      the run's RunConfig: networks, task and simulator settings the policy was trained with
    policy.msgpack   {"actor_params": {"encoder", "policy"}, "counters": {...}, "source": {...}} (flax msgpack)
    provenance.json  human-readable: source run and checkpoint, env steps, the evaluation it was exported with
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from pathlib import Path
from typing import Any

import jax
import numpy as np
from flax import serialization

from wildwalk.errors import WildwalkError
from wildwalk.replay.durable import atomic_write
from wildwalk.training.checkpoint import CheckpointDir

POLICY_FILE = "policy.msgpack"
PROVENANCE_FILE = "provenance.json"


@dataclasses.dataclass(frozen=True)
class StoredPolicy:
    """A run's acting parameters as read from disk, before they are checked against any networks."""

    params: Any  # {"encoder", "policy"}: nested dicts of numpy arrays
    counters: dict[str, int]  # {"env_steps", "sgd_steps", "episodes"} of the run when it was saved
    path: Path  # the checkpoint or policy file it came from
    version: int  # the policy version actors report: the learner's applied SGD steps


def _checkpoint_policy(run_dir: Path, checkpoint: str | Path | None = None) -> StoredPolicy | None:
    """The acting part of ``run_dir``'s newest readable checkpoint (or of the one named), or None without one."""
    if not (run_dir / "checkpoints").is_dir():
        if checkpoint is not None:
            raise WildwalkError(f"{run_dir} has no checkpoints/ directory to take {checkpoint} from")
        return None
    checkpoints = CheckpointDir(run_dir / "checkpoints", keep=0)
    found = checkpoints.load(checkpoint) if checkpoint is not None else checkpoints.load_latest()
    if found is None:
        return None
    state, path = found
    try:
        learner = state["learner"]
        params = {"encoder": learner["params"]["encoder"], "policy": learner["params"]["policy"]}
        version = int(learner["sgd_steps"])
    except (KeyError, TypeError) as exc:
        raise WildwalkError(f"checkpoint {path} does not match this run's networks "
                            f"(config.json or the code changed?): no {exc}") from exc
    return StoredPolicy(params, {k: int(v) for k, v in state["counters"].items()}, path, version)


def read_latest_policy(run_dir: Path, checkpoint: str | Path | None = None) -> StoredPolicy:
    """A run's newest acting parameters: its newest readable checkpoint, else its exported ``policy.msgpack``;
    or those of the checkpoint named (a file in ``checkpoints/``). A run with neither is a clear error naming both
    places."""
    run_dir = Path(run_dir)
    found = _checkpoint_policy(run_dir, checkpoint)
    if found is not None:
        return found
    path = run_dir / POLICY_FILE
    if not path.exists():
        raise WildwalkError(f"{run_dir} has no readable checkpoint in checkpoints/ and no {POLICY_FILE}")
    data = _read_policy_file(path)
    counters = {k: int(v) for k, v in data.get("counters", {}).items()}
    return StoredPolicy(data["actor_params"], counters, path, counters.get("sgd_steps", 0))


def export_policy(run_dir: Path, out_dir: Path, evaluation: dict[str, Any] | None = None,
                  checkpoint: str | None = None) -> dict[str, Any]:
    """Write the acting part of ``run_dir``'s newest checkpoint (or of ``checkpoint``, a file of its
    checkpoints/), and its config, to ``out_dir``. An ``evaluation`` that names another checkpoint is refused:
    provenance must describe the parameters it ships with.

    The parameters are copied as the checkpoint holds them; whether they fit the networks of ``config.json`` is
    checked where a policy is built from them (:func:`wildwalk.builders.load_policy`), so export needs neither
    the simulator nor JAX's networks."""
    from wildwalk.config import RunConfig

    run_dir, out_dir = Path(run_dir), Path(out_dir)
    config_path = run_dir / "config.json"
    if not config_path.exists():
        raise WildwalkError(f"{config_path} does not exist (is {run_dir} a run directory?)")
    found = _checkpoint_policy(run_dir, checkpoint)
    if found is None:
        raise WildwalkError(f"{run_dir / 'checkpoints'} holds no readable checkpoint to export")
    evaluated = (evaluation or {}).get("checkpoint")
    if evaluated is not None and evaluated != found.path.name:
        raise WildwalkError(f"the evaluation is of {evaluated}, not of {found.path.name}, the checkpoint exported "
                            "(pass --checkpoint to export the one evaluated)")
    config = RunConfig.load(config_path)
    counters = found.counters
    source = {"run_dir": str(run_dir.resolve()), "checkpoint": found.path.name}
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write(out_dir / POLICY_FILE, serialization.msgpack_serialize(
        {"actor_params": jax.tree.map(np.asarray, found.params), "counters": counters, "source": source}))
    if out_dir.resolve() != run_dir.resolve():
        shutil.copyfile(config_path, out_dir / "config.json")
    provenance = {"source": source, "counters": counters, "agent": config.train.agent, "env": config.train.env,
                  "evaluation": evaluation}
    (out_dir / PROVENANCE_FILE).write_text(json.dumps(provenance, indent=2, sort_keys=True) + "\n")
    return {"out_dir": str(out_dir), "bytes": (out_dir / POLICY_FILE).stat().st_size, **provenance}


def _read_policy_file(path: Path) -> dict[str, Any]:
    try:
        data = serialization.msgpack_restore(path.read_bytes())
    except Exception as exc:  # noqa: BLE001 — any damage is the same clear error
        raise WildwalkError(f"{path} is not a readable policy file: {type(exc).__name__}: {exc}") from exc
    if not isinstance(data, dict) or "actor_params" not in data:
        raise WildwalkError(f"{path} is not a policy file (no actor_params)")
    return data


def restore_like(reference: Any, loaded: Any, path: Path) -> Any:
    """``loaded`` (nested dicts from a file) in the structure of ``reference`` (arrays or shape structs), or a
    clear error naming ``path`` when the tree or any shape differs — a file of other networks never acts."""
    try:
        restored = serialization.from_state_dict(reference, loaded)
    except (ValueError, KeyError, TypeError) as exc:
        raise WildwalkError(f"{path} does not match this run's networks (config.json or the code changed?): "
                            f"{exc}") from exc
    for ref, new in zip(jax.tree.leaves(reference), jax.tree.leaves(restored), strict=True):
        if np.shape(ref) != np.shape(new):
            raise WildwalkError(f"{path} does not match this run's networks: a parameter of shape "
                                f"{np.shape(new)} where the networks have {np.shape(ref)}")
    return restored
