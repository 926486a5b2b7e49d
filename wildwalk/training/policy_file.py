"""A trained policy on its own: what ``wildwalk export`` writes, what ships in ``wildwalk.pretrained``, and the one
loader ``wildwalk eval`` / ``wildwalk video`` use for either a run's newest checkpoint or such a file.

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


def export_policy(run_dir: Path, out_dir: Path, evaluation: dict[str, Any] | None = None) -> dict[str, Any]:
    """Write the acting part of ``run_dir``'s newest checkpoint, and its config, to ``out_dir``."""
    from wildwalk.config import RunConfig
    from wildwalk.training.inline import build_agent, build_env, load_learner_state

    run_dir, out_dir = Path(run_dir), Path(out_dir)
    config_path = run_dir / "config.json"
    if not config_path.exists():
        raise WildwalkError(f"{config_path} does not exist (is {run_dir} a run directory?)")
    found = CheckpointDir(run_dir / "checkpoints").load_latest()
    if found is None:
        raise WildwalkError(f"{run_dir / 'checkpoints'} holds no readable checkpoint to export")
    state, ckpt = found
    config = RunConfig.load(config_path)
    env = build_env(config, seed=0)
    try:
        agent = build_agent(config, env)
        load_learner_state(agent.learner, state, ckpt)
        _, params = agent.learner.get_weights()
    finally:
        env.close()
    counters = {k: int(v) for k, v in state["counters"].items()}
    source = {"run_dir": str(run_dir.resolve()), "checkpoint": ckpt.name}
    out_dir.mkdir(parents=True, exist_ok=True)
    atomic_write(out_dir / POLICY_FILE, serialization.msgpack_serialize(
        {"actor_params": jax.tree.map(np.asarray, params), "counters": counters, "source": source}))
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


def _check_same_shapes(reference: Any, loaded: Any, path: Path) -> Any:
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


def load_latest_policy(run_dir: Path, config, env):
    """The acting policy of a run: its newest readable checkpoint, else its exported ``policy.msgpack``.

    Returns (policy, counters {"env_steps", "sgd_steps", ...}, the file it came from). A run with neither is a
    clear error naming both places."""
    from wildwalk.agents.dmpo.acting import DMPOPolicy
    from wildwalk.training.inline import build_agent, load_learner_state

    run_dir = Path(run_dir)
    agent = build_agent(config, env)
    found = CheckpointDir(run_dir / "checkpoints").load_latest() if (run_dir / "checkpoints").is_dir() else None
    if found is not None:
        state, path = found
        load_learner_state(agent.learner, state, path)
        return agent.make_policy(), {k: int(v) for k, v in state["counters"].items()}, path
    path = run_dir / POLICY_FILE
    if not path.exists():
        raise WildwalkError(f"{run_dir} has no readable checkpoint in checkpoints/ and no {POLICY_FILE}")
    data = _read_policy_file(path)
    _, reference = agent.learner.get_weights()
    params = _check_same_shapes(reference, data["actor_params"], path)
    n = agent.networks
    counters = {k: int(v) for k, v in data.get("counters", {}).items()}
    return DMPOPolicy(n.spec, n.encoder, n.policy, counters.get("sgd_steps", 0), params), counters, path
