"""Episodes of earlier runs as a second, read-only replay: every episode collected counts again.

On a real robot data is the expensive part, and every episode ever collected is on disk (``RUN/episodes/``, one
file each). ``replay.prior_episodes`` names earlier runs (or their episode directories; any number, simulated or
real robots); their episodes are loaded here into a replay of their own that every batch mixes in at
``replay.prior_fraction`` (:class:`wildwalk.replay.mixed.MixedSampler`, RLPD's symmetric sampling). Nothing is
ever written there, and this run's own ``episodes/`` holds only its own episodes.

What is loaded: each source's training episodes, newest first, as many as ``replay.prior_capacity_steps`` holds.
Skipped by default: evaluation episodes (``info.eval``: the mean action from teleported random starts, not the
data a training actor collects; ``replay.prior_include_eval`` takes them too) and, always, episodes flagged
``info.invalid`` (a sensor fault ended them and they may hold the non-finite frame that did).

Which episodes fit: the agent's networks take every key of its observation in every batch, so a prior episode must
hold each of those keys with this run's per-step shape and dtype, and the run's action size. Keys the agent does not
take are dropped. So a blind run can learn from the episodes of a vision or pose run (same proprio; frames or true
pose dropped), and runs of any agent on the same court share the proprio; a vision run cannot use blind or pose
episodes (no camera frames: its image encoder needs them in every batch), a pose run cannot use episodes without the
simulator's true pose, and a run with another ``task.history_length`` or camera ``image_size`` cannot use them at
all. A file that does not fit, is damaged or holds out-of-range values stops the run before it trains, with an
error naming the file and the problem (:class:`PriorDataError`): prior data is chosen on purpose, so a silent
partial load would misreport what the run learned from.

Rewards are recomputed for *this* run's task settings (:mod:`wildwalk.task.relabel`): exactly from the reward
inputs episode files keep since they were stored, from the proprio observation (float32) for older files, and on
``gym:`` envs the env's own stored reward. What was used, how much of it and with which reward is written to
``RUN/prior.json`` (one entry per start or resume) and shown in the report.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

from wildwalk.config import RunConfig
from wildwalk.errors import WildwalkError
from wildwalk.replay import ReplayBuffer
from wildwalk.replay.store import decode_episode, episode_files, read_header
from wildwalk.types import Episode

PROVENANCE_FILE = "prior.json"
# Why an observation key may be missing from a prior episode, said in the error.
_MISSING_KEY_HINTS = {
    "pixels": "this run's vision agent needs camera frames in every batch and these episodes have none (a blind or "
              "pose run's); a vision run cannot learn from them, while a blind run can use a vision run's episodes",
    "pose": "the pose agent's true pose (privileged, simulator only) is not in these episodes",
}
_SHAPE_HINTS = {"proprio": " (task.history_length differs?)", "pixels": " (the camera's sim.image_size differs?)"}


class PriorDataError(WildwalkError):
    """Prior episodes this run cannot use; the message names the file or directory and the problem."""


@dataclasses.dataclass(frozen=True)
class PriorSource:
    """One ``replay.prior_episodes`` entry: where its episode files are, and its run's config.json if there is one."""

    given: str
    episodes: Path
    config_path: Path | None


@dataclasses.dataclass
class PriorData:
    """The loaded prior replay and the record of what went into it (``RUN/prior.json``)."""

    replay: ReplayBuffer
    provenance: dict[str, Any]


def absolute_paths(config: RunConfig) -> RunConfig:
    """``config`` with its prior-data and ``init_from`` paths made absolute, so that config.json names the data
    exactly and a resume from another directory (or a Ray worker) finds the same files."""
    r, t = config.replay, config.train
    prior = tuple(str(Path(p).expanduser().resolve()) for p in r.prior_episodes)
    if prior != r.prior_episodes:
        config = config.replace("replay", prior_episodes=prior)
    if t.init_from is not None:
        init = str(Path(t.init_from).expanduser().resolve())
        if init != t.init_from:
            config = config.replace("train", init_from=init)
    return config


