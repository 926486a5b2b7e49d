"""Joint health of every robot of a run, from ``RUN/episodes/`` (``wildwalk health``, the report's section).

Which robot an episode is from is what its info records: ``robot`` (set by the gateway from the robot's token),
else the location and actor index of a local actor thread (``lab/actor-0``). Evaluation episodes (the learner's
own held-out simulated robot) and invalid ones (a sensor fault) are left out, as are episodes of envs without a
Table 1 ``proprio`` observation. Only ``obs.proprio`` and ``info`` are read from each file, never the images.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from wildwalk.health.assess import TOLERANCES, Flag, Tolerance, Window, assess, trend, window
from wildwalk.health.servo import METRICS, ServoStats
from wildwalk.health.signals import JointSignals, from_proprio
from wildwalk.robot.base import JOINT_NAMES

BLOCK_STEPS = 1000  # steps pooled into one estimate: 50 s of a robot's time at 20 Hz
WINDOW = 5  # blocks in the current and in the baseline window
HEALTH_FILE = "health.json"


def robot_name(info: dict) -> str:
    """The robot an episode came from, as its info records it."""
    if info.get("robot"):
        return str(info["robot"])
    return f"{info.get('location') or 'sim'}/actor-{info.get('actor')}"


def usable(info: dict) -> bool:
    return not info.get("eval", False) and not info.get("invalid", False)


@dataclasses.dataclass
class Block:
    """Consecutive episodes of one robot pooled into one estimate."""

    stats: ServoStats
    estimates: dict[str, np.ndarray]
    start: float  # wall time (s) of its first episode's start
    end: float
    episodes: int
    steps: int  # episode steps (the servo fits use all but the first two of each episode)

    def as_dict(self) -> dict:
        return {"start": self.start, "end": self.end, "episodes": self.episodes, "steps": self.steps,
                "estimates": {k: _list(v) for k, v in self.estimates.items()}}


class BlockBuilder:
    """Adds one robot's episodes up into blocks of at least ``block_steps`` steps."""

    def __init__(self, block_steps: int = BLOCK_STEPS):
        self.block_steps = int(block_steps)
        self._stats, self._episodes, self._steps, self._start, self._end = ServoStats(), 0, 0, math.nan, math.nan

    def add(self, signals: JointSignals, info: dict) -> Block | None:
        """Add an episode; the finished block when this one completed it, else None."""
        self._stats.add(signals)
        if self._episodes == 0:
            self._start = float(info.get("wall_time_start", math.nan))
        self._end = float(info.get("wall_time_end", math.nan))
        self._episodes += 1
        self._steps += len(signals)
        if self._steps >= self.block_steps:
            return self.flush()
        return None

    def flush(self) -> Block | None:
        """The block so far (None if empty), and start a new one."""
        if self._episodes == 0:
            return None
        stats = self._stats
        block = Block(stats, stats.estimates(), self._start, self._end, self._episodes, self._steps)
        self._stats, self._episodes, self._steps = ServoStats(), 0, 0
        return block


def read_episode(path: str | Path) -> tuple[dict, JointSignals | None]:
    """(info, signals) of one episode file, reading only ``info`` and ``obs.proprio``; signals None when the
    episode has no Table 1 proprio observation."""
    with np.load(path, allow_pickle=False) as z:
        info = json.loads(z["info"].tobytes().decode())
        if "obs.proprio" not in z.files:
            return info, None
        proprio = z["obs.proprio"]
    try:
        return info, from_proprio(proprio)
    except ValueError:
        return info, None


def run_episodes(run_dir: str | Path) -> Iterator[tuple[dict, JointSignals]]:
    """(info, signals) of every usable episode of a run, in collection order; unreadable files are skipped."""
    import warnings

    from wildwalk.replay import CorruptEpisodeWarning, EpisodeStore

    directory = Path(run_dir) / "episodes"
    if not directory.is_dir():
        return
    for path in EpisodeStore(directory).paths():
        try:
            info, signals = read_episode(path)
        except Exception as exc:  # noqa: BLE001 — a damaged file costs only itself
            warnings.warn(f"skipping unreadable episode file {path}: {exc}", CorruptEpisodeWarning, stacklevel=2)
            continue
        if signals is not None and usable(info):
            yield info, signals


