"""Ground-truth walking metrics of evaluation episodes: where the robot went, how far, how often it fell or hit a wall.

Why a wrapper: the OP3 court reports PRIVILEGED true state per step in ``info["eval"]`` (position, yaw, true
forward speed, wall contact, fall flag), but an :class:`~wildwalk.types.Episode` keeps only the per-step means of
scalars. :class:`TrajectoryRecorder` keeps the whole path, so the same evaluation episodes that
:func:`wildwalk.training.evaluation.summarize` summarises also give distance, wall contacts and the top-down
trajectories of Figures 3 and 6. These numbers are for reports and figures only: never reward, never observation.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium
import numpy as np


@dataclasses.dataclass
class Trajectory:
    """One episode's true path (PRIVILEGED): ``xy`` (T+1, 2) m, ``yaw`` (T+1,) rad, per step ``forward_speed`` m/s,
    ``wall_contact`` flags and ``reward``; ``fell`` at the end; ``dt`` seconds per control step."""

    xy: np.ndarray
    yaw: np.ndarray
    forward_speed: np.ndarray
    wall_contact: np.ndarray
    reward: np.ndarray
    fell: bool
    dt: float

    @property
    def duration_s(self) -> float:
        return len(self.reward) * self.dt

    @property
    def distance(self) -> float:
        """Path length over the floor (m)."""
        return float(np.sum(np.linalg.norm(np.diff(self.xy, axis=0), axis=1))) if len(self.xy) > 1 else 0.0

    @property
    def contact_onsets(self) -> np.ndarray:
        """Step indices where a wall contact begins (touching on step i, not on step i-1)."""
        c = np.asarray(self.wall_contact, bool)
        return np.flatnonzero(c & ~np.concatenate([[False], c[:-1]]))

    def fell_at_wall(self, window_s: float) -> bool:
        """Whether the episode ended in a fall with the robot touching a wall in its last ``window_s`` seconds."""
        k = max(1, int(round(window_s / self.dt)))
        return bool(self.fell and np.any(np.asarray(self.wall_contact, bool)[-k:]))

    @property
    def first_contact_xy(self) -> np.ndarray | None:
        onsets = self.contact_onsets
        return self.xy[onsets[0] + 1] if len(onsets) else None

    @property
    def turn_rate(self) -> float:
        """Mean yaw rate (rad/s, positive = turning left): which way the policy tends to turn."""
        if len(self.yaw) < 2:
            return 0.0
        return float(np.sum(np.diff(np.unwrap(self.yaw))) / self.duration_s)

    def to_dict(self) -> dict[str, Any]:
        first = self.first_contact_xy
        return {"xy": np.round(self.xy, 4).tolist(), "yaw": np.round(self.yaw, 4).tolist(),
                "wall_contact": np.asarray(self.wall_contact, bool).tolist(), "fell": bool(self.fell),
                "dt": self.dt, "distance": self.distance, "duration_s": self.duration_s,
                "first_contact_xy": None if first is None else first.tolist()}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Trajectory:
        contact = np.asarray(d["wall_contact"], bool)
        return cls(xy=np.asarray(d["xy"], float).reshape(-1, 2), yaw=np.asarray(d["yaw"], float),
                   forward_speed=np.full(len(contact), np.nan), wall_contact=contact,
                   reward=np.full(len(contact), np.nan), fell=bool(d["fell"]), dt=float(d["dt"]))


# A fall this soon after touching a wall is counted as a fall at the wall: about two steps of a 0.6 s gait cycle,
# long enough for a push from the wall to tip the robot over, short enough not to blame a wall met long before.
FALL_AT_WALL_WINDOW_S = 1.5


class TrajectoryRecorder(gymnasium.Wrapper):
    """Records every episode's true path from ``info["eval"]`` into :attr:`trajectories` (one per reset)."""

    def __init__(self, env: gymnasium.Env):
        super().__init__(env)
        self.trajectories: list[Trajectory] = []
        self._current: dict[str, list] | None = None
        self._dt = float(env.unwrapped.robot.control_dt)

    def reset(self, **kwargs):
        self._finish()
        obs, info = self.env.reset(**kwargs)
        ev = info["eval"]
        self._current = {"xy": [np.asarray(ev["position"][:2], float)], "yaw": [float(ev["yaw"])],
                         "speed": [], "contact": [], "reward": [], "fell": bool(ev["fell"])}
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        ev, cur = info["eval"], self._current
        cur["xy"].append(np.asarray(ev["position"][:2], float))
        cur["yaw"].append(float(ev["yaw"]))
        cur["speed"].append(float(ev["forward_speed"]))
        cur["contact"].append(bool(ev["wall_contact"]))
        cur["reward"].append(float(reward))
        cur["fell"] = bool(ev["fell"])
        return obs, reward, terminated, truncated, info

    def _finish(self) -> None:
        cur, self._current = self._current, None
        if cur is not None and cur["reward"]:
            self.trajectories.append(Trajectory(
                xy=np.stack(cur["xy"]), yaw=np.asarray(cur["yaw"]), forward_speed=np.asarray(cur["speed"]),
                wall_contact=np.asarray(cur["contact"], bool), reward=np.asarray(cur["reward"]), fell=cur["fell"],
                dt=self._dt))

    def finished(self) -> list[Trajectory]:
        """All trajectories so far, including the episode in progress (call after the last episode ends)."""
        self._finish()
        return list(self.trajectories)

    def close(self):
        self._finish()
        return super().close()


