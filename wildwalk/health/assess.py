"""Is a joint unwell? A robot's servo estimates compared with its own history and with the other robots.

A robot's episodes are cut into *blocks* of at least ``block_steps`` steps (consecutive episodes pooled); each
block gives one estimate per joint and metric (:mod:`wildwalk.health.servo`). A *window* is the last (or, for
the baseline, the first) ``window`` blocks: its value is the estimate from their pooled statistics, its standard
error the spread of its blocks' estimates / √blocks.

A joint is flagged on a metric when its window value departs from a reference by more than

    tolerance(metric) + Z · √(se² + se_ref²),       tolerance = absolute + relative · |reference|,

against two references: ``fleet`` — the median of the other robots' current windows (needs two others, so that
one bad robot cannot make a good one look bad), and ``history`` — the robot's own first window (needs 2 × window
blocks). The tolerances are measured: on nominal simulated robots (``benchmarks/health_thresholds.py``), each
is above the largest nominal-to-nominal departure seen, and below the smallest departure of the faults the
simulator has (robot3's wear, the loose knee, 15 ms more latency). README "wildwalk health" states the numbers.
"""

from __future__ import annotations

import contextlib
import dataclasses
import warnings
from collections.abc import Sequence

import numpy as np

from wildwalk.health.servo import ServoStats
from wildwalk.robot.base import JOINT_NAMES, NUM_JOINTS

Z = 3.0


LEGS = np.arange(NUM_JOINTS) >= JOINT_NAMES.index("l_hip_yaw")  # the twelve leg joints


@dataclasses.dataclass(frozen=True)
class Tolerance:
    """absolute + relative · |reference|, times ``legs`` on the leg joints: they carry the body and touch the
    floor, so their servo fits are noisier than those of the head and arms."""

    absolute: float = 0.0
    relative: float = 0.0
    legs: float = 1.0

    def of(self, reference: np.ndarray) -> np.ndarray:
        return (self.absolute + self.relative * np.abs(reference)) * np.where(LEGS, self.legs, 1.0)


# metric -> how far from its reference a joint may be before it is flagged (units of the metric: rad, rad/s,
# ms, a ratio). Metrics not named here are reported, never flagged.
TOLERANCES: dict[str, Tolerance] = {
    "tracking_rms_comp": Tolerance(0.002, 0.25),
    "stiffness": Tolerance(0.5, 0.12),
    "damping_ratio": Tolerance(0.02, 0.15, legs=2.0),
    "delay_ms": Tolerance(7.0, 0.0),
    "dead_band": Tolerance(0.012, 0.0),
    "static_error": Tolerance(0.03, 0.0),
}


@dataclasses.dataclass
class Window:
    """Per metric, the (20,) value and standard error of a window of blocks."""

    value: dict[str, np.ndarray]
    se: dict[str, np.ndarray]
    blocks: int
    steps: int


