"""benchmarks/fingerprint.py: the same config and inputs give the same env, learner and actor fingerprints (what
makes comparing two code versions by them meaningful), and a changed computation changes them."""

from __future__ import annotations

import json

from tests.script_loader import load_script


def _lines(fp, capsys, config) -> list[str]:
    assert fp.main(["--config", str(config), "--steps", "120"]) == 0
    return capsys.readouterr().out.strip().splitlines()[-3:]


def test_fingerprints_repeat_exactly_and_follow_a_changed_reward(tmp_path, capsys):
    fp = load_script("benchmarks/fingerprint.py", "fingerprint")
    base = {"train": {"agent": "blind"}, "dmpo": {"policy_hidden": [32, 32], "critic_hidden": [32, 32]}}
    config = tmp_path / "a.json"
    config.write_text(json.dumps(base))
    first, second = _lines(fp, capsys, config), _lines(fp, capsys, config)
    assert first == second and [line.split(":")[0] for line in first] == ["env", "learner", "actor"]
    changed = tmp_path / "b.json"
    changed.write_text(json.dumps({**base, "task": {"w_velocity": 5.0}}))
    other = _lines(fp, capsys, changed)
    assert other[0].split(",")[0] == first[0].split(",")[0]  # the same observations ...
    assert other[0] != first[0] and other[1] != first[1]  # ... paid otherwise, so the learner moves otherwise
