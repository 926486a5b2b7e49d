"""Evaluation contexts, ground-truth metrics and Table 2, on the simulated court and a tiny real run."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from wildwalk.builders import build_env
from wildwalk.cli import main
from wildwalk.config import RunConfig
from wildwalk.eval.contexts import EVAL_CONTEXTS, TABLE2_CONTEXTS, WALL_OFFSET, turning_side, wall_reaction_start
from wildwalk.eval.evaluate import evaluate
from wildwalk.eval.metrics import Trajectory, TrajectoryRecorder, read_trajectories, trajectory_summary
from wildwalk.eval.table import COLUMNS, cell
from wildwalk.sim.arena import make_layout
from wildwalk.sim.locations import get_context, get_location


def _cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


@pytest.mark.parametrize("side", ["right", "left"])
def test_wall_reaction_start_has_the_wall_on_the_turning_side(side):
    layout = make_layout(get_location("lab"), get_context("extra-wall"), None)
    x, y, heading = wall_reaction_start(layout, side)
    xy = np.array([x, y])
    assert layout.inside(xy, margin=0.3)
    assert layout.distance_to_extra_wall(xy) == pytest.approx(WALL_OFFSET)
    (ax, ay), (bx, by) = layout.extra_wall
    forward = np.array([math.cos(heading), math.sin(heading)])
    assert abs(_cross(forward, [bx - ax, by - ay])) < 1e-9  # walking along the wall
    to_wall = np.array([ax, xy[1]]) - xy if ax == bx else np.array([xy[0], ay]) - xy
    # z of forward x to_wall: negative = the wall is on the right
    assert (_cross(forward, to_wall) < 0) == (side == "right")
    assert turning_side(0.3) == "left" and turning_side(-0.3) == "right" and turning_side(None) == "right"


def test_trajectory_metrics_follow_the_true_state():
    """Random actions facing the extra wall from close by: falls and wall contacts happen, and the recorder's
    numbers agree with the env's own per-step true state, collected here independently."""
    config = (RunConfig().replace("train", agent="blind").replace("task", max_episode_steps=60, reset_mode="teleport")
              .replace("sim", start_pose=(0.15, 1.0, math.pi)))
    env = TrajectoryRecorder(build_env(config, seed=3, context="extra-wall"))
    rng = np.random.default_rng(0)
    paths, contacts, falls, steps = [], [], 0, 0
    for episode in range(3):
        _, info = env.reset(seed=5 if episode == 0 else None)
        path, touch, done = [info["eval"]["position"][:2]], [], False
        assert np.allclose(path[0], [0.15, 1.0], atol=0.01)  # the fixed start, every episode
        while not done:
            _, _, terminated, truncated, info = env.step(rng.uniform(-1, 1, 20).astype(np.float32))
            path.append(info["eval"]["position"][:2])
            touch.append(info["eval"]["wall_contact"])
            done = terminated or truncated
        paths.append(np.array(path))
        contacts.append(np.array(touch))
        falls += int(info["eval"]["fell"])
        steps += len(touch)
    env.close()
    trajectories = env.finished()
    assert len(trajectories) == 3
    for t, path, touch in zip(trajectories, paths, contacts):
        assert np.allclose(t.xy, path)
        assert t.distance == pytest.approx(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
        assert len(t.contact_onsets) == int(np.sum(touch & ~np.r_[False, touch[:-1]]))
    summary = trajectory_summary(trajectories, falls)
    onsets = sum(len(t.contact_onsets) for t in trajectories)
    assert falls > 0 and onsets > 0  # this start is meant to produce both
    assert summary["wall_contacts"] == onsets
    assert summary["falls_per_minute"] == pytest.approx(falls / (steps * 0.05 / 60))
    assert summary["distance_mean"] == pytest.approx(np.mean([t.distance for t in trajectories]))
    # a fall counts as at the wall only with a contact in the episode's last 1.5 s (30 steps at 20 Hz)
    at_wall = sum(bool(t.fell and touch[-30:].any()) for t, touch in zip(trajectories, contacts))
    assert summary["falls_at_wall"] == at_wall <= falls


def test_a_fall_counts_as_at_the_wall_only_with_a_contact_just_before_it():
    def trajectory(contact_steps, fell, steps=100):
        contact = np.zeros(steps, bool)
        contact[list(contact_steps)] = True
        return Trajectory(xy=np.zeros((steps + 1, 2)), yaw=np.zeros(steps + 1), forward_speed=np.zeros(steps),
                          wall_contact=contact, reward=np.zeros(steps), fell=fell, dt=0.05)

    assert trajectory([95], fell=True).fell_at_wall(1.5)
    assert trajectory([70], fell=True).fell_at_wall(1.5)  # 30 steps before the end: inside the window
    assert not trajectory([69], fell=True).fell_at_wall(1.5)  # 31 steps before: a wall met long before
    assert not trajectory([99], fell=False).fell_at_wall(1.5)  # touching at a time-limit end is not a fall
    summary = trajectory_summary([trajectory([99], True), trajectory([10], True), trajectory([99], False)], falls=2)
    assert summary["falls_at_wall"] == 1


def test_evaluation_is_reproducible_with_a_seed(tiny_run):
    first = evaluate(tiny_run, "robot3", 2, seed=7)
    again = evaluate(tiny_run, "robot3", 2, seed=7)
    other = evaluate(tiny_run, "robot3", 2, seed=8)
    keys = ["per_step_reward_mean", "per_step_reward_std", "episode_length_mean", "episode_return_mean",
            "forward_speed_mean", "distance_mean", "falls", "wall_contacts"]
    assert {k: first[k] for k in keys} == {k: again[k] for k in keys}
    assert first["per_step_reward_mean"] != other["per_step_reward_mean"]  # the seed matters (noise, textures)


def test_all_contexts_writes_table2_matching_the_eval_json(tiny_run, capsys):
    assert main(["eval", "--run-dir", str(tiny_run), "--all-contexts", "--episodes", "2", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    table = json.loads((tiny_run / "eval" / "table2.json").read_text())
    markdown = (tiny_run / "eval" / "table2.md").read_text()
    assert printed == table
    assert [row["context"] for row in table["rows"]] == list(TABLE2_CONTEXTS)
    assert set(EVAL_CONTEXTS) - set(TABLE2_CONTEXTS) == {"open"}  # the diagnostic is not a row of the paper's table
    for row in table["rows"]:
        summary = json.loads((tiny_run / "eval" / row["source"]).read_text())
        assert summary["context"] == row["context"] and summary["episodes"] == 2
        for key in ("per_step_reward_mean", "per_step_reward_std", "episode_length_mean", "episode_length_std",
                    "forward_speed_mean", "distance_mean", "falls_per_minute", "wall_contacts_mean"):
            assert row[key] == summary[key]
        line = next(line for line in markdown.splitlines() if line.startswith(f"| {row['label']} |"))
        assert line.split(" | ")[1:1 + len(COLUMNS)] == [cell(summary, key, d) for key, _, d in COLUMNS]

    # the wall-reaction pair: the same fixed start, the wall only in one of them (drawn as removed in the other)
    present = read_trajectories(tiny_run / "eval" / table["rows"][4]["source"].replace(".json", ".trajectories.json"))
    removed = read_trajectories(tiny_run / "eval" / table["rows"][5]["source"].replace(".json", ".trajectories.json"))
    assert present[0]["start_pose"] == removed[0]["start_pose"]
    for meta, trajectories in (present, removed):
        assert all(np.allclose(t.xy[0], meta["start_pose"][:2], atol=0.01) for t in trajectories)
    assert present[0]["court"]["extra_wall"] and not present[0]["court"]["removed_wall"]
    assert removed[0]["court"]["removed_wall"] == present[0]["court"]["extra_wall"]
    assert not removed[0]["court"]["extra_wall"]


def test_eval_of_a_named_checkpoint_is_that_checkpoint(tiny_run, tmp_path):
    """``--checkpoint`` evaluates the run as it was at that checkpoint, not its newest: a newer checkpoint whose
    policy is zeroed (it then stands at the walk-ready pose) changes the default evaluation but not the named
    one's; a name that is not there is refused with the run's checkpoints listed."""
    import shutil

    import jax
    import numpy as np
    from flax import serialization

    from wildwalk.errors import WildwalkError
    from wildwalk.eval.evaluate import evaluate

    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    (original,) = sorted((run / "checkpoints").glob("ckpt-*.msgpack"))
    state = serialization.msgpack_restore(original.read_bytes())
    state["learner"]["params"]["policy"] = jax.tree.map(np.zeros_like, state["learner"]["params"]["policy"])
    (run / "checkpoints" / "ckpt-9999999999.msgpack").write_bytes(serialization.msgpack_serialize(state))

    named = evaluate(run, "nominal", 1, seed=7, checkpoint=original.name)
    newest = evaluate(run, "nominal", 1, seed=7)
    again = evaluate(tiny_run, "nominal", 1, seed=7)
    assert named["checkpoint"] == original.name and newest["checkpoint"] == "ckpt-9999999999.msgpack"
    assert named["per_step_reward_mean"] == again["per_step_reward_mean"]
    assert newest["per_step_reward_mean"] != named["per_step_reward_mean"]
    with pytest.raises(WildwalkError, match=r"ckpt-0000000042.msgpack does not exist .*ckpt-9999999999"):
        evaluate(run, "nominal", 1, seed=7, checkpoint="ckpt-0000000042.msgpack")


def test_the_turn_rate_size_sees_circles_either_way_that_the_signed_mean_cancels():
    def circling(rate, steps=200, dt=0.05):
        yaw = np.unwrap(np.arange(steps + 1) * rate * dt)  # past ±π too: the rate must come from unwrapped yaw
        return Trajectory(xy=np.zeros((steps + 1, 2)), yaw=np.angle(np.exp(1j * yaw)), forward_speed=np.zeros(steps),
                          wall_contact=np.zeros(steps, bool), reward=np.zeros(steps), fell=False, dt=dt)

    summary = trajectory_summary([circling(0.5), circling(-0.5), circling(0.1)], falls=0)
    assert summary["turn_rate_mean"] == pytest.approx(0.1 / 3, abs=1e-3)
    assert summary["turn_rate_abs_mean"] == pytest.approx(1.1 / 3, abs=1e-3)