@dataclasses.dataclass
class RobotHealth:
    robot: str
    blocks: list[Block]
    current: Window
    baseline: Window | None
    trend_per_hour: dict[str, np.ndarray]  # metric -> (20,) slope of the block estimates per hour of wall time

    @property
    def steps(self) -> int:
        return sum(b.steps for b in self.blocks)


@dataclasses.dataclass
class HealthReport:
    robots: dict[str, RobotHealth]
    flags: list[Flag]
    block_steps: int
    window: int
    tolerances: dict[str, Tolerance]

    def flagged(self, robot: str | None = None) -> set[tuple[str, str]]:
        """{(robot, joint)} flagged (by any metric, against anything), optionally for one robot."""
        return {(f.robot, f.joint) for f in self.flags if robot is None or f.robot == robot}

    def as_dict(self) -> dict[str, Any]:
        return {
            "block_steps": self.block_steps,
            "window": self.window,
            "joints": list(JOINT_NAMES),
            "metrics": list(METRICS),
            "tolerances": {k: dataclasses.asdict(v) for k, v in self.tolerances.items()},
            "flags": [f.as_dict() for f in self.flags],
            "robots": {
                name: {
                    "steps": r.steps,
                    "blocks": [b.as_dict() for b in r.blocks],
                    "current": {"value": {k: _list(v) for k, v in r.current.value.items()},
                                "se": {k: _list(v) for k, v in r.current.se.items()},
                                "blocks": r.current.blocks},
                    "baseline": None if r.baseline is None else {
                        "value": {k: _list(v) for k, v in r.baseline.value.items()}, "blocks": r.baseline.blocks},
                    "trend_per_hour": {k: _list(v) for k, v in r.trend_per_hour.items()},
                }
                for name, r in self.robots.items()
            },
        }

    def save(self, path: str | Path) -> Path:
        from wildwalk.replay.durable import atomic_write

        path = Path(path)
        atomic_write(path, json.dumps(self.as_dict(), indent=1, sort_keys=True).encode())
        return path


def _window(blocks: list[Block]) -> Window:
    return window([b.stats for b in blocks], [b.estimates for b in blocks])


def _list(values: np.ndarray) -> list[float | None]:
    return [None if not np.isfinite(v) else float(v) for v in np.asarray(values, dtype=np.float64)]


def assess_episodes(episodes: Iterable[tuple[dict, JointSignals]], block_steps: int = BLOCK_STEPS,
                    window_blocks: int = WINDOW, tolerances: dict[str, Tolerance] = TOLERANCES) -> HealthReport:
    """The health of every robot in ``episodes`` ((info, signals) pairs, in collection order)."""
    builders: dict[str, BlockBuilder] = {}
    blocks: dict[str, list[Block]] = {}
    for info, signals in episodes:
        name = robot_name(info)
        builder = builders.setdefault(name, BlockBuilder(block_steps))
        block = builder.add(signals, info)
        if block is not None:
            blocks.setdefault(name, []).append(block)
    for name, builder in builders.items():
        rest = builder.flush()
        if rest is None:
            continue
        done = blocks.setdefault(name, [])
        if done and rest.steps < block_steps / 2:  # a short tail joins the last block
            last = done.pop()
            stats = last.stats.merge(rest.stats)
            rest = Block(stats, stats.estimates(), last.start, rest.end, last.episodes + rest.episodes,
                         last.steps + rest.steps)
        done.append(rest)
    robots: dict[str, RobotHealth] = {}
    for name, bl in blocks.items():
        current = _window(bl[-window_blocks:])
        baseline = _window(bl[:window_blocks]) if len(bl) >= 2 * window_blocks else None
        times = np.array([b.start for b in bl]) / 3600.0
        slopes = {m: trend(times, np.array([b.estimates[m] for b in bl])) for m in METRICS if m != "steps"}
        robots[name] = RobotHealth(name, bl, current, baseline, slopes)
    flags = assess({n: (r.current, r.baseline) for n, r in robots.items()}, tolerances)
    return HealthReport(robots, flags, block_steps, window_blocks, dict(tolerances))


def assess_run(run_dir: str | Path, block_steps: int = BLOCK_STEPS, window_blocks: int = WINDOW,
               tolerances: dict[str, Tolerance] = TOLERANCES) -> HealthReport:
    """The health of every robot of the run in ``run_dir``."""
    return assess_episodes(run_episodes(run_dir), block_steps, window_blocks, tolerances)
