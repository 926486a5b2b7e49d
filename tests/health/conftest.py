"""A small fleet of simulated robots whose faults are known, as probe episodes in a real run directory.

Collected once per session (real MuJoCo episodes through the real task and actor, written by the real
EpisodeStore): three nominal robots, the worn ``robot3``, the ``loose-knee`` robot and a nominal robot with 35 ms
command latency instead of 20 (``slow-link``); six 300-step episodes each (blocks of one episode, windows of three).
"""

from __future__ import annotations

import pytest

from wildwalk.health.probe import probe_episodes
from wildwalk.replay import EpisodeStore

FLEET = {
    "nominal-a": ("nominal", {}, 11),
    "nominal-b": ("nominal", {}, 12),
    "nominal-c": ("nominal", {}, 13),
    "robot3": ("robot3", {}, 21),
    "loose-knee": ("loose-knee", {}, 22),
    "slow-link": ("nominal", {"latency_s": 0.035}, 23),
}
EPISODES, STEPS = 6, 300
BLOCK_STEPS, WINDOW = 300, 3


@pytest.fixture(scope="session")
def fleet_run(tmp_path_factory):
    """A run directory whose episodes/ holds the fleet's episodes, robot after robot."""
    run = tmp_path_factory.mktemp("fleet-run")
    store = EpisodeStore(run / "episodes")
    for name, (context, options, seed) in FLEET.items():
        for episode in probe_episodes(context, EPISODES, STEPS, seed=seed, robot=name, sim_options=options):
            store.write(episode)
    return run
