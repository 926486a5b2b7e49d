"""benchmarks/noise_falls.py: it acts through the training actor with the asked noise size (the noise in the
actions scales with it, none at 0) and at scale 0 it is exactly the mean-action evaluation of `wildwalk eval`."""

from __future__ import annotations

import json
import shutil

import pytest

from tests.script_loader import load_script


@pytest.fixture(scope="module")
def nf():
    return load_script("benchmarks/noise_falls.py", "noise_falls")


def test_the_noise_in_the_actions_follows_the_scale_and_scale_0_is_the_mean_action_evaluation(nf, tiny_run, tmp_path):
    from wildwalk.eval.evaluate import evaluate

    run = tmp_path / "run"
    shutil.copytree(tiny_run, run, ignore=shutil.ignore_patterns("eval", "eval_episodes"))
    result = nf.probe(run, None, [1.0, 0.5, 0.0], episodes=2, seed=5)
    rows = {r["scale"]: r for r in result["rows"]}
    std = result["policy_std"]
    assert rows[1.0]["action_noise_rms"] == pytest.approx(std, rel=0.4)
    assert rows[0.5]["action_noise_rms"] / rows[1.0]["action_noise_rms"] == pytest.approx(0.5, abs=0.1)
    assert rows[0.0]["action_noise_rms"] < 1e-6
    mean_action = evaluate(run, None, 2, seed=5)
    assert rows[0.0]["steps"] == mean_action["steps"]
    assert rows[0.0]["falls"] == mean_action["falls"]
    assert rows[0.0]["forward_speed_mean"] == pytest.approx(mean_action["forward_speed_mean"], abs=1e-9)
    assert rows[1.0]["forward_speed_mean"] != pytest.approx(mean_action["forward_speed_mean"], abs=1e-9)


def test_the_command_writes_its_json_and_refuses_bad_scales_by_name(nf, tiny_run, tmp_path, capsys):
    out = tmp_path / "docs" / "noise"
    assert nf.main(["--run-dir", str(tiny_run), "--scales", "1,0", "--episodes", "1", "--seed", "2",
                    "--out", str(out)]) == 0
    written = json.loads(out.with_suffix(".json").read_text())
    assert [r["scale"] for r in written["rows"]] == [1.0, 0.0]
    assert written["command"].startswith("python benchmarks/noise_falls.py --run-dir")
    with pytest.raises(SystemExit):
        nf.main(["--run-dir", str(tiny_run), "--scales", "1,-0.5"])
    assert "--scales must be numbers >= 0" in capsys.readouterr().err
    assert nf.main(["--run-dir", str(tmp_path / "missing"), "--episodes", "1"]) == 2
    assert "config.json" in capsys.readouterr().err


def test_a_fade_probes_each_noisy_scale_twice_and_takes_noise_away_as_the_robot_tilts(nf, tiny_run, tmp_path, capsys):
    """``--fade FROM,TO``: each scale > 0 gets a second row acting with the noise faded by the IMU's inclination; a
    fade that ends below the walk-ready OP3's own tilt (about 7°) leaves no noise at all, one far above it all of it."""
    out = tmp_path / "fade"
    assert nf.main(["--run-dir", str(tiny_run), "--scales", "1,0", "--fade", "2,5", "--episodes", "1", "--seed", "2",
                    "--out", str(out)]) == 0
    rows = json.loads(out.with_suffix(".json").read_text())["rows"]
    assert [(r["scale"], r["fade_deg"]) for r in rows] == [(1.0, None), (1.0, [2.0, 5.0]), (0.0, None)]
    assert rows[0]["action_noise_rms"] > 0.02
    assert rows[1]["action_noise_rms"] < 0.2 * rows[0]["action_noise_rms"]  # tilted past 5°: (almost) no noise
    far = nf.probe(tiny_run, None, [1.0], episodes=1, seed=2, fade_deg=(60.0, 80.0))["rows"]
    assert far[1]["action_noise_rms"] == pytest.approx(far[0]["action_noise_rms"], rel=1e-6)  # never tilts that far
    for bad in ("5,2", "x,3", "3"):
        with pytest.raises(SystemExit):
            nf.main(["--run-dir", str(tiny_run), "--fade", bad])
        assert "--fade must be" in capsys.readouterr().err