def trajectory_summary(trajectories: list[Trajectory], falls: int) -> dict[str, Any]:
    """What the eval JSON adds to :func:`~wildwalk.training.evaluation.summarize` on the court: distance walked
    (path length, m), falls per minute of episode time (``falls`` is summarize's count, so both agree), wall
    contacts (onsets) per episode and per minute, the fraction of steps touching a wall, the mean yaw rate
    (rad/s, positive = left), which says on which side a wall tests the policy's reaction (Figure 6), and its size
    per episode whichever the side (how tightly the policy circles); and how many
    falls came with a wall contact in their last FALL_AT_WALL_WINDOW_S — whether a blind walker falls from walking
    or from meeting the walls it cannot see, which no reward-side number tells apart."""
    if not trajectories:
        return {}
    minutes = sum(t.duration_s for t in trajectories) / 60.0
    distances = np.array([t.distance for t in trajectories])
    contacts = np.array([len(t.contact_onsets) for t in trajectories])
    steps = sum(len(t.wall_contact) for t in trajectories)
    return {
        "distance_mean": float(distances.mean()),
        "distance_std": float(distances.std()),
        "falls_per_minute": float(falls / minutes) if minutes > 0 else 0.0,
        "wall_contacts": int(contacts.sum()),
        "wall_contacts_mean": float(contacts.mean()),
        "wall_contacts_per_minute": float(contacts.sum() / minutes) if minutes > 0 else 0.0,
        "wall_contact_fraction": float(sum(int(t.wall_contact.sum()) for t in trajectories) / max(steps, 1)),
        "turn_rate_mean": float(np.mean([t.turn_rate for t in trajectories])),
        # Per episode, whichever way: a blind walker keeps off walls it cannot see only by circling (the shipped
        # walker ~0.46 rad/s), and a mirror-symmetric policy may circle either way, which the signed mean hides.
        "turn_rate_abs_mean": float(np.mean([abs(t.turn_rate) for t in trajectories])),
        "falls_at_wall": int(sum(t.fell_at_wall(FALL_AT_WALL_WINDOW_S) for t in trajectories)),
        "duration_s": float(minutes * 60.0),
    }


def write_trajectories(path, meta: dict[str, Any], trajectories: list[Trajectory]) -> None:
    """Save an evaluation's paths as JSON beside its summary: ``meta`` (context, court geometry, start pose) and
    one entry per episode — everything the trajectory figures need, with no simulator."""
    import json
    from pathlib import Path

    Path(path).write_text(json.dumps({**meta, "episodes": [t.to_dict() for t in trajectories]}) + "\n")


def read_trajectories(path) -> tuple[dict[str, Any], list[Trajectory]]:
    import json
    from pathlib import Path

    data = json.loads(Path(path).read_text())
    episodes = data.pop("episodes")
    return data, [Trajectory.from_dict(e) for e in episodes]


def add_trajectories(summary: dict[str, Any], env, config, start, side: str, path) -> None:
    """After an evaluation on the court (``env`` a closed :class:`TrajectoryRecorder`): add the ground-truth
    metrics of :func:`trajectory_summary` to ``summary`` and save the paths to ``path`` (named in the summary as
    ``trajectories``). Other envs have no true pose: nothing is added."""
    from wildwalk.eval.contexts import court_geometry, get_eval_context

    if not isinstance(env, TrajectoryRecorder):
        return
    trajectories = env.finished()
    summary.update(trajectory_summary(trajectories, int(summary.get("falls", 0))))
    context = get_eval_context(summary["context"])
    if context.wall_reaction:
        summary["wall_side"] = side
    meta = {"context": context.name, "label": context.label, "court": court_geometry(config, context),
            "start_pose": list(start) if start is not None else None, "checkpoint": summary.get("checkpoint"),
            "env_steps": summary.get("env_steps")}
    write_trajectories(path, meta, trajectories)
    summary["trajectories"] = path.name


@dataclasses.dataclass(frozen=True)
class TrainingEpisodeTruth:
    """A simulated training episode's ground truth beside what training was paid, from its stored info (the
    simulator's per-step means are kept there; a real robot's episodes have none)."""

    policy_version: int
    steps: int
    wall_share: float  # share of its steps touching a wall
    paid_speed: float  # the reward's velocity term, m/s (the no-slip estimate, gated and clipped)
    true_speed: float  # the simulator's forward speed, m/s
    terminated: bool


def training_episode_truths(run_dir) -> list[TrainingEpisodeTruth]:
    """Every simulated training episode of ``run_dir/episodes`` (evaluation and invalid episodes left out)."""
    import json
    from pathlib import Path

    out = []
    for path in sorted((Path(run_dir) / "episodes").glob("*.npz")):
        with np.load(path) as data:
            info = json.loads(bytes(data["info"]).decode())
        means = info.get("step_info_mean") or {}
        if info.get("eval") or info.get("invalid") or "eval.wall_contact" not in means:
            continue
        out.append(TrainingEpisodeTruth(int(info["policy_version"]), int(info["final_info"]["steps"]),
                                        float(means["eval.wall_contact"]), float(means["reward_terms.velocity"]),
                                        float(means["eval.forward_speed"]), bool(info["terminated"])))
    return out
