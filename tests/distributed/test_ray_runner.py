"""``wildwalk train --actors N`` on a real local Ray instance: robots in two places feed one rate-limited
learner; actors are added and removed mid-run; a robot whose process is killed is restarted; nothing is lost."""

from __future__ import annotations

import json
import os
import signal

import pytest
from distributed_helpers import stored_ids, tiny_config

from wildwalk.training.metrics import read_metrics

pytestmark = pytest.mark.slow


def test_ray_actors_come_and_go_and_crashed_ones_restart(tmp_path):
    from wildwalk.distributed.ray_runner import RayRunner

    run_dir = tmp_path / "run"
    # exact ratio in sim; an action reach that grows (its clock: the learner's count, which Ray robots hear back)
    config = tiny_config(steps=6000, actors=2, action_reach_ramp=("0.3@2000",)).replace("replay", actors_wait=True)
    config = config.replace("train", eval_every_steps=2000, eval_episodes=1)  # the learner core evaluates here too
    runner = RayRunner(config, run_dir, quiet=True, locations=["lab", "home"], poll_s=0.2)
    plan = {"killed": None, "added": None, "removed": False}

    def on_poll(r: RayRunner) -> None:
        steps = r.status()["env_steps"]
        if plan["killed"] is None and steps >= 1000:
            plan["killed"] = "ray-0"
            os.kill(r.actor_pid("ray-0"), signal.SIGKILL)  # a robot's process dies mid-episode
        elif plan["added"] is None and steps >= 2000:
            plan["added"] = r.add_actor("garden")
        elif not plan["removed"] and steps >= 3000:
            r.remove_actor("ray-1")
            plan["removed"] = True
        elif plan["removed"] and not plan.get("shrunk") and steps >= 3500:
            # an operator's way: the newest (ray-2) goes; 2,500 steps before the end, so that the runner's file poll
            # sees it even when a loaded machine stretches its polls
            (run_dir / "actors").write_text("1\n")
            plan["shrunk"] = True

    summary = runner.run(on_poll=on_poll)
    assert plan["killed"] and plan["added"] == "ray-2" and plan["removed"]
    assert not summary["interrupted"] and summary["env_steps"] >= 6000
    # the learner is rate-limited on the sum of every actor's steps
    assert 0 < summary["sgd_steps"] <= 0.25 * summary["env_steps"]

    events = [json.loads(line) for line in (run_dir / "actors.jsonl").read_text().splitlines()]
    kinds = [(e["event"], e["actor"]) for e in events]
    assert ("restarted", "ray-0") in kinds and ("added", "ray-2") in kinds and ("removed", "ray-1") in kinds
    assert ("removed", "ray-2") in kinds and plan["shrunk"]
    assert summary["actors"]["ray-0"]["restarts"] == 1

    # per-actor metrics, and every episode counted is on disk once
    rows = [r for r in read_metrics(run_dir / "metrics.jsonl") if r.get("eval") is False]
    assert {r["actor"] for r in rows} == {"ray-0", "ray-1", "ray-2"}
    assert {r["location"] for r in rows} == {"lab", "home", "garden"}
    on_disk = stored_ids(run_dir / "episodes")
    assert len(on_disk) == len(set(on_disk))
    # The learner core's evaluator ran although every training episode came from Ray actors: evaluation rows at
    # three or more of the 2000-step marks, on its own robot, stored like every episode but not counted as
    # collected experience.
    evals = [r for r in read_metrics(run_dir / "metrics.jsonl") if r.get("eval") is True]
    assert {r["actor"] for r in evals} == {"eval"} and len({r["env_steps"] // 2000 for r in evals}) >= 3
    assert {r["episode_id"] for r in rows} | {r["episode_id"] for r in evals} == set(on_disk)
    assert sum(r["episode_length"] for r in rows) == summary["env_steps"]
    # episodes the learner had counted by 2000 began before it got there: inside the reach; the last ones not
    from wildwalk.replay import EpisodeStore

    counted_at = {r["episode_id"]: r["env_steps"] for r in rows}
    actions = {e.info["episode_id"]: e.actions for e in EpisodeStore(run_dir / "episodes").load_all()}
    early = [actions[i] for i, n in counted_at.items() if n <= 2000]
    late = [actions[i] for i, n in counted_at.items() if n > 5000]
    assert early and late
    assert max(abs(a).max() for a in early) <= 0.3 + 1e-6
    assert max(abs(a).max() for a in late) > 0.4
