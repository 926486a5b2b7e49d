"""Exploration noise that is correlated in time: a standard-normal source for the acting policy.

Why: a Gaussian policy explores with an independent draw every 50 ms. For a walking robot that is mostly jitter —
the exponential action filter averages it away before the servos see it — while a step needs a joint to move
one way for a quarter of a second or more. Noise whose power spectrum falls as 1/f^β (β = 1, "pink") keeps the
per-step variance the policy asks for but moves it to low frequencies, so exploration makes slow, sizeable
excursions. Eberhard et al., "Pink Noise Is All You Need: Colored Noise Exploration in Deep Reinforcement
Learning" (ICLR 2023) found pink noise better than white and than Ornstein-Uhlenbeck noise across MuJoCo
locomotion tasks for off-policy agents, MPO among them. Off-policy learning (DMPO) does not care where the
actions came from, so the learner is unchanged; β = 0 gives back the paper's i.i.d. noise exactly.

The sequences come from ``colorednoise`` (Timmer & König's FFT method), a whole chunk at a time per action
dimension; a new chunk is drawn at each episode start (episodes are independent) and when a chunk runs out.
"""

from __future__ import annotations

import numpy as np


class ColoredNoise:
    """N(0, 1) per step and dimension, 1/f^exponent-correlated across the steps of an episode.

    Duck-types the one method of ``np.random.Generator`` that the policy uses (``standard_normal``), so it can be
    handed to ``policy.act`` wherever a generator goes."""

    def __init__(self, exponent: float, action_dim: int, rng: np.random.Generator, chunk_steps: int = 1000):
        if not 0.0 <= exponent <= 2.0:
            raise ValueError(f"noise exponent must be in [0, 2], got {exponent}")
        self.exponent = float(exponent)
        self.action_dim = int(action_dim)
        self.chunk_steps = int(chunk_steps)
        self._rng = rng
        self._chunk = np.zeros((self.action_dim, 0))
        self._t = 0

    def new_episode(self) -> None:
        self._chunk, self._t = self._draw(), 0

    def _draw(self) -> np.ndarray:
        if self.exponent == 0.0:
            return self._rng.standard_normal((self.action_dim, self.chunk_steps))
        from colorednoise import powerlaw_psd_gaussian

        return powerlaw_psd_gaussian(self.exponent, (self.action_dim, self.chunk_steps), random_state=self._rng)

    def standard_normal(self, size: int | tuple[int, ...], dtype=np.float64) -> np.ndarray:
        """This step's noise vector (``size`` must be the action dimension)."""
        if int(np.prod(size)) != self.action_dim:
            raise ValueError(f"noise is for {self.action_dim} action dimensions, asked for {size}")
        if self._t >= self._chunk.shape[1]:
            self.new_episode()
        x = self._chunk[:, self._t]
        self._t += 1
        return x.astype(dtype).reshape(size)
