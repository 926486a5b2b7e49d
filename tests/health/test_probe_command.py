"""``wildwalk probe`` from a simulated robot: the episodes land in RUN/episodes under the given name, each command
moved by the noise about walk-ready, and the command prints one line per episode once it is on disk."""

from __future__ import annotations

from wildwalk.cli import main
from wildwalk.health.signals import episode_signals
from wildwalk.replay import EpisodeStore


def test_probe_writes_named_noise_episodes_from_a_simulated_robot(tmp_path, capsys):
    rc = main(["probe", "--run-dir", str(tmp_path), "--context", "robot3", "--name", "robot3-sim",
               "--episodes", "2", "--steps", "30", "--seed", "3"])
    assert rc == 0
    episodes = list(EpisodeStore(tmp_path / "episodes").load_all())
    assert len(episodes) == 2
    printed = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in printed] == ["episode 0", "episode 1"]
    for episode in episodes:
        assert episode.info["robot"] == "robot3-sim" and not episode.info["invalid"]
        assert len(episode.actions) == 30  # the noise keeps its feet: cut by the step limit
        signals = episode_signals(episode)
        assert signals.command[1:].std(axis=0).min() > 0.005  # every joint's target moved
