"""benchmarks/fall_precursors.py: a checkpoint rolled in the real simulated court records what the simulator knows
beside the observation (plausible values, one row per step), and the probe is fitted on each addition."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.script_loader import load_script


def test_rollouts_record_the_simulator_quantities_and_every_fit_runs(tiny_run, tmp_path):
    fp = load_script("benchmarks/fall_precursors.py", "fall_precursors")
    episodes, gamma, hidden = fp.rollouts(tiny_run, None, 2, deterministic=True, seed=5)
    assert len(episodes) == 2 and 0 < gamma < 1
    for e in episodes:
        n = len(e)
        assert {k: e.extras[k].shape for k in fp.EXTRAS} == {k: (n, w) for k, w in fp.EXTRAS.items()}
        height = e.extras["feet_contact"][:, 2]
        assert np.all((height > 0.03) & (height < 0.5))  # the torso above the floor, below its standing height + margin
        assert np.all(e.extras["feet_contact"][:, 0] >= 0) and np.any(e.extras["feet_contact"][:, 1] >= 1)
        assert np.isfinite(e.extras["effort"]).all() and np.abs(e.extras["effort"]).max() > 0  # the servos push

    out = tmp_path / "precursors"
    assert fp.main(["--run-dir", str(tiny_run), "--episodes", "5", "--deterministic", "--cutoff-margin", "10",
                    "--out", str(out)]) == 0
    result = json.loads(out.with_suffix(".json").read_text())
    widths = [f["inputs"] for f in result["fits"]]
    base = widths[0]
    assert widths == [base, base + 20, base + 20, base + 6, base + 3, base + 49]
    assert all(np.isfinite(f["r2_held_out"]) for f in result["fits"])
    # a tiny run's 40-step cut-offs hold nothing usable at the default margin: a clear refusal, not a crash
    cc = fp._load_calibration()
    with pytest.raises(SystemExit, match="usable episodes"):
        cc.probe_episodes(episodes, [e.rewards for e in episodes], gamma, hidden)
