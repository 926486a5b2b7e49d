"""What a person watching ``wildwalk train`` sees: a live rich progress bar, or plain log lines with ``--quiet``
(and whenever stderr is not a terminal, e.g. under nohup or CI, where a redrawn bar would be noise)."""

from __future__ import annotations

import sys
import time
from collections import deque

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn


def _fmt_duration(seconds: float) -> str:
    if not seconds or seconds != seconds or seconds == float("inf") or seconds < 0:
        return "?"
    seconds = int(seconds)
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h}h{m:02d}m" if h else f"{m}m{s:02d}s"


class TrainingProgress:
    """``update(env_steps, sgd_steps)`` from the runner's loop; ``episode(return)`` for each training episode."""

    def __init__(self, total_steps: int, start_steps: int = 0, quiet: bool = False, log_every_s: float = 10.0):
        self.total = total_steps
        self.quiet = quiet or not sys.stderr.isatty()
        self.log_every_s = log_every_s
        self._returns: deque[float] = deque(maxlen=20)
        self._rate: deque[tuple[float, int]] = deque(maxlen=60)  # (time, env_steps) for a moving speed
        self._last_log = 0.0
        self._start_steps = start_steps
        self._console = Console(stderr=True)
        self._progress = None
        if not self.quiet:
            self._progress = Progress(
                TextColumn("[bold]env steps"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("sgd {task.fields[sgd]:,}"),
                TextColumn("{task.fields[rate]:.0f} steps/s"),
                TextColumn("return {task.fields[ret]}"),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                console=self._console,
                refresh_per_second=2,
            )
            self._task = self._progress.add_task("train", total=total_steps, completed=start_steps, sgd=0,
                                                 rate=0.0, ret="-")
            self._progress.start()

    def episode(self, episode_return: float) -> None:
        self._returns.append(float(episode_return))

    def recent_return(self) -> float | None:
        return sum(self._returns) / len(self._returns) if self._returns else None

    def steps_per_second(self) -> float:
        if len(self._rate) < 2:
            return 0.0
        (t0, s0), (t1, s1) = self._rate[0], self._rate[-1]
        return (s1 - s0) / (t1 - t0) if t1 > t0 else 0.0

    def update(self, env_steps: int, sgd_steps: int) -> None:
        now = time.monotonic()
        if not self._rate or now - self._rate[-1][0] >= 0.5:
            self._rate.append((now, env_steps))
        rate = self.steps_per_second()
        ret = self.recent_return()
        ret_text = "-" if ret is None else f"{ret:.1f}"
        if self._progress is not None:
            self._progress.update(self._task, completed=min(env_steps, self.total), sgd=sgd_steps, rate=rate,
                                  ret=ret_text)
        elif now - self._last_log >= self.log_every_s:
            self._last_log = now
            # Past the step target the actors have stopped and only the learner works off the steps it is owed:
            # no env-step rate says how long that takes, so say what is happening instead of a negative time.
            if env_steps >= self.total:
                eta_text = "learner catching up"
            else:
                eta_text = _fmt_duration((self.total - env_steps) / rate if rate > 0 else float("nan"))
            self._console.print(
                f"env steps {env_steps:,}/{self.total:,} | sgd steps {sgd_steps:,} | {rate:.0f} steps/s | "
                f"recent return {ret_text} | ETA {eta_text}",
                highlight=False,
                soft_wrap=True,
            )

    def log(self, message: str) -> None:
        self._console.print(message, highlight=False, soft_wrap=True)

    def close(self) -> None:
        if self._progress is not None:
            self._progress.stop()
            self._progress = None
