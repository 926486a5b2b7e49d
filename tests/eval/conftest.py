"""One tiny real training run shared by the evaluation tests: two blind actors, small networks, short episodes.

Why blind, tiny and inline (actor threads, no Ray start-up): the tests check that evaluation, figures, video and
report are produced from a real run and say what they claim, not that the robot learned; a blind agent has no image
encoder, so the run takes seconds.
"""

from __future__ import annotations

import pytest

from wildwalk.cli import main

TINY_RUN = ["--agent", "blind", "--steps", "200", "--actors", "2", "--runner", "inline", "--seed", "3", "--quiet",
            "--min-replay-steps", "40", "--actors-wait", "true", "--policy-hidden", "16,16",
            "--critic-hidden", "16,16", "--num-atoms", "11", "--num-samples", "4", "--batch-size", "16",
            "--eval-every-steps", "40", "--task-max-episode-steps", "40", "--log-every-s", "1",
            # one checkpoint, at exit, however slow the machine: checkpoints by time (every 300 s by default) fall
            # where the load puts them, and the tests name the run's one checkpoint
            "--checkpoint-interval-s", "1e9",
            # the acting noise whole whatever the torso's tilt (the blind preset fades it): the noise tests compare
            # its size across scales, which a fade would tie to each trajectory's tilt
            "--noise-fade-from-deg", "0", "--noise-fade-to-deg", "0"]


@pytest.fixture(scope="session")
def tiny_run(tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("eval") / "blind-run"
    assert main(["train", "--run-dir", str(run_dir), *TINY_RUN]) == 0
    return run_dir
