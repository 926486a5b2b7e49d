"""Evaluation episodes (the policy's mean action) and their summary — shared by the runner's periodic evaluation
and ``wildwalk eval``, so both report the same numbers under the same names (the eval JSON keys that
``wildwalk eval --json`` promises).

On the OP3 court the env reports PRIVILEGED true-state metrics per step in ``info["eval"]`` (true forward speed,
a fall flag); the actor flattens them to ``eval.forward_speed`` / ``eval.fell``. They are used only here, for
reporting — never for reward or termination.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from wildwalk.types import Episode

SPEED_KEY = "eval.forward_speed"
FELL_KEY = "eval.fell"


def episode_row(episode: Episode) -> dict[str, Any]:
    """The per-episode numbers a metrics row carries (beyond the counters the runner adds)."""
    info = episode.info
    row: dict[str, Any] = {
        "episode_return": float(np.sum(episode.rewards)),
        "episode_length": len(episode),
        "per_step_reward": float(np.mean(episode.rewards)) if len(episode) else 0.0,
        "episode_id": info.get("episode_id"),
        "actor": info.get("actor"),
        "policy_version": info.get("policy_version"),
        "location": info.get("location"),
        "terminated": info.get("terminated"),
        "invalid": info.get("invalid"),
    }
    final, means = info.get("final_info", {}), info.get("step_info_mean", {})
    if "experiment_time" in final:
        row["experiment_time"] = final["experiment_time"]
    if SPEED_KEY in means:
        row["forward_speed_mean"] = means[SPEED_KEY]
    if FELL_KEY in final:
        row["fell"] = bool(final[FELL_KEY])
    for key, value in means.items():
        if key.startswith("reward_terms."):
            row[key.replace("reward_terms.", "reward_")] = value
    return row


def summarize(episodes: list[Episode]) -> dict[str, Any]:
    """The eval JSON: per-step reward and episode length/return statistics (mean and std over episodes), and for the OP3 court
    ``forward_speed_mean`` (m/s, true pose, averaged over all steps) and ``falls`` (episodes that ended fallen)."""
    if not episodes:
        raise ValueError("no episodes to summarise")
    lengths = np.array([len(e) for e in episodes], np.float64)
    returns = np.array([float(np.sum(e.rewards)) for e in episodes])
    # The paper's Table 2 reports "mean ± std over episodes": each episode's own per-step reward is one sample.
    per_step = np.array([float(np.mean(e.rewards)) if len(e) else 0.0 for e in episodes])
    out: dict[str, Any] = {
        "episodes": len(episodes),
        "steps": int(lengths.sum()),
        "per_step_reward_mean": float(per_step.mean()),
        "per_step_reward_std": float(per_step.std()),
        "episode_length_mean": float(lengths.mean()),
        "episode_length_std": float(lengths.std()),
        "episode_return_mean": float(returns.mean()),
        "episode_return_std": float(returns.std()),
    }
    if all(SPEED_KEY in e.info.get("step_info_mean", {}) for e in episodes):
        weights = lengths / lengths.sum() if lengths.sum() else np.full(len(episodes), 1 / len(episodes))
        speeds = np.array([e.info["step_info_mean"][SPEED_KEY] for e in episodes])
        out["forward_speed_mean"] = float(np.sum(weights * speeds))
        # A fall: the true torso ended past the threshold, or the episode was terminated (the robot's own IMU
        # estimate passed it). The true-pose flag alone misses the terminations where the estimate crosses 60° a
        # step before the true tilt does (about 6% of falls in training).
        out["falls"] = int(sum(bool(e.info.get("final_info", {}).get(FELL_KEY, False))
                               or bool(e.info.get("terminated")) for e in episodes))
    return out
