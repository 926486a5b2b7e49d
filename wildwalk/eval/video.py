"""An MP4 of a trained policy walking: what its camera sees (left) beside a camera following it (right).

Why these two views: the egocentric frame, shown at the resolution the policy gets it and enlarged without
smoothing, is the policy's whole view of the world; the third-person view shows what the body does with it. The
episode is an ordinary evaluation episode (mean action, :func:`~wildwalk.eval.evaluate.make_eval_env`, so any
evaluation context works), recorded by a wrapper that renders both views after every reset and step and streams
them to imageio-ffmpeg (H.264, 20 frames per second: real time at the 20 Hz control rate).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np

from wildwalk.errors import WildwalkError

HEIGHT = 320  # px; with a 64x64 camera the egocentric view is enlarged 5x; both sizes divide by 16 (H.264 blocks)
THIRD_PERSON_WIDTH = 480


def side_by_side(robot, height: int = HEIGHT, width: int = THIRD_PERSON_WIDTH) -> np.ndarray:
    """One video frame (height, height + width, 3) uint8 from a simulated robot's current state (PRIVILEGED
    viewpoint on the right)."""
    ego = robot.render_egocentric()
    scale = max(1, height // ego.shape[0])
    ego = np.repeat(np.repeat(ego, scale, axis=0), scale, axis=1)
    pad = height - ego.shape[0]
    if pad > 0:  # a camera size that does not divide the height: centre it on black
        ego = np.pad(ego, ((pad // 2, pad - pad // 2), (pad // 2, pad - pad // 2), (0, 0)))
    return np.concatenate([ego[:height, :height], robot.render_third_person(width, height)], axis=1)


class FrameRecorder(gymnasium.Wrapper):
    """Passes every rendered frame (after reset and after each step) to ``sink``."""

    def __init__(self, env: gymnasium.Env, sink: Callable[[np.ndarray], Any]):
        super().__init__(env)
        self._sink = sink
        self.frames = 0

    def _capture(self) -> None:
        self._sink(side_by_side(self.env.unwrapped.robot))
        self.frames += 1

    def reset(self, **kwargs):
        out = self.env.reset(**kwargs)
        self._capture()
        return out

    def step(self, action):
        out = self.env.step(action)
        self._capture()
        return out


def record_video(run_dir: Path, out: Path, context: str | None = None, seed: int = 12345,
                 max_steps: int | None = None, fps: int = 20) -> dict[str, Any]:
    """Record one evaluation episode of the run's latest policy to ``out`` (MP4); returns what was recorded."""
    import imageio.v2 as imageio

    from wildwalk.actor import Actor
    from wildwalk.builders import load_policy, run_context
    from wildwalk.eval.contexts import nominal_turn_rate, turning_side
    from wildwalk.eval.evaluate import load_run_config, make_eval_env

    run_dir = Path(run_dir)
    config = load_run_config(run_dir)
    if config.train.env != "op3-court":
        raise WildwalkError("videos need the simulated OP3 court (this run trained on " + config.train.env + ")")
    env, _ = make_eval_env(config, context, seed, turning_side(nominal_turn_rate(run_dir)))
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    # ffmpeg is started before JAX loads (with the policy): forking a process that runs JAX threads can deadlock
    writer = imageio.get_writer(out, fps=fps, codec="libx264", quality=7, macro_block_size=16,
                                ffmpeg_log_level="error")
    try:
        policy, counters, ckpt = load_policy(run_dir, config, env)
        env_steps = counters.get("env_steps")
        recorder = FrameRecorder(env, writer.append_data)
        actor = Actor(recorder, policy, None, actor_id="video", seed=seed, max_episode_steps=max_steps)
        episode = actor.run_episode(deterministic=True)
    finally:
        writer.close()
        env.close()
    return {"path": str(out), "frames": recorder.frames, "fps": fps, "episode_length": len(episode),
            "episode_return": float(np.sum(episode.rewards)), "checkpoint": ckpt.name, "env_steps": env_steps,
            "context": context or run_context(config)}
