"""Timing statistics of a real-time loop: what the paper's hardware runs need to show the loop kept its rate.

Recorded per control tick (seconds): loop jitter (wake-up lateness), sensor age (tick time minus the older of the
newest joint and IMU messages), command lead (how long before the tick the policy's command arrived; negative
never, a late command is a deadline miss instead), and per policy call the inference time. Counted: ticks, deadline
misses (no fresh command at the tick: the last safe command was held), skipped ticks (the loop itself was more than
a period late), stale-sensor ticks, and the safety layer's holds by reason.

Samples are kept in bounded rings (the last ``window`` values) so a 10-hour experiment does not grow memory;
counts are over the whole run.
"""

from __future__ import annotations

import collections
import threading

import numpy as np

SERIES = ("jitter", "sensor_age", "command_lead", "inference", "tick_work")


class LoopStats:
    def __init__(self, period: float, window: int = 20_000):
        self.period = float(period)
        self._lock = threading.Lock()
        self._series = {name: collections.deque(maxlen=window) for name in SERIES}
        self.counts: collections.Counter[str] = collections.Counter()

    def record(self, name: str, seconds: float) -> None:
        with self._lock:
            self._series[name].append(float(seconds))

    def count(self, name: str, n: int = 1) -> None:
        with self._lock:
            self.counts[name] += n

    def samples(self, name: str) -> np.ndarray:
        with self._lock:
            return np.asarray(self._series[name], dtype=np.float64)

    def summary(self) -> dict[str, object]:
        """Milliseconds: mean / p50 / p95 / p99 / max per series; counts; and the deadline-miss rate."""
        out: dict[str, object] = {"period_ms": self.period * 1e3}
        for name in SERIES:
            x = self.samples(name) * 1e3
            if x.size:
                out[f"{name}_ms"] = {
                    "mean": float(x.mean()),
                    "p50": float(np.percentile(x, 50)),
                    "p95": float(np.percentile(x, 95)),
                    "p99": float(np.percentile(x, 99)),
                    "max": float(x.max()),
                    "n": int(x.size),
                }
        with self._lock:
            counts = dict(self.counts)
        out["counts"] = counts
        ticks = counts.get("ticks", 0)
        out["deadline_miss_rate"] = counts.get("deadline_misses", 0) / ticks if ticks else 0.0
        return out

    def report(self) -> str:
        """One human-readable line per series (for logs and the CLI)."""
        s = self.summary()
        lines = [f"control period {s['period_ms']:.1f} ms; counts {s['counts']}; "
                 f"deadline-miss rate {100 * s['deadline_miss_rate']:.2f}%"]
        for name in SERIES:
            v = s.get(f"{name}_ms")
            if v:
                lines.append(f"  {name:13s} mean {v['mean']:7.2f}  p50 {v['p50']:7.2f}  p95 {v['p95']:7.2f}  "
                             f"p99 {v['p99']:7.2f}  max {v['max']:7.2f} ms  (n={v['n']})")
        return "\n".join(lines)
