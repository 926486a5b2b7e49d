"""wildwalk branch: a run cut at a checkpoint holds exactly what the learner had then, two branches resumed with
lockstep are the same run, a branch resumed with a change is another, and what cannot be a faithful branch is
refused before anything is written."""

import json
import shutil

import numpy as np
import pytest

from tests.training.test_lockstep import episodes_in_order, final_params, lockstep_config
from wildwalk.cli import main
from wildwalk.errors import WildwalkError
from wildwalk.replay import EpisodeStore
from wildwalk.training.branch import branch_run
from wildwalk.training.checkpoint import checkpoint_env_steps
from wildwalk.training.inline import InlineRunner
from wildwalk.training.metrics import read_metrics


def branch_config(steps):
    return lockstep_config(steps=steps).replace("train", checkpoint_every_steps=400, keep_checkpoints=0)


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("branch") / "source"
    InlineRunner(branch_config(1200), run_dir, quiet=True).run()
    return run_dir


def tree(run_dir):
    return {p.relative_to(run_dir): p.read_bytes() for p in sorted(run_dir.rglob("*")) if p.is_file()}


def test_a_branch_holds_the_run_as_it_was_at_the_checkpoint(source, tmp_path):
    before = tree(source)
    record = branch_run(source, tmp_path / "b", env_steps=800)
    assert tree(source) == before  # the source is left as it was

    b = tmp_path / "b"
    assert record["env_steps"] == 800 and (b / "branch.json").exists()
    assert json.loads((b / "branch.json").read_text())["source"] == str(source.resolve())
    kept = checkpoint_env_steps(b / "checkpoints")
    assert kept and kept[-1][1] == record["checkpoint"] and all(steps <= 800 for steps, _ in kept)
    assert len(kept) < len(checkpoint_env_steps(source / "checkpoints"))
    training = [(p, n) for p, n, info in EpisodeStore(b / "episodes").headers() if not info.get("eval")]
    assert sum(n for _, n in training) == 800 == 200 * record["episodes"]
    for path, _ in training:  # the very files the learner had learned from, byte for byte
        assert path.read_bytes() == (source / "episodes" / path.name).read_bytes()
    rows = read_metrics(b / "metrics.jsonl")
    assert rows and all(r["env_steps"] <= 800 for r in rows if "env_steps" in r)
    assert max(r["env_steps"] for r in read_metrics(source / "metrics.jsonl") if "env_steps" in r) == 1200


def test_two_branches_resumed_are_one_run_and_a_change_makes_another(source, tmp_path):
    for name in ("a", "b", "lever"):
        branch_run(source, tmp_path / name, env_steps=800)
    for name in ("a", "b"):
        summary = InlineRunner(branch_config(1600), tmp_path / name, resume=True, quiet=True).run()
        assert summary["env_steps"] == 1600
    lever = branch_config(1600).replace("dmpo", critic_learning_rate=3e-3)
    InlineRunner(lever, tmp_path / "lever", resume=True, quiet=True).run()

    ea, eb = episodes_in_order(tmp_path / "a"), episodes_in_order(tmp_path / "b")
    assert len(ea) == len(eb) == 8
    for (_, va, actions_a, rewards_a), (_, vb, actions_b, rewards_b) in zip(ea, eb):
        assert va == vb
        np.testing.assert_array_equal(actions_a, actions_b)
        np.testing.assert_array_equal(rewards_a, rewards_b)
    (ca, pa), (cb, pb), (cl, pl) = (final_params(tmp_path / n) for n in ("a", "b", "lever"))
    assert ca == cb == cl
    for x, y in zip(pa, pb):
        np.testing.assert_array_equal(x, y)
    assert any(not np.array_equal(x, y) for x, y in zip(pa, pl))  # the lever changed the learner
    # the branch's first 800 env steps are the source's own episodes, then the resumed ones
    first = [e.info["episode_id"] for e in EpisodeStore(tmp_path / "a" / "episodes").load_all()
             if not e.info.get("eval")][:4]
    assert first == [e.info["episode_id"] for e in EpisodeStore(source / "episodes").load_all()
                     if not e.info.get("eval")][:4]


def test_what_cannot_be_a_faithful_branch_is_refused_before_writing(source, tmp_path):
    with pytest.raises(WildwalkError, match="no checkpoint 'ckpt-9999999999.msgpack'"):
        branch_run(source, tmp_path / "x", checkpoint="ckpt-9999999999.msgpack")
    with pytest.raises(WildwalkError, match="at or before 10 env steps"):
        branch_run(source, tmp_path / "x", env_steps=10)
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "note.txt").write_text("mine")
    with pytest.raises(WildwalkError, match="not empty"):
        branch_run(source, tmp_path / "full", env_steps=800)
    assert [p.name for p in (tmp_path / "full").iterdir()] == ["note.txt"]
    # a store with an episode taken out no longer holds what the checkpoint learned from, in order
    holed = tmp_path / "holed"
    shutil.copytree(source, holed)
    EpisodeStore(holed / "episodes").paths()[1].unlink()
    with pytest.raises(WildwalkError, match="no prefix of .* adds up to"):
        branch_run(holed, tmp_path / "y", env_steps=800)
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_the_command_branches_and_says_how_to_resume(source, tmp_path, capsys):
    assert main(["branch", "--run-dir", str(source), "--out", str(tmp_path / "c"), "--env-steps", "400"]) == 0
    out = capsys.readouterr().out
    assert json.loads(out.splitlines()[0])["env_steps"] == 400 and "--resume --run-dir" in out
    assert main(["branch", "--run-dir", str(source), "--out", str(tmp_path / "c"), "--env-steps", "400"]) == 2
    assert "not empty" in capsys.readouterr().err
