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

The size of the acting noise can be set apart from the policy's σ (``Exploration.scale``). Why: with MPO the
policy's σ does two jobs — it sets how far apart the E-step's sampled actions lie (and, through the KL trust
region, how far the mean may move per update: about σ·√(2ε)) and it sets how hard the robot is shaken while it
collects data. On a robot that must stay upright those pull apart: a σ large enough for the learner to move throws
a standing robot over in training while the mean policy stands, so most stored episodes end in falls the
evaluated policy would not have. A scale below 1 acts with scale·σ and leaves the learner's σ as it is; the
learner is off-policy and does not care where the actions came from.

The noise can also fade out as the torso tilts (``Exploration.fade``: full at or below one IMU inclination, none at
or above a larger one, linear between). Why: on a biped the acting noise, not the gait, throws the robot over — the
walk-ready OP3 under σ 0.1 of pink noise falls within seconds with a zero mean action — and a fall costs the rest
of the episode, a get-up and, on hardware, wear. Once the robot tips, more noise teaches nothing but that noise
fells a tipping robot; taking it away lets the policy's own mean try to catch the fall, so the stored data show
what the evaluated policy does in exactly the states that decide falls. Exploration where the robot is steady is
untouched. The gate reads the env's ``info["inclination"]`` (the IMU's estimate, the same number the fall detector
uses), so it runs unchanged on the real robot; the learner is off-policy and is not told.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from wildwalk.errors import WildwalkError


@dataclasses.dataclass(frozen=True)
class Exploration:
    """How an actor explores: the noise's colour (power ∝ 1/f^exponent) and its size as a multiple of the policy's
    σ. The default (white, 1) is the paper's: a plain sample of the Gaussian policy."""

    exponent: float = 0.0
    scale: float = 1.0
    fade: tuple[float, float] | None = None  # (full at or below, none at or above) the torso's inclination, rad

    def __post_init__(self) -> None:
        if isinstance(self.exponent, bool) or not isinstance(self.exponent, int | float) or not 0.0 <= self.exponent <= 2.0:
            raise ValueError(f"noise exponent must be in [0, 2], got {self.exponent!r}")
        if isinstance(self.scale, bool) or not isinstance(self.scale, int | float) or not 0.0 < self.scale <= 4.0:
            raise ValueError(f"noise scale must be in (0, 4] (a multiple of the policy's σ), got {self.scale!r}")
        if self.fade is not None:
            lo, hi = self.fade
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi <= math.pi / 2):
                raise ValueError(f"noise fade must be two inclinations 0 < full < none <= 90 degrees, got {self.fade!r}")

    def gain(self, info: Mapping[str, Any]) -> float:
        """How much of the acting noise to use on the next step, from the step's ``info`` (1 without a fade)."""
        if self.fade is None:
            return 1.0
        if "inclination" not in info:
            raise WildwalkError("dmpo.noise_fade_from_deg fades the acting noise by the torso's inclination, and "
                                "this env does not report info['inclination'] (only the OP3 task does): set it to 0")
        lo, hi = self.fade
        return float(min(1.0, max(0.0, (hi - float(info["inclination"])) / (hi - lo))))

    def source(self, action_dim: int, rng: np.random.Generator):
        """What the acting policy draws its per-step N(0, 1) from: ``rng`` itself for the paper's noise (so its
        random stream is exactly a plain Gaussian policy's), else a :class:`ColoredNoise` on ``rng``."""
        if self.exponent == 0.0 and self.scale == 1.0 and self.fade is None:
            return rng
        return ColoredNoise(self.exponent, action_dim, rng, scale=self.scale)


class ColoredNoise:
    """N(0, scale²) per step and dimension, 1/f^exponent-correlated across the steps of an episode.

    Duck-types the one method of ``np.random.Generator`` that the policy uses (``standard_normal``), so it can be
    handed to ``policy.act`` wherever a generator goes; the policy multiplies it by its σ, so ``scale`` is the
    acting noise's size relative to the policy's."""

    def __init__(self, exponent: float, action_dim: int, rng: np.random.Generator, chunk_steps: int = 1000,
                 scale: float = 1.0):
        Exploration(exponent, scale)  # the one check of both
        self.exponent = float(exponent)
        self.scale = float(scale)
        self.action_dim = int(action_dim)
        self.chunk_steps = int(chunk_steps)
        self._rng = rng
        self.gain = 1.0  # the actor sets this before each step (Exploration.gain); multiplies the step's noise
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
        x = self.scale * self.gain * self._chunk[:, self._t]
        self._t += 1
        return x.astype(dtype).reshape(size)
