"""``train.init_from`` (``--init-from RUN``): start this run's networks from another run's checkpoint (fine-tuning).

Why kept apart from ``--resume``: a resumed run *is* the earlier run — same directory, its episodes, counters and
checkpoints continue. A run started from another's weights is a new run: its own directory, episodes and step
counts from zero, only the starting point of its learner (parameters, target networks, duals, optimiser moments)
taken over. Its episodes replay nothing of the other run unless ``--prior-episodes`` says so too. Once it has a
checkpoint of its own, ``--resume`` continues from that and the source run is no longer read.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from wildwalk.errors import WildwalkError
from wildwalk.training.checkpoint import CheckpointDir


def find_checkpoint(source: str) -> tuple[dict[str, Any], Path]:
    """The checkpoint ``source`` names — a checkpoint file, a run directory (its newest readable checkpoint) or a
    ``checkpoints/`` directory — loaded; or a :class:`WildwalkError` saying what is missing."""
    path = Path(source).expanduser()
    if path.is_file():
        return CheckpointDir(path.parent).load(path)
    directory = path / "checkpoints" if (path / "checkpoints").is_dir() else path
    if not directory.is_dir():
        raise WildwalkError(f"--init-from {source}: no such run directory or checkpoint file")
    checkpoints = CheckpointDir(directory)  # an existing directory: nothing is created
    found = checkpoints.load_latest()
    if found is None:
        what = "every checkpoint there is unreadable" if checkpoints.paths() else "it holds no checkpoint"
        raise WildwalkError(f"--init-from {source}: {what} ({directory}); the networks of a run are in "
                            "RUN/checkpoints/ckpt-*.msgpack")
    return found


def init_learner(learner, source: str) -> dict[str, Any]:
    """Start ``learner`` from ``source``'s checkpoint; return what was used (for ``RUN/prior.json``)."""
    state, path = find_checkpoint(source)
    try:
        learner.start_from(state["learner"])
    except (ValueError, KeyError, TypeError) as exc:
        raise WildwalkError(f"--init-from: checkpoint {path} does not fit this run's networks (another agent, "
                            f"task.history_length or dmpo network sizes?): {exc}") from exc
    counters = state.get("counters", {}) if isinstance(state.get("counters"), dict) else {}
    return {"checkpoint": str(path.resolve()), "source_env_steps": counters.get("env_steps"),
            "source_sgd_steps": counters.get("sgd_steps")}
