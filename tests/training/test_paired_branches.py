"""benchmarks/paired_branches.py: control and lever branches compared seed by seed from their checkpoints' cached
evaluations (real checkpoint files and caches on disk; the evaluations themselves are what the cache holds)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from flax import serialization

from tests.script_loader import load_script


@pytest.fixture(scope="module")
def pb():
    return load_script("benchmarks/paired_branches.py", "paired_branches")


def make_branch(root, name, evals):
    """A run directory with one checkpoint per (env steps, speed, falls/min) and those results in its cache."""
    run = root / name
    (run / "checkpoints").mkdir(parents=True)
    cache = {}
    for i, (steps, speed, falls) in enumerate(evals):
        ckpt = f"ckpt-{steps - 100:010d}.msgpack"
        (run / "checkpoints" / ckpt).write_bytes(serialization.msgpack_serialize(
            {"counters": {"env_steps": steps, "sgd_steps": steps - 100, "episodes": i}}))
        cache[ckpt] = {"env_steps": steps, "sgd_steps": steps - 100, "forward_speed_mean": speed,
                       "falls_per_min": falls, "falls": 0, "falls_at_wall": 0, "episode_length_mean": 1000,
                       "episodes": 10}
    (run / "checkpoint_evals.json").write_text(json.dumps({"10@777": cache}))


def test_the_lever_is_judged_against_its_own_seeds_control(pb, tmp_path):
    shared = [(50_100, 0.05, 0.5)]  # before the branch point: not counted
    make_branch(tmp_path, "s1-c", shared + [(60_200, 0.10, 2.0), (70_100, 0.12, 3.0)])
    make_branch(tmp_path, "s1-x", shared + [(60_200, 0.10, 2.0), (70_300, 0.26, 0.8)])
    make_branch(tmp_path, "s2-c", shared + [(60_100, 0.02, 0.0), (70_050, 0.05, 0.5)])
    make_branch(tmp_path, "s2-x", shared + [(60_100, 0.02, 0.0), (70_400, 0.03, 4.0)])
    out = tmp_path / "out" / "pairs"
    assert pb.main(["--root", str(tmp_path), "--seeds", "1,2", "--variants", "c,x", "--control", "c",
                    "--from-steps", "60000", "--out", str(out)]) == 0
    result = json.loads(out.with_suffix(".json").read_text())
    assert out.with_suffix(".png").stat().st_size > 10_000

    x1, x2 = result["variants"]["x"]["1"], result["variants"]["x"]["2"]
    assert x1["checkpoints"] == 2 and [r["env_steps"] for r in x1["rows"]] == [60_200, 70_300]
    assert x1["first_walking"] == {"env_steps": 70_300, "forward_speed_mean": 0.26, "falls_per_min": 0.8}
    assert x2["first_walking"] is None and x2["best_steady_speed"] == 0.02
    summary = result["summary"]["x"]
    assert summary["seeds_walking"] == 1 and result["summary"]["c"]["seeds_walking"] == 0
    assert summary["mean_speed"]["minus_control_by_seed"] == pytest.approx([0.07, -0.01])
    assert summary["mean_falls_per_min"]["worst"] == pytest.approx(2.0)  # seed 2: (0 + 4) / 2
    assert summary["mean_speed"]["worst"] == pytest.approx(0.025)


def test_a_missing_branch_or_control_is_named(pb, tmp_path, capsys):
    make_branch(tmp_path, "s1-c", [(60_000, 0.1, 0.0)])
    with pytest.raises(SystemExit):
        pb.main(["--root", str(tmp_path), "--seeds", "1", "--variants", "c,x", "--control", "c", "--out",
                 str(tmp_path / "o")])
    assert "s1-x" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        pb.main(["--root", str(tmp_path), "--seeds", "1", "--variants", "c", "--control", "y", "--out",
                 str(tmp_path / "o")])
    assert "--control 'y'" in capsys.readouterr().err


def test_make_cuts_and_resumes_the_branches_then_compares_them(pb, tmp_path):
    """--make from a real lockstep run (Pendulum): both branches are cut at the first checkpoint at or after the
    branch point, resumed by `wildwalk train --resume` to --steps (the control unchanged, the lever with its flag),
    and a second call trains nothing more."""
    from tests.training.test_branch import branch_config
    from tests.training.test_lockstep import final_params
    from wildwalk.training.checkpoint import checkpoint_env_steps
    from wildwalk.training.inline import InlineRunner

    source = tmp_path / "src" / "seed-3"
    InlineRunner(branch_config(1200), source, quiet=True).run()
    root, out = tmp_path / "pair", tmp_path / "out" / "pairs"
    argv = ["--make", str(tmp_path / "src"), "--root", str(root), "--seeds", "3", "--control", "c",
            "--from-steps", "700", "--steps", "1600", "--variant", "c=",
            "--variant", "x=--critic-learning-rate 0.003", "--parallel", "2", "--every", "0", "--episodes", "1",
            "--speed", "0.1", "--out", str(out)]
    assert pb.main(argv) == 0
    for name in ("c", "x"):
        branch = json.loads((root / f"s3-{name}" / "branch.json").read_text())
        assert branch["env_steps"] == 800  # the first checkpoint at or after 700 (400, 800, 1200 in the source)
        assert checkpoint_env_steps(root / f"s3-{name}" / "checkpoints")[-1][0] == 1600
    (_, pc), (_, px) = final_params(root / "s3-c"), final_params(root / "s3-x")
    assert any(not np.array_equal(a, b) for a, b in zip(pc, px))  # the lever was applied to its branch only
    result = json.loads(out.with_suffix(".json").read_text())
    assert result["flags"] == {"c": "", "x": "--critic-learning-rate 0.003"}
    rows = {v: [r["env_steps"] for r in result["variants"][v]["3"]["rows"]] for v in ("c", "x")}
    assert rows["c"][0] == rows["x"][0] == 800 and rows["c"][-1] == rows["x"][-1] == 1600

    before = {p: p.stat().st_mtime_ns for p in (root / "s3-x" / "checkpoints").iterdir()}
    assert pb.main(argv) == 0  # already there: nothing is trained again
    assert {p: p.stat().st_mtime_ns for p in (root / "s3-x" / "checkpoints").iterdir()} == before


def test_make_refuses_a_source_without_lockstep_and_a_variant_without_flags(pb, tmp_path, capsys):
    source = tmp_path / "src" / "seed-1"
    source.mkdir(parents=True)
    (source / "config.json").write_text(json.dumps({"train": {"lockstep": False}}))
    base = ["--make", str(tmp_path / "src"), "--root", str(tmp_path / "pair"), "--seeds", "1", "--control", "c",
            "--steps", "100", "--out", str(tmp_path / "o")]
    with pytest.raises(SystemExit, match="lockstep"):
        pb.main(base + ["--variant", "c="])
    assert not (tmp_path / "pair").exists()
    with pytest.raises(SystemExit):
        pb.main(base + ["--variants", "c,y", "--variant", "c="])
    assert "no --variant NAME=FLAGS for ['y']" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        pb.main(base + ["--variant", "c"])
    assert "NAME=FLAGS" in capsys.readouterr().err
