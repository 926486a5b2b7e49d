"""Small builders shared by the distributed tests (a module of its own: ``conftest`` names clash across test
directories)."""

from __future__ import annotations

import numpy as np

from wildwalk.distributed.validation import EpisodeSpec
from wildwalk.types import Episode

OBS_DIM, ACT_DIM = 3, 1  # Pendulum-v1's spaces


def pendulum_spec() -> EpisodeSpec:
    return EpisodeSpec({"proprio": ((OBS_DIM,), "float32")}, ACT_DIM)


def make_episode(steps: int = 20, seed: int = 0, episode_id: str | None = None, obs_dim: int = OBS_DIM) -> Episode:
    rng = np.random.default_rng(seed)
    return Episode(
        observations={"proprio": rng.standard_normal((steps + 1, obs_dim)).astype(np.float32)},
        actions=rng.uniform(-1, 1, (steps, ACT_DIM)).astype(np.float32),
        rewards=rng.standard_normal(steps).astype(np.float32),
        discounts=np.ones(steps, np.float32),
        info={"episode_id": episode_id or f"ep-{seed}", "location": "lab"},
    )


def tiny_config(steps: int = 100_000, **train):
    """Pendulum with tiny networks: seconds per run on two cores."""
    from wildwalk.config import RunConfig

    config = RunConfig().replace("train", env="gym:Pendulum-v1", steps=steps, eval_every_steps=0, log_every_s=1.0,
                                 checkpoint_interval_s=2.0, **train)
    config = config.replace("replay", min_replay_steps=200, compress_episodes=False)
    return config.replace("dmpo", policy_hidden=(16, 16), critic_hidden=(16, 16), num_atoms=11, num_samples=4,
                          batch_size=16)


def finished_ids(spool_dir) -> list[str]:
    """The episodes a robot reports having finished (uploaded or still spooled)."""
    from pathlib import Path

    from wildwalk.distributed.client import Spool

    return sorted(Spool(spool_dir).finished_ids()) if Path(spool_dir).exists() else []


def stored_ids(episodes_dir) -> list[str]:
    """The episode ids in a learner's episodes/ directory (one entry per file: duplicates would show)."""
    from wildwalk.replay import EpisodeStore

    return [e.info["episode_id"] for e in EpisodeStore(episodes_dir).load_all()]
