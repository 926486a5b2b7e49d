"""SIGTERM (or Ctrl-C) while the learner is inside a step: the run stops cleanly at the next step boundary and its
final checkpoint holds the state after that step. (Raised as KeyboardInterrupt mid-step, the signal used to land
after the jitted step had donated the old state but before the new one was kept: "Array has been deleted".)"""

import os
import signal

import pytest

from wildwalk.training.checkpoint import CheckpointDir
from wildwalk.training.inline import InlineRunner
from test_inline_runner import tiny_config


@pytest.mark.parametrize("signals", [(signal.SIGTERM,), (signal.SIGINT, signal.SIGTERM)],
                         ids=["sigterm", "delivered-twice-at-once"])
def test_a_stop_signal_inside_a_learner_step_still_checkpoints(tmp_path, signals):
    """One SIGTERM; or Ctrl-C reaching the run and the wrapper that forwards it — two signals within a moment are
    one request. Either way the run stops at the next step boundary and its final checkpoint holds that step."""
    runner = InlineRunner(tiny_config(steps=100_000), tmp_path / "run", quiet=True)
    learner = runner.agent.learner
    jitted, calls = learner._step, []

    def step_then_signal(state, batch, **reach):  # the signals arrive between the step's return and its assignment
        out = jitted(state, batch, **reach)
        calls.append(1)
        if len(calls) == 5:
            previous = signal.signal(signal.SIGTERM, signal.getsignal(signal.SIGTERM))
            assert previous is not signal.SIG_DFL  # the runner handles it
            for sig in signals:
                os.kill(os.getpid(), sig)
        return out

    learner._step = step_then_signal
    summary = runner.run()
    assert summary["interrupted"]
    state, _ = CheckpointDir(tmp_path / "run" / "checkpoints").load_latest()
    assert state["counters"]["sgd_steps"] == summary["sgd_steps"] == learner.sgd_steps >= 5
