"""Where a run reports how it is going: ``RUN/metrics.jsonl`` (one JSON object per line) and TensorBoard.

metrics.jsonl is the contract other tools and users' scripts read: training-episode rows carry ``env_steps``,
``sgd_steps``, ``episode_return``, ``episode_length``, ``actor``, ``time``; evaluation rows ``eval: true``;
learner rows ``learner: true`` with the loss diagnostics and throughput. Each line is flushed as it is written so
a killed run keeps every row it logged. Non-finite numbers are written as ``null`` so the file stays valid JSON.
TensorBoard gets the same numbers as scalars (tensorboardX, event files in the run directory itself).
"""

from __future__ import annotations

import json
import math
import threading
from pathlib import Path
from typing import Any

import numpy as np


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(float(value)) else None
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    return value


def read_metrics(path: str | Path) -> list[dict]:
    """All complete rows of a metrics.jsonl (a line cut short by a kill is ignored)."""
    rows = []
    path = Path(path)
    if not path.exists():
        return rows
    for line in path.read_text().splitlines():
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(row, dict):
            rows.append(row)
    return rows


class MetricsLogger:
    """Thread-safe writer of metrics.jsonl rows and TensorBoard scalars."""

    def __init__(self, run_dir: str | Path, tensorboard: bool = True):
        self.run_dir = Path(run_dir)
        self.path = self.run_dir / "metrics.jsonl"
        self._lock = threading.Lock()
        self._file = open(self.path, "a", buffering=1)
        self._tb = None
        if tensorboard:
            from tensorboardX import SummaryWriter

            self._tb = SummaryWriter(logdir=str(self.run_dir), flush_secs=10)

    def write(self, row: dict[str, Any], tb_prefix: str | None = None, tb_step: int | None = None) -> None:
        """Append ``row``; if ``tb_prefix`` is given, its numeric entries also go to TensorBoard as
        ``<prefix>/<key>`` at ``tb_step``."""
        row = _plain(row)
        line = json.dumps(row, sort_keys=True)
        with self._lock:
            self._file.write(line + "\n")
            if self._tb is not None and tb_prefix is not None:
                for key, value in row.items():
                    if isinstance(value, (int, float)) and not isinstance(value, bool) and value is not None:
                        self._tb.add_scalar(f"{tb_prefix}/{key}", value, global_step=tb_step)

    def close(self) -> None:
        with self._lock:
            if not self._file.closed:
                self._file.flush()
                self._file.close()
            if self._tb is not None:
                self._tb.close()
                self._tb = None