def window(blocks: Sequence[ServoStats], per_block: Sequence[dict[str, np.ndarray]] | None = None) -> Window:
    """The pooled estimate of ``blocks`` and its block-to-block standard error (NaN below three blocks);
    ``per_block``: the blocks' own estimates, if already computed."""
    if not blocks:
        raise ValueError("a window needs at least one block")
    pooled = blocks[0]
    for b in blocks[1:]:
        pooled = pooled.merge(b)
    value = pooled.estimates()
    if per_block is None:
        per_block = [b.estimates() for b in blocks]
    se = {}
    for name in value:
        stack = np.array([e[name] for e in per_block])
        finite = np.isfinite(stack).sum(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"), _quiet():
            spread = np.nanstd(stack, axis=0, ddof=1) if len(blocks) > 1 else np.full(NUM_JOINTS, np.nan)
        se[name] = np.where(finite >= 3, spread / np.sqrt(np.maximum(finite, 1)), np.nan)
    return Window(value=value, se=se, blocks=len(blocks), steps=pooled.steps)


@contextlib.contextmanager
def _quiet():
    """Silence numpy's 'Degrees of freedom <= 0' / 'All-NaN slice' warnings (an unexercised joint is NaN)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        yield


@dataclasses.dataclass(frozen=True)
class Flag:
    """One joint whose ``metric`` departs from a reference (``against``: "fleet" or "history")."""

    robot: str
    joint: str
    metric: str
    against: str
    value: float
    reference: float
    allowed: float  # the departure that would have been tolerated

    @property
    def score(self) -> float:
        return abs(self.value - self.reference) / self.allowed if self.allowed > 0 else float("inf")

    def as_dict(self) -> dict:
        return {**dataclasses.asdict(self), "score": self.score}


def scores(current: Window, reference: dict[str, np.ndarray], reference_se: dict[str, np.ndarray],
           tolerances: dict[str, Tolerance] = TOLERANCES) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """metric -> ((20,) |departure| / allowed, (20,) allowed); NaN where either side has no estimate."""
    out = {}
    for metric, tol in tolerances.items():
        x, ref = current.value[metric], reference[metric]
        se = np.nan_to_num(current.se[metric]) ** 2 + np.nan_to_num(reference_se[metric]) ** 2
        allowed = tol.of(ref) + Z * np.sqrt(se)
        with np.errstate(invalid="ignore", divide="ignore"):
            out[metric] = (np.abs(x - ref) / allowed, allowed)
    return out


def flags_against(robot: str, current: Window, reference: dict[str, np.ndarray], reference_se: dict[str, np.ndarray],
                  against: str, tolerances: dict[str, Tolerance] = TOLERANCES) -> list[Flag]:
    found = []
    for metric, (score, allowed) in scores(current, reference, reference_se, tolerances).items():
        for j in np.flatnonzero(np.nan_to_num(score, nan=0.0) > 1.0):
            found.append(Flag(robot, JOINT_NAMES[j], metric, against, float(current.value[metric][j]),
                              float(reference[metric][j]), float(allowed[j])))
    return found


def fleet_reference(others: Sequence[Window]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]] | None:
    """Median of the other robots' windows and its standard error; None with fewer than two others."""
    if len(others) < 2:
        return None
    value, se = {}, {}
    for metric in others[0].value:
        stack = np.array([w.value[metric] for w in others])
        ses = np.array([np.nan_to_num(w.se[metric]) for w in others])
        with _quiet():
            value[metric] = np.nanmedian(stack, axis=0)
        # the median of n estimates is about 1.25 times less precise than their mean
        se[metric] = 1.25 * np.sqrt(np.mean(ses**2, axis=0) / len(others))
    return value, se


def assess(windows: dict[str, tuple[Window, Window | None]],
           tolerances: dict[str, Tolerance] = TOLERANCES) -> list[Flag]:
    """Flags for every robot: ``windows[robot] = (current, baseline or None)``."""
    found: list[Flag] = []
    for robot, (current, baseline) in windows.items():
        others = [w for name, (w, _) in windows.items() if name != robot]
        ref = fleet_reference(others)
        if ref is not None:
            found += flags_against(robot, current, ref[0], ref[1], "fleet", tolerances)
        if baseline is not None:
            found += flags_against(robot, current, baseline.value, baseline.se, "history", tolerances)
    return found


def trend(times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """(20,) least-squares slope of per-block estimates ``values`` (blocks, 20) over ``times`` (blocks,), per
    unit of ``times``; NaN where fewer than three blocks have an estimate."""
    t = np.asarray(times, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    out = np.full(v.shape[1], np.nan)
    for j in range(v.shape[1]):
        ok = np.isfinite(v[:, j]) & np.isfinite(t)
        if ok.sum() >= 3 and np.ptp(t[ok]) > 0:
            out[j] = np.polyfit(t[ok], v[ok, j], 1)[0]
    return out