def _gone(given: str, resume: bool, problem: str) -> PriorDataError:
    if resume:
        return PriorDataError(
            f"--resume: prior episodes {given} (replay.prior_episodes in config.json): {problem}. This run's own "
            "episodes and checkpoints are intact: restore that directory, or resume without prior data with "
            "--prior-episodes ''")
    return PriorDataError(f"--prior-episodes {given}: {problem}")


def find_sources(config: RunConfig, own_episodes: Path, resume: bool = False) -> list[PriorSource]:
    """Each prior entry resolved to its episode directory: a run directory (its ``episodes/``) or an episode
    directory itself. Cheap (no episode is read): the runner checks this before it writes anything."""
    sources: list[PriorSource] = []
    own = own_episodes.resolve()
    for given in config.replay.prior_episodes:
        path = Path(given).expanduser()
        if not path.is_dir():
            raise _gone(given, resume, "is not a directory" if path.exists() else "does not exist")
        if (path / "episodes").is_dir():
            episodes, config_path = path / "episodes", path / "config.json"
        else:
            episodes, config_path = path, path.parent / "config.json"
        try:
            has_files = bool(episode_files(episodes))
        except OSError as exc:
            raise _gone(given, resume, f"cannot be read ({exc.strerror or exc})") from exc
        if not has_files:
            raise _gone(given, resume, "holds no episode files (ep-*.npz) and no episodes/ directory with any")
        if episodes.resolve() == own:
            raise PriorDataError(f"--prior-episodes {given} is this run's own episodes/: a run's own episodes are "
                                 "its replay already (use --resume to continue a run)")
        if any(s.episodes.resolve() == episodes.resolve() for s in sources):
            raise PriorDataError(f"--prior-episodes {given} is given twice: each episode would be used twice as often")
        sources.append(PriorSource(given, episodes, config_path if config_path.is_file() else None))
    return sources


