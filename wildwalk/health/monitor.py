"""Live joint health in the learner: a warning row the moment a robot's joint crosses its threshold.

The learner core hands every training episode to :meth:`HealthMonitor.observe` as it enters replay. Per robot
(:func:`~wildwalk.health.run.robot_name`) it pools episodes into blocks; at each finished block it compares the
robot's current window with the other robots' and with its own first window (:mod:`wildwalk.health.assess`,
the same rule ``wildwalk health`` applies afterwards; a robot is judged once it has a full window) and returns one row per (joint, metric, reference) that has
*newly* crossed — a flag that stays raised is not repeated; one that clears and crosses again is. Rows look like

    {"health_warning": true, "robot": "op3-b", "joint": "l_knee", "metric": "dead_band", "against": "fleet",
     "value": 0.049, "reference": 0.0, "allowed": 0.012, "score": 4.1}

Memory per robot: the blocks of its baseline and current windows (about 40 kB each), nothing else.
"""

from __future__ import annotations

import collections
import logging
import threading

from wildwalk.health.assess import TOLERANCES, Flag, Tolerance, Window, assess, window
from wildwalk.health.run import BLOCK_STEPS, WINDOW, Block, BlockBuilder, robot_name, usable
from wildwalk.health.signals import episode_signals
from wildwalk.types import Episode

log = logging.getLogger(__name__)


class _Robot:
    def __init__(self, block_steps: int, window_blocks: int):
        self.builder = BlockBuilder(block_steps)
        self.first: list[Block] = []
        self.recent: collections.deque[Block] = collections.deque(maxlen=window_blocks)
        self.current: Window | None = None
        self.baseline: Window | None = None
        self.blocks = 0


class HealthMonitor:
    """Feed it training episodes (:meth:`observe`); it returns the warning rows to log (module docstring)."""

    def __init__(self, block_steps: int = BLOCK_STEPS, window_blocks: int = WINDOW,
                 tolerances: dict[str, Tolerance] = TOLERANCES):
        self.block_steps, self.window_blocks, self.tolerances = int(block_steps), int(window_blocks), tolerances
        self._robots: dict[str, _Robot] = {}
        self._active: set[tuple[str, str, str, str]] = set()
        self._lock = threading.Lock()

    def observe(self, episode: Episode) -> list[dict]:
        """Take one episode; the warning rows of flags it newly raised (empty for most episodes). Thread-safe."""
        with self._lock:
            return self._observe(episode)

    def _observe(self, episode: Episode) -> list[dict]:
        if not usable(episode.info):
            return []
        try:
            signals = episode_signals(episode)
        except ValueError:
            return []  # not an OP3 court episode (a gym: env): nothing to watch
        name = robot_name(episode.info)
        robot = self._robots.setdefault(name, _Robot(self.block_steps, self.window_blocks))
        block = robot.builder.add(signals, episode.info)
        if block is None:
            return []
        robot.blocks += 1
        if len(robot.first) < self.window_blocks:
            robot.first.append(block)
        robot.recent.append(block)
        robot.current = window([b.stats for b in robot.recent], [b.estimates for b in robot.recent])
        if robot.baseline is None and robot.blocks >= 2 * self.window_blocks:
            robot.baseline = window([b.stats for b in robot.first], [b.estimates for b in robot.first])
            robot.first = []  # the baseline is fixed now; its blocks are not needed again
        # a robot is judged, and counts in the fleet, once its current window is full: earlier it is too noisy
        windows = {n: (r.current, r.baseline) for n, r in self._robots.items() if r.blocks >= self.window_blocks}
        return self._update(assess(windows, self.tolerances))

    def _update(self, flags: list[Flag]) -> list[dict]:
        """Rows for the flags not raised before; a flag no longer raised clears (and may be raised again)."""
        now = {(f.robot, f.joint, f.metric, f.against): f for f in flags}
        new = [now[k] for k in now if k not in self._active]
        self._active = set(now)
        rows = []
        for f in new:
            row = {"health_warning": True, **f.as_dict()}
            rows.append(row)
            log.warning("health: robot %s joint %s: %s %.4g vs %s %.4g (allowed ±%.3g)", f.robot, f.joint,
                        f.metric, f.value, f.against, f.reference, f.allowed)
        return rows

    def flags(self) -> list[tuple[str, str, str, str]]:
        """(robot, joint, metric, against) of every flag raised now."""
        return sorted(self._active)


def warning_message(row: dict) -> str:
    """One console line for a warning row."""
    return (f"health warning: robot {row['robot']} joint {row['joint']}: {row['metric']} {row['value']:.4g} vs "
            f"{row['against']} {row['reference']:.4g} (allowed ±{row['allowed']:.3g})")
