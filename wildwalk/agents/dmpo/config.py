"""Every DMPO hyperparameter in one frozen dataclass.

Defaults are the settings DeepMind used for DMPO on the OP3 (NeRF2Real Table VI, the same DMPO code as the paper
this project implements: Bloesch et al., CoRL 2021). Network sizes are not given there; ours follow Acme's
DMPO defaults for the MLPs and IMPALA's ResNet for the image encoder.
"""

from __future__ import annotations

import dataclasses
import math

from wildwalk.errors import ConfigError


CRITIC_BOOTSTRAPS = ("policy", "mean")


@dataclasses.dataclass(frozen=True)
class DMPOConfig:
    # --- optimisation -------------------------------------------------------------------------------------------
    policy_learning_rate: float = 1e-4
    critic_learning_rate: float = 1e-4  # also trains the image encoder (the policy never does)
    dual_learning_rate: float = 1e-2  # temperature and Lagrange multipliers
    max_grad_norm: float = 40.0  # per optimiser (policy, critic, duals)
    adam_beta1: float = 0.9  # Adam's first-moment decay for the policy and the critic (CrossQ: 0.5); duals keep 0.9
    policy_update_period: int = 1  # learner steps per policy (and dual) update; the critic: every step (CrossQ: 3)
    batch_size: int = 32
    target_policy_update_period: int = 25  # learner steps between hard copies online -> target
    target_critic_update_period: int = 100  # the target critic includes the target image encoder

    # --- returns (replay computes n-step sums from these; the learner only sees reward and discount) ------------
    n_step: int = 5
    discount: float = 0.99

    # --- MPO policy improvement -----------------------------------------------------------------------------------
    num_samples: int = 20  # actions sampled from the target policy per state
    epsilon: float = 0.1  # KL bound of the non-parametric E-step distribution
    epsilon_mean: float = 0.0025  # per-dimension KL bound on the mean (M-step)
    epsilon_stddev: float = 1e-6  # per-dimension KL bound on the standard deviation (M-step)
    action_penalization: bool = True  # MO-MPO-style second objective: stay inside [-1, 1]
    epsilon_penalty: float = 0.001  # KL bound of the action-penalty objective
    init_temperature: float = 10.0  # also for the action-penalty temperature
    init_alpha_mean: float = 10.0
    init_alpha_stddev: float = 1000.0
    min_dual_param: float = -18.0  # duals are softplus(x) + 1e-8 with x floored here: they never collapse to 0
    # Which bootstrap states o' the policy is improved at. True (Acme's MPO, the paper's): all of them. False: not
    # at terminal ones (the batch's discount is 0 there). Why it can matter: a terminal o' of a legged robot is a
    # fall, and the critic is never fitted at a fallen state (no action is taken there), so the E-step's scores
    # there are whatever the network extrapolates, and the M-step still pulls the policy's shared weights toward
    # them. With the n-step return every episode's last n transitions end in its terminal state: n / (episode
    # length) of the replay, large while episodes last a few seconds (the `terminal_fraction` metric shows it).
    improve_at_terminal: bool = True

    # --- how the learner runs (not the algorithm: the same updates either way) ------------------------------------
    # SGD steps per jit-compiled call (a lax.scan over pre-sampled batches): Python, dispatch and host-to-device
    # overhead once per call instead of once per step. The rate limiter grants steps in these chunks.
    steps_per_call: int = 8

    # --- distributional critic ------------------------------------------------------------------------------------
    # What the critic's n-step target bootstraps from at o': "policy", the mixture over the N actions sampled from
    # the target policy (the paper's DMPO: the value of the stochastic policy that collects the data), or "mean",
    # the target policy's mean action (the value of acting with a now and with the policy's mean afterwards, as
    # deterministic-policy learners bootstrap: TD3, DDPG). Why "mean" can matter: evaluation and a deployed policy
    # act with the mean, and where the acting noise is what throws the robot over (a standing OP3 under σ 0.1 pink
    # noise falls within seconds), "policy" prices every future step's noise into each state's value, so a gait
    # that is safe without noise looks as risky as its noisy rollouts. The E-step's samples are unchanged.
    critic_bootstrap: str = "policy"
    num_atoms: int = 51
    v_min: float = -150.0
    v_max: float = 150.0

    # --- networks -------------------------------------------------------------------------------------------------
    encoder_channels: tuple[int, ...] = (16, 32, 32)  # one IMPALA block per entry (conv, max-pool /2, 2 res blocks)
    encoder_res_blocks: int = 2
    encoder_embedding: int = 256
    # What the encoder does to the image first: "space_to_depth" (lossless 2x2 patches -> channels, 64x64x6 ->
    # 32x32x24; about 4x fewer conv FLOPs), "avg_pool" (lossy, cheapest) or "none" (full resolution, slowest).
    encoder_stem: str = "space_to_depth"
    encoder_stem_factor: int = 2
    # Share of each batch's transitions (o, a, o') the learner reflects left-right (0 = off; 0.5: DUP's half),
    # for an environment that provides its mirror (the OP3 court: wildwalk.task.mirror; see augment.py).
    mirror_probability: float = 0.0
    image_shift: int = 0  # DrQ random shift of the learner's images by up to this many pixels (0 = off; see augment.py)
    policy_hidden: tuple[int, ...] = (256, 256, 256)
    critic_hidden: tuple[int, ...] = (512, 512, 256)
    critic_layer_norm: bool = False  # LayerNorm in every critic layer (for update-to-data ratios well above 1)
    # The target critic's bootstrap and E-step scores use dropout too, as in DroQ (Hiraoka et al. 2022).
    critic_dropout: float = 0.0  # dropout rate in every critic layer while it learns (DroQ: 0.01 with LayerNorm)
    # CrossQ (Bhatt, Palenicek et al., ICLR 2024: at one update per env step as sample-efficient as REDQ and DroQ
    # at twenty): batch renormalisation in the critic instead of LayerNorm, no target critic — the bootstrap and
    # the E-step's scores come from the online critic in one joint training-mode pass over (o, a) and the target
    # policy's samples at o' (networks.JointBatchRenorm says how the two are pooled). The target *policy* stays:
    # MPO's trust region is measured against it. Their other settings are one flag each: ``critic_hidden`` 2048
    # wide, ``adam_beta1`` 0.5, ``critic_learning_rate`` 1e-3, ``policy_update_period`` 3.
    critic_batch_renorm: bool = False  # CrossQ's critic: batch renorm, no target critic (with critic_layer_norm false)
    # A pessimistic ensemble of critics (REDQ, Chen et al. 2021; with 2 critics and a minimum over both, TD3's
    # clipped double Q): ``num_critics`` critics with their own initialisations, one vmapped stack of parameters,
    # all fitted to one target. That target bootstraps, per sampled action, from whichever of ``critic_min_over``
    # members drawn at random (afresh every step) values it lower; the E-step scores each sample with the mean
    # over every member. Why: a single critic's error is as often upward as downward, and MPO improves the policy
    # toward exactly the actions it overrates; on the OP3 those are the risky gaits whose fall is still seconds
    # away (docs/learning.md: critic calibration). The minimum of two independent estimates prices that risk.
    # Cost: about num_critics times the critic's FLOPs.
    num_critics: int = 1  # 1 = the paper's single critic
    critic_min_over: int = 2  # members the bootstrap takes its minimum over (REDQ's M; at most num_critics)
    batch_renorm_momentum: float = 0.01  # of the running averages (CrossQ: 0.01)
    # Plain batch norm first, so that r and d are measured against running averages that mean something.
    batch_renorm_warmup: int = 100_000  # applied learner steps before the renormalisation starts (CrossQ: 100k)
    # Periodic full resets (Nikishin et al. 2022 "The Primacy Bias in Deep RL"; D'Oro et al. 2023 SR-SAC; BRO):
    # every this many applied learner steps, the networks, their targets, the duals and the optimiser moments are
    # drawn afresh as at the start — replay is kept, so the new networks relearn from all data collected so far.
    # Networks trained hard on the first few thousand transitions lose plasticity; at update-to-data ratios above
    # 1 the literature found resets let the extra updates pay off. 0 = never.
    reset_interval: int = 0  # applied learner steps between full network resets (0 = never)
    init_policy_std: float = 0.5  # the policy's standard deviation at initialisation (zero pre-activation)
    min_policy_std: float = 1e-6
    # Exploration noise of the acting policy, per episode: power spectrum ∝ 1/f^exponent. 0 is the paper's white
    # (i.i.d.) Gaussian; 1 is pink noise, temporally correlated (wildwalk.exploration says why).
    exploration_noise_exponent: float = 0.0
    # Below 1 shakes the robot less while it collects data (wildwalk.exploration says why).
    exploration_noise_scale: float = 1.0  # acting noise = this x the policy's std; the learner's std is untouched
    # The acting noise fades out as the torso tilts (the IMU's inclination, info["inclination"] of the OP3 task):
    # all of it at or below noise_fade_from_deg, none at or above noise_fade_to_deg, linear between (degrees; the
    # walk-ready OP3 stands at about 7). Off (0, 0) is the paper's. wildwalk.exploration says why.
    noise_fade_from_deg: float = 0.0
    noise_fade_to_deg: float = 0.0

    @property
    def noise_fade(self) -> tuple[float, float] | None:
        """The fade as (full, none) inclinations in radians, or None when off."""
        if self.noise_fade_to_deg == 0:
            return None
        return (math.radians(self.noise_fade_from_deg), math.radians(self.noise_fade_to_deg))

    def __post_init__(self) -> None:
        for name in ("encoder_channels", "policy_hidden", "critic_hidden"):  # lists from JSON -> tuples
            if isinstance(getattr(self, name), list):
                object.__setattr__(self, name, tuple(getattr(self, name)))
        positive = (
            "policy_learning_rate critic_learning_rate dual_learning_rate max_grad_norm batch_size "
            "target_policy_update_period target_critic_update_period policy_update_period n_step num_samples "
            "epsilon epsilon_mean "
            "epsilon_stddev epsilon_penalty init_temperature init_alpha_mean init_alpha_stddev encoder_res_blocks "
            "encoder_embedding encoder_stem_factor init_policy_std min_policy_std steps_per_call"
        ).split()
        for name in positive:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise ConfigError(name, value, "a finite number > 0")
        for name in ("batch_size", "target_policy_update_period", "target_critic_update_period",
                     "policy_update_period", "n_step",
                     "num_samples", "encoder_res_blocks", "encoder_embedding", "encoder_stem_factor",
                     "steps_per_call"):
            if not isinstance(getattr(self, name), int):
                raise ConfigError(name, getattr(self, name), "a positive integer")
        e = self.exploration_noise_exponent
        if isinstance(e, bool) or not isinstance(e, (int, float)) or not 0.0 <= e <= 2.0:
            raise ConfigError("exploration_noise_exponent", e, "a number in [0, 2] (0 white, 1 pink, 2 red)")
        e = self.exploration_noise_scale
        if isinstance(e, bool) or not isinstance(e, (int, float)) or not 0.0 < e <= 4.0:
            raise ConfigError("exploration_noise_scale", e, "a number in (0, 4] (a multiple of the policy's std)")
        lo, hi = self.noise_fade_from_deg, self.noise_fade_to_deg
        for name, v in (("noise_fade_from_deg", lo), ("noise_fade_to_deg", hi)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ConfigError(name, v, "a number of degrees")
        if (lo, hi) != (0, 0) and not 0 < lo < hi <= 90:
            raise ConfigError("noise_fade_to_deg", hi, f"a number of degrees in (noise_fade_from_deg={lo}, 90], "
                              "with noise_fade_from_deg > 0 (both 0: no fade)")
        if not 0.0 < self.discount <= 1.0:
            raise ConfigError("discount", self.discount, "a number in (0, 1]")
        if not isinstance(self.num_atoms, int) or self.num_atoms < 2:
            raise ConfigError("num_atoms", self.num_atoms, "an integer >= 2")
        if not self.v_min < self.v_max:
            raise ConfigError("v_max", self.v_max, f"a number greater than v_min={self.v_min}")
        for name in ("encoder_channels", "policy_hidden", "critic_hidden"):
            value = getattr(self, name)
            if not value or not all(isinstance(v, int) and v > 0 for v in value):
                raise ConfigError(name, value, "a non-empty tuple of positive integers")
        if isinstance(self.reset_interval, bool) or not isinstance(self.reset_interval, int) or self.reset_interval < 0:
            raise ConfigError("reset_interval", self.reset_interval, "an integer >= 0 (learner steps; 0 = never)")
        if isinstance(self.image_shift, bool) or not isinstance(self.image_shift, int) or self.image_shift < 0:
            raise ConfigError("image_shift", self.image_shift, "an integer >= 0 (pixels; 0 = no augmentation)")
        m = self.mirror_probability
        if isinstance(m, bool) or not isinstance(m, (int, float)) or not 0.0 <= m <= 1.0:
            raise ConfigError("mirror_probability", m, "a number in [0, 1] (0 = no mirrored transitions)")
        d = self.critic_dropout
        if isinstance(d, bool) or not isinstance(d, (int, float)) or not 0.0 <= d < 1.0:
            raise ConfigError("critic_dropout", d, "a number in [0, 1) (0 = no dropout)")
        for name in ("critic_layer_norm", "critic_batch_renorm"):
            if not isinstance(getattr(self, name), bool):
                raise ConfigError(name, getattr(self, name), "true | false")
        if self.critic_batch_renorm and self.critic_layer_norm:
            raise ConfigError("critic_layer_norm", self.critic_layer_norm,
                              "false with critic_batch_renorm (the critic is normalised one way or the other)")
        if self.critic_batch_renorm and self.critic_dropout > 0:
            raise ConfigError("critic_dropout", self.critic_dropout, "0 with critic_batch_renorm (no DroQ dropout "
                              "in CrossQ's critic)")
        for name in ("num_critics", "critic_min_over"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(name, value, "an integer >= 1")
        if self.num_critics > 1 and self.critic_min_over > self.num_critics:
            raise ConfigError("critic_min_over", self.critic_min_over,
                              f"at most num_critics={self.num_critics} (members the bootstrap's minimum is over)")
        if self.num_critics > 1 and self.critic_batch_renorm:
            raise ConfigError("num_critics", self.num_critics, "1 with critic_batch_renorm (CrossQ's joint pass "
                              "has no target critic to take a minimum over)")
        m = self.batch_renorm_momentum
        if isinstance(m, bool) or not isinstance(m, (int, float)) or not 0.0 < m <= 1.0:
            raise ConfigError("batch_renorm_momentum", m, "a number in (0, 1]")
        w = self.batch_renorm_warmup
        if isinstance(w, bool) or not isinstance(w, int) or w < 0:
            raise ConfigError("batch_renorm_warmup", w, "an integer >= 0 (learner steps of plain batch norm)")
        b = self.adam_beta1
        if isinstance(b, bool) or not isinstance(b, (int, float)) or not 0.0 <= b < 1.0:
            raise ConfigError("adam_beta1", b, "a number in [0, 1)")
        if self.critic_bootstrap not in CRITIC_BOOTSTRAPS:
            raise ConfigError("critic_bootstrap", self.critic_bootstrap, " | ".join(CRITIC_BOOTSTRAPS))
        if self.encoder_stem not in ("space_to_depth", "avg_pool", "none"):
            raise ConfigError("encoder_stem", self.encoder_stem, "'space_to_depth', 'avg_pool' or 'none'")

    def replace(self, **changes) -> "DMPOConfig":
        return dataclasses.replace(self, **changes)
