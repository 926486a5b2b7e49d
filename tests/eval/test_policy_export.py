"""`wildwalk export` keeps exactly the acting policy; `wildwalk eval` on the exported directory (and on a shipped
`--pretrained` policy) behaves as on the run itself; bad or mismatched files are clear errors."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

import wildwalk.pretrained as pretrained
from wildwalk.builders import build_env, load_policy
from wildwalk.cli import main
from wildwalk.config import RunConfig
from wildwalk.errors import WildwalkError
from wildwalk.eval.evaluate import evaluate
from wildwalk.training.policy_file import POLICY_FILE

KEYS = ["per_step_reward_mean", "episode_length_mean", "episode_return_mean", "forward_speed_mean", "falls"]


@pytest.fixture(scope="module")
def exported(tiny_run, tmp_path_factory):
    out = tmp_path_factory.mktemp("export") / "policy"
    assert main(["export", "--run-dir", str(tiny_run), "--out", str(out)]) == 0
    return out


def _actions(run_dir, observations):
    config = RunConfig.load(run_dir / "config.json")
    env = build_env(config, seed=0)
    try:
        policy, counters, _ = load_policy(run_dir, config, env)
    finally:
        env.close()
    return np.stack([policy.act(o, rng=0, deterministic=True) for o in observations]), counters


def test_exported_policy_acts_exactly_like_the_checkpoint_and_is_small(tiny_run, exported):
    config = RunConfig.load(tiny_run / "config.json")
    env = build_env(config, seed=5)
    obs, _ = env.reset(seed=5)
    observations = [obs]
    for _ in range(10):
        obs, *_ = env.step(env.action_space.sample())
        observations.append(obs)
    env.close()
    from_ckpt, ckpt_counters = _actions(tiny_run, observations)
    from_file, file_counters = _actions(exported, observations)
    np.testing.assert_array_equal(from_ckpt, from_file)
    assert file_counters == ckpt_counters and file_counters["env_steps"] >= 200
    ckpt = max((tiny_run / "checkpoints").iterdir())
    assert (exported / POLICY_FILE).stat().st_size < ckpt.stat().st_size / 3  # no critic, targets, optimisers
    provenance = json.loads((exported / "provenance.json").read_text())
    assert provenance["source"]["checkpoint"] == ckpt.name and provenance["agent"] == "blind"


def test_eval_on_the_exported_policy_matches_eval_on_the_run(tiny_run, exported):
    a = evaluate(tiny_run, "nominal", 1, seed=11)
    b = evaluate(exported, "nominal", 1, seed=11)
    assert {k: a[k] for k in KEYS} == {k: b[k] for k in KEYS}
    assert b["checkpoint"] == POLICY_FILE and b["env_steps"] == a["env_steps"]


def test_a_damaged_or_mismatched_policy_file_is_a_clear_error(exported, tmp_path):
    damaged = tmp_path / "damaged"
    shutil.copytree(exported, damaged)
    (damaged / POLICY_FILE).write_bytes(b"\x00 not msgpack")
    with pytest.raises(WildwalkError, match="not a readable policy file"):
        evaluate(damaged, "nominal", 1, seed=0)
    other = tmp_path / "other-networks"
    shutil.copytree(exported, other)
    config = json.loads((other / "config.json").read_text())
    config["dmpo"]["policy_hidden"] = [32, 32]
    (other / "config.json").write_text(json.dumps(config))
    with pytest.raises(WildwalkError, match="does not match this run's networks"):
        evaluate(other, "nominal", 1, seed=0)
    empty = tmp_path / "empty"
    empty.mkdir()
    shutil.copyfile(exported / "config.json", empty / "config.json")
    with pytest.raises(WildwalkError, match="no readable checkpoint .* and no policy.msgpack"):
        evaluate(empty, "nominal", 1, seed=0)


def test_pretrained_policy_is_copied_into_a_run_dir_and_evaluated(exported, tmp_path, monkeypatch, capsys):
    shipped = tmp_path / "package"
    shutil.copytree(exported, shipped / "tiny")
    monkeypatch.setattr(pretrained, "ROOT", shipped)
    assert pretrained.names() == ["tiny"]
    run_dir = tmp_path / "mine"
    assert main(["eval", "--pretrained", "tiny", "--run-dir", str(run_dir), "--episodes", "1", "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["checkpoint"] == POLICY_FILE and (run_dir / "eval_episodes").is_dir()
    # again into the same directory: reused, not refused
    assert main(["eval", "--pretrained", "tiny", "--run-dir", str(run_dir), "--episodes", "1", "--json"]) == 0
    capsys.readouterr()
    with pytest.raises(WildwalkError, match="no pretrained policy 'nope'"):
        pretrained.materialise("nope", tmp_path / "x")
    someone_elses = tmp_path / "a-run"
    someone_elses.mkdir()
    (someone_elses / "config.json").write_text("{}")
    with pytest.raises(WildwalkError, match="already holds a run"):
        pretrained.materialise("tiny", someone_elses)


def test_eval_needs_a_run_dir_or_a_pretrained_name(capsys):
    assert main(["eval", "--episodes", "1"]) == 2
    assert "give --run-dir RUN, or --pretrained NAME" in capsys.readouterr().err


def test_show_with_a_policy_draws_its_walk(exported, tmp_path, capsys):
    import imageio.v2 as imageio

    out = tmp_path / "walk.png"
    assert main(["show", "--run-dir", str(exported), "--seconds", "2", "--out", str(out)]) == 0
    assert "wrote" in capsys.readouterr().out
    image = imageio.imread(out)
    assert image.ndim == 3 and image.shape[0] > 300 and image.std() > 10  # a real picture, not blank
