"""The simulation study script (experiments/sim_study.py): which checkpoints it evaluates, and one real tiny study.

Why a real run: the study is what turns runs into the paper's Figure 4 and Table 2; what can silently go wrong is
the plumbing — checkpoints not written at the evaluation points, evaluations made at different env steps for
different seeds, a restart training again or evaluating twice — and only real files show that.
"""

from __future__ import annotations

import argparse
import json

from tests.eval.conftest import TINY_RUN
from tests.script_loader import load_script
from wildwalk.training.checkpoint import checkpoint_env_steps, first_past_each_multiple


def load_study():
    return load_script("experiments/sim_study.py", "sim_study")


def _flags_without(names: set[str]) -> list[str]:
    """TINY_RUN minus the flags the study sets itself (each flag with its value)."""
    out, skip = [], False
    for i, token in enumerate(TINY_RUN):
        if skip:
            skip = False
            continue
        if token in names:
            skip = token != "--quiet"
            continue
        out.append(token)
    return out


def test_tiny_study_trains_once_evaluates_every_point_in_both_contexts_and_restarts_idle(tmp_path):
    study = load_study()
    out = tmp_path / "study"
    extra = _flags_without({"--agent", "--steps", "--actors", "--seed", "--quiet"})
    args = ["--out", str(out), "--agents", "blind", "--seeds", "1", "--steps", "200", "--chunks", "2",
            "--eval-episodes", "1", "--", *extra]
    assert study.main(args) == 0

    run = out / "runs" / "blind-seed0"
    points = first_past_each_multiple(checkpoint_env_steps(run / "checkpoints"), 100, 200)
    assert [s // 100 for s, _ in points] == [1, 2]  # one checkpoint just past each evaluation point
    for context in study.TEST_CONTEXTS:
        summaries = [json.loads(p.read_text()) for p in (run / "eval").glob(f"{context}-*[0-9].json")]
        evaluated = {s["env_steps"] for s in summaries if s.get("context") == context}
        assert {steps for steps, _ in points} <= evaluated, context
    for name in ("fig4_return_vs_env_steps.png", "fig4_return_vs_experiment_time.png", "table2.md"):
        assert (out / "figures" / name).stat().st_size > 0, name

    # A restart finds everything trained and evaluated: no new checkpoint, no new evaluation summary.
    def files():
        evaluations = sorted(p.name for p in (run / "eval").glob("*.json"))
        return evaluations, sorted(p.name for p in (run / "checkpoints").iterdir())

    before = files()
    assert study.main(["--figures-only", *args]) == 0
    study.train_and_evaluate(run, "blind", 0, argparse.Namespace(steps=200, chunks=2, eval_episodes=1), extra)
    assert files() == before