def _recorded_config(source: PriorSource) -> tuple[dict | None, str | None]:
    """The prior run's config.json as plain JSON (read tolerantly: it may come from an older version), or a note
    saying why there is none."""
    if source.config_path is None:
        return None, "no config.json beside the episodes: the prior run's settings are unknown"
    try:
        data = json.loads(source.config_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        return None, f"{source.config_path} is unreadable ({exc}): the prior run's settings are unknown"
    return (data, None) if isinstance(data, dict) else (None, f"{source.config_path} is not a JSON object")


def _check_settings(source: PriorSource, recorded: dict | None, config: RunConfig) -> dict[str, Any] | None:
    """Refuse a prior run whose episodes another env made or whose measurements this run's reward cannot reuse;
    return the reward settings that differ ({field: [prior, this run]}), or None when they are unknown."""
    from wildwalk.task.config import TaskConfig
    from wildwalk.task.relabel import MEASUREMENT_FIELDS, REWARD_FIELDS

    if recorded is None:
        return None
    env = (recorded.get("train") or {}).get("env", "op3-court")
    if env != config.train.env:
        raise PriorDataError(f"--prior-episodes {source.given}: its episodes come from env {env!r} "
                             f"({source.config_path}); this run trains on {config.train.env!r}")
    if config.train.env != "op3-court":
        return {}
    task, defaults = recorded.get("task") or {}, TaskConfig()
    for name in MEASUREMENT_FIELDS:
        before, now = task.get(name, getattr(defaults, name)), getattr(config.task, name)
        if before != now:
            raise PriorDataError(f"--prior-episodes {source.given}: its episodes were measured with task.{name}="
                                 f"{before!r} ({source.config_path}), this run uses {now!r}: their observations and "
                                 "reward inputs do not mean what this run's do")
    changed = {}
    for name in REWARD_FIELDS:
        before, now = task.get(name, getattr(defaults, name)), getattr(config.task, name)
        if before != now:
            changed[name] = [before, now]
    return changed


def _select(source: PriorSource, budget: int, include_eval: bool, skipped: dict[str, int]) -> tuple[list[Path], int]:
    """The source's usable episode files, newest first, that fit in ``budget`` replay slots; their slot count."""
    chosen, used, full = [], 0, False
    for path in reversed(episode_files(source.episodes)):
        try:
            length, info = read_header(path)
        except Exception as exc:  # noqa: BLE001 — any damage: name the file
            raise PriorDataError(f"prior episode file {path} is unreadable: {type(exc).__name__}: {exc}") from exc
        if info.get("eval", False) and not include_eval:
            skipped["eval"] += 1
        elif info.get("invalid", False):
            skipped["invalid"] += 1
        elif length == 0:
            skipped["empty"] += 1
        elif full or used + length + 1 > budget:
            full = True  # older episodes stay out: the prior replay holds each source's most recent window
            skipped["over_capacity"] += 1
        else:
            chosen.append(path)
            used += length + 1
    return chosen, used


def fit_episode(episode: Episode, spec, path: Path) -> tuple[Episode, list[str]]:
    """The episode reduced to the observation keys this run's agent takes, or a :class:`PriorDataError` naming the
    file and what does not fit; the keys dropped."""
    from wildwalk.distributed.validation import EpisodeRejected

    wanted, have = set(spec.observations), set(episode.observations)
    missing = sorted(wanted - have)
    if missing:
        hints = "; ".join(_MISSING_KEY_HINTS.get(k, f"this run's networks take {k!r}") for k in missing)
        raise PriorDataError(f"prior episode file {path} has observation keys {sorted(have)} and lacks "
                             f"{missing}: {hints}")
    for key, (shape, dtype) in spec.observations.items():
        value = episode.observations[key]
        if tuple(value.shape[1:]) != shape or value.dtype.name != dtype:
            raise PriorDataError(f"prior episode file {path}: observation {key!r} is {tuple(value.shape[1:])} "
                                 f"{value.dtype.name} per step, this run's networks take {shape} {dtype}"
                                 f"{_SHAPE_HINTS.get(key, '')}")
    dropped = sorted(have - wanted)
    fitted = dataclasses.replace(episode, observations={k: episode.observations[k] for k in spec.observations})
    try:
        spec.check(fitted)
    except EpisodeRejected as exc:
        raise PriorDataError(f"prior episode file {path} does not fit this run: {exc}") from None
    return fitted, dropped


def relabelled(episode: Episode, config: RunConfig, path: Path) -> tuple[np.ndarray, str]:
    """The episode's rewards under this run's task, and how they were obtained: ``exact`` (from the stored reward
    inputs), ``proprio`` (reward inputs recomputed from the proprio observation: files from before they were
    stored) or ``stored`` (a ``gym:`` env's own reward, which no task setting changes)."""
    if config.train.env != "op3-court":
        return episode.rewards, "stored"
    from wildwalk.task.relabel import EXTRA_KEY, inputs_from_proprio, missing_for, relabel

    try:
        # Stored inputs from before a later column was stored pay exactly only while the term it feeds is off.
        stored = episode.extras.get(EXTRA_KEY)
        if stored is not None and missing_for(stored, config.task) is None:
            return relabel(stored, config.task), "exact"
        inputs = inputs_from_proprio(episode.observations["proprio"], episode.discounts, config.task.history_length,
                                     clock=config.task.clock_period_s > 0)
        return relabel(inputs, config.task), "proprio"
    except ValueError as exc:
        raise PriorDataError(f"prior episode file {path}: its reward cannot be recomputed: {exc}") from None


def load_prior(config: RunConfig, observation_space: gymnasium.spaces.Dict, action_space: gymnasium.spaces.Box,
               own_episodes: Path, resume: bool = False) -> PriorData | None:
    """The prior replay for ``config`` (None without prior episodes), or a :class:`PriorDataError`."""
    from wildwalk.distributed.validation import EpisodeSpec
    from wildwalk.task.relabel import REWARD_FIELDS

    r, d = config.replay, config.dmpo
    if not r.prior_episodes:
        return None
    sources = find_sources(config, own_episodes, resume)
    # Prior episodes may be longer than this run's episodes (another step limit): n-step replay does not mind.
    spec = EpisodeSpec.from_spaces(observation_space, action_space, max_steps=None)
    budget, plans = r.prior_capacity_steps, []
    for source in sources:
        recorded, note = _recorded_config(source)
        changes = _check_settings(source, recorded, config)
        skipped = {"eval": 0, "invalid": 0, "empty": 0, "over_capacity": 0}
        chosen, used = _select(source, budget, r.prior_include_eval, skipped)
        budget -= used
        plans.append((source, recorded, note, changes, skipped, chosen))
    total_slots = r.prior_capacity_steps - budget
    if total_slots == 0:
        detail = "; ".join(f"{plan[0].given}: {plan[4]}" for plan in plans)  # each source's skipped counts
        raise PriorDataError(f"no prior episode could be used (skipped per source: {detail}); raise "
                             "replay.prior_capacity_steps if they are over capacity")
    replay = ReplayBuffer(max(2, total_slots), n_step=d.n_step, discount=d.discount, seed=config.train.seed + 1)
    entries = []
    for source, recorded, note, changes, skipped, chosen in plans:
        modes = {"exact": 0, "proprio": 0, "stored": 0}
        dropped: set[str] = set()
        steps, stored_sum, paid_sum, max_change = 0, 0.0, 0.0, 0.0
        for path in reversed(chosen):  # collection order
            try:
                episode = decode_episode(path)
            except Exception as exc:  # noqa: BLE001 — any damage: name the file
                raise PriorDataError(f"prior episode file {path} is unreadable: {type(exc).__name__}: {exc}") from exc
            fitted, gone = fit_episode(episode, spec, path)
            rewards, mode = relabelled(fitted, config, path)
            modes[mode] += 1
            dropped.update(gone)
            stored_sum += float(np.sum(fitted.rewards, dtype=np.float64))
            paid_sum += float(np.sum(rewards, dtype=np.float64))
            max_change = max(max_change, float(np.max(np.abs(rewards - fitted.rewards))))
            steps += len(fitted)
            replay.insert(dataclasses.replace(fitted, rewards=rewards, extras={}))
        train = (recorded or {}).get("train") or {}
        entries.append({
            "path": str(source.given), "episodes_dir": str(source.episodes.resolve()),
            "config": str(source.config_path) if source.config_path else None, "note": note,
            "env": train.get("env"), "agent": train.get("agent"),
            "episodes": len(chosen), "steps": steps, "skipped": skipped, "dropped_observation_keys": sorted(dropped),
            "rewards": modes, "reward_changes": changes,
            "reward_per_step_stored": stored_sum / steps if steps else None,
            "reward_per_step_relabelled": paid_sum / steps if steps else None,
            "max_abs_reward_change": max_change,
        })
    provenance = {
        "time": time.strftime("%Y-%m-%d %H:%M:%S"), "resume": bool(resume), "fraction": r.prior_fraction,
        "include_eval": r.prior_include_eval, "capacity_steps": r.prior_capacity_steps,
        "episodes": sum(e["episodes"] for e in entries), "steps": sum(e["steps"] for e in entries),
        "reward": ({name: getattr(config.task, name) for name in REWARD_FIELDS}
                   if config.train.env == "op3-court" else f"{config.train.env}'s own reward"),
        "sources": entries,
    }
    return PriorData(replay, provenance)


def record(run_root: Path, entry: dict[str, Any]) -> Path:
    """Append ``entry`` (one start or resume: its prior data and initial networks) to ``RUN/prior.json``, atomically."""
    from wildwalk.replay.durable import atomic_write

    path = run_root / PROVENANCE_FILE
    loads: list = []
    if path.exists():
        try:
            loads = list(json.loads(path.read_text(encoding="utf-8")).get("loads", []))
        except (OSError, ValueError, AttributeError):
            loads = []  # a damaged record is replaced, never a reason to stop a run
    loads.append(entry)
    atomic_write(path, (json.dumps({"loads": loads}, indent=2, sort_keys=True) + "\n").encode())
    return path


def read_record(run_root: Path) -> list[dict[str, Any]]:
    """The entries of ``RUN/prior.json`` (empty without one): what the report shows."""
    try:
        return list(json.loads((Path(run_root) / PROVENANCE_FILE).read_text(encoding="utf-8")).get("loads", []))
    except (OSError, ValueError, AttributeError):
        return []
