"""Pick a run's best policy by evaluation, not by its newest checkpoint.

Why: the checkpoints of one run swing between faster-and-falling and slower-but-steady gaits from one 10k env steps
to the next (docs/learning.md, sessions 3–11), so the newest one is often not the best, and the training reward
cannot tell them apart — only evaluation episodes can. Each checkpoint is evaluated once per (context, episodes,
seed) with :func:`wildwalk.eval.evaluate.evaluate` and the result cached in ``RUN/checkpoint_evals.json``: a run's
checkpoints are re-ranked for free when more of them arrive, and an evaluation (minutes of simulation) is never
repeated. Which checkpoints: every kept one, or — to compare runs and seeds at the same points whatever
checkpoints the clock added — the first past each multiple of ``every`` env steps
(:func:`wildwalk.training.checkpoint.first_past_each_multiple`).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from wildwalk.replay.durable import atomic_write

CACHE_FILE = "checkpoint_evals.json"
NOMINAL = "nominal"
# The walking criterion a chosen policy must meet (the milestones' and the shipped walker's): at most this many falls
# per minute of evaluation episodes.
MAX_FALLS_PER_MIN = 1.0
ROW_FIELDS = ("env_steps", "sgd_steps", "forward_speed_mean", "falls", "falls_per_min", "falls_at_wall",
              "episode_length_mean", "episodes", "wall_contact_fraction", "turn_rate_abs_mean")


def cache_key(context: str, episodes: int, seed: int) -> str:
    """Nominal-court evaluations keep the key the cache has had since it existed ("10@777")."""
    return f"{episodes}@{seed}" if context == NOMINAL else f"{context}/{episodes}@{seed}"


def parse_cache_key(key: str) -> tuple[str, int, int]:
    """(context, episodes, seed) of a :func:`cache_key`."""
    context, _, rest = key.rpartition("/")
    episodes, _, seed = rest.partition("@")
    return context or NOMINAL, int(episodes), int(seed)


def selected_checkpoints(run_dir: Path, every: int = 0) -> list[str]:
    """The checkpoint file names to evaluate: every kept one (``every`` 0) or the first past each multiple."""
    from wildwalk.training.checkpoint import CheckpointDir, checkpoint_env_steps, first_past_each_multiple

    folder = Path(run_dir) / "checkpoints"
    if every > 0:
        found = checkpoint_env_steps(folder)
        return [name for _, name in first_past_each_multiple(found, every, found[-1][0] if found else 0)]
    return [p.name for p in CheckpointDir(folder, keep=0).paths()] if folder.is_dir() else []


def evaluate_checkpoints(run_dir: Path, episodes: int, seed: int, every: int = 0, context: str = NOMINAL,
                         on_result: Callable[[str, dict], None] | None = None,
                         names: list[str] | None = None) -> list[dict]:
    """Rows {"checkpoint", env_steps, sgd_steps, forward_speed_mean, falls, falls_per_min, ...} of the selected
    checkpoints (``names``, or by ``every``), by env steps; those not in the cache are evaluated now (``on_result``
    hears of each) and cached one by one, so an interrupted selection keeps what it measured. Cached rows of other
    checkpoints stay in the file but are not returned: a row outside the selection never decides anything."""
    from wildwalk.eval.evaluate import evaluate

    run_dir = Path(run_dir)
    key = cache_key(context, episodes, seed)
    done = _read_cache(run_dir).get(key, {})
    names = selected_checkpoints(run_dir, every) if names is None else list(names)
    for name in names:
        if name in done:
            continue
        summary = evaluate(run_dir, context, episodes, seed, checkpoint=name)
        row = {k: summary.get(k) for k in ROW_FIELDS if k != "falls_per_min"}
        row["falls_per_min"] = summary.get("falls_per_minute")  # the court's; other envs have none
        done = _store_row(run_dir, key, name, row)
        if on_result is not None:
            on_result(name, row)
    rows = [{"checkpoint": name, **done[name]} for name in names if name in done]
    return sorted(rows, key=lambda r: r["env_steps"] or 0)


def cached_rows(run_dir: Path, context: str, episodes: int, seed: int) -> dict[str, dict]:
    """The rows cached for one context, episodes and seed, by checkpoint name (nothing is evaluated)."""
    return _read_cache(Path(run_dir)).get(cache_key(context, episodes, seed), {})


def _read_cache(run_dir: Path) -> dict:
    path = run_dir / CACHE_FILE
    return json.loads(path.read_text()) if path.exists() else {}


def _store_row(run_dir: Path, key: str, name: str, row: dict) -> dict:
    """Add one row to the cache file and return the rows now cached under ``key``. The file is read again under an
    exclusive lock first: several evaluations of one run may go on at once (a report beside an evaluation loop, or
    another context's selection), and writing back what this process read at its start would drop their rows."""
    import fcntl

    with open(run_dir / (CACHE_FILE + ".lock"), "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        cache = _read_cache(run_dir)
        cache.setdefault(key, {})[name] = row
        atomic_write(run_dir / CACHE_FILE, (json.dumps(cache, indent=2, sort_keys=True) + "\n").encode())
    return cache[key]


def best_checkpoint(rows: list[dict], max_falls_per_min: float = MAX_FALLS_PER_MIN) -> dict | None:
    """The fastest row that falls at most ``max_falls_per_min`` (ties: the earlier); None if none does."""
    steady = [r for r in rows if (r.get("falls_per_min") or 0.0) <= max_falls_per_min]
    return max(steady, key=lambda r: ((r.get("forward_speed_mean") or 0.0), -(r.get("env_steps") or 0)), default=None)


def first_meeting(rows: list[dict], speed: float, max_falls_per_min: float = MAX_FALLS_PER_MIN) -> dict | None:
    """The earliest row walking at least ``speed`` m/s at most ``max_falls_per_min``: a milestone."""
    return next((r for r in rows if (r.get("forward_speed_mean") or 0.0) >= speed
                 and (r.get("falls_per_min") or 0.0) <= max_falls_per_min), None)
