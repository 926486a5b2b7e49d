"""The settings ``wildwalk train`` starts an OP3 run with when no ``--config`` names others: one preset per agent.

Why presets at all: the dataclass defaults (``DMPOConfig``, ``TaskConfig``, ``ReplayConfig``) are the paper's
settings — what ``experiments/paper.json`` asks for — and with them reset-free training in simulation has never
produced a walker here (docs/learning.md, sessions 1–4). What the agents start with instead is the best recipe
measured so far on reset-free training (stand-up resets and a random turn only; nothing privileged), on three
seeds each (docs/learning.md, sessions 4–10):

- a policy std of 0.1 with pink (1/f) exploration noise: σ 0.5 throws the robot over;
- 256-256 networks, a LayerNorm'd critic at learning rate 3e-4, the M-step's mean bound ε_mean 0.0625 (the
  paper's 0.0025 at σ 0.1 moves the mean five times slower in action units than at σ 0.5 and binds every step);
- the exact update-to-data ratio (actors wait for the learner in simulation), 1 SGD step per env step for the
  proprioceptive agents; the vision agent's 0.5 is what its learner affords on the 2-core machine (300k env steps
  in 1.6 h) — learning is SGD-bound there, so a faster machine should raise it (``--sgd-per-env-step 1``);
- mirrored transitions (DUP, half of every batch), a gait clock (0.6 s) and a penalty on the torso's roll and
  pitch rate, the reward paid on the feet only and a fall penalty of 20;
- two actors (two robot draws) and a checkpoint every 10k env steps, all kept, so the best policy can be picked by
  ``wildwalk eval`` afterwards (the checkpoints of one run swing between faster-and-falling and slower).

The blind agent adds the sensor-only and open-loop aids of ``_BLIND`` below.

Measured as ``experiments/blind_reset_free_mirror.json`` (pose), ``experiments/blind_reset_free_aboutface.json``
(blind) and ``experiments/vision_reset_free.json`` (those files
stay as the records of the runs that used them; these presets are what new runs get and may move on).

A preset is plain data in the sections of :class:`wildwalk.config.RunConfig`; ``--config FILE`` replaces it
(the file's sections on top of the paper's defaults) and flags override either.
"""

from __future__ import annotations

import copy

from wildwalk.config import RunConfig
from wildwalk.errors import ConfigError
from wildwalk.task.config import AGENTS

# Shared by the three agents: the reset-free protocol, the reward and the learner (see the module docstring).
_RESET_FREE = {
    "train": {"actors": 2, "keep_checkpoints": 0, "checkpoint_every_steps": 10_000},
    "replay": {"sgd_per_env_step": 1.0, "actors_wait": True},
    "dmpo": {"init_policy_std": 0.1, "exploration_noise_exponent": 1.0, "critic_learning_rate": 3e-4,
             "critic_hidden": [256, 256], "policy_hidden": [256, 256], "critic_layer_norm": True,
             "epsilon_mean": 0.0625, "mirror_probability": 0.5},
    "task": {"reset_mode": "standup", "reset_turn": "random", "fall_penalty": 20.0, "w_velocity": 3.0,
             "max_reward_speed": 0.25, "stance_gates_upright": True, "clock_period_s": 0.6, "w_tilt_rate": 0.05},
}

# What the blind agent adds (the measurements behind it: docs/learning.md): an action range that grows from
# ±0.5 of each joint's reach about walk-ready to the whole range at 90k (APRL), a pessimistic pair of critics, the
# acting noise faded out as the torso tilts from 9° to 15°, a stepping rhythm with a stride under the actions (zero
# actions walk), and an about-face (150-180°) after each get-up so that the robot restarts walking away from the
# wall it fell at. All of it is sensor-only or open-loop: the same code runs on the real OP3. Not yet measured on
# the pose and vision agents, which keep the shared recipe.
_BLIND = {
    "train": {"action_reach_ramp": ["0.5@30000", "0.625@50000", "0.75@70000", "0.875@90000"]},
    "dmpo": {"num_critics": 2, "noise_fade_from_deg": 9.0, "noise_fade_to_deg": 15.0},
    "task": {"turn_min_deg": 150.0, "gait_lift": 0.25, "gait_sway": 0.06, "gait_swing": 0.12},
}

# What the vision agent changes: DrQ shifts of 4 px, the encoder's space-to-depth stem at 4× (every pixel kept,
# the convolutions on 16× fewer positions) and the ratio its learner affords on two CPU cores.
_VISION = {
    "replay": {"sgd_per_env_step": 0.5},
    "dmpo": {"image_shift": 4, "encoder_stem_factor": 4},
}


def _merged(base: dict, extra: dict) -> dict:
    out = copy.deepcopy(base)
    for section, values in extra.items():
        out.setdefault(section, {}).update(values)
    return out


PRESETS: dict[str, dict[str, dict]] = {
    "blind": _merged(_RESET_FREE, _merged(_BLIND, {"train": {"agent": "blind"}})),
    "pose": _merged(_RESET_FREE, {"train": {"agent": "pose"}}),
    "vision": _merged(_RESET_FREE, _merged(_VISION, {"train": {"agent": "vision"}})),
}


def preset(agent: str) -> dict[str, dict]:
    """The preset of ``agent`` (a fresh copy: callers may change it)."""
    if agent not in PRESETS:
        raise ConfigError("train.agent", agent, " | ".join(AGENTS))
    return copy.deepcopy(PRESETS[agent])


def starting_config(env: str, agent: str) -> RunConfig:
    """What a new run starts from before flags: the agent's preset on the OP3 court, the defaults elsewhere
    (DMPO on a Gymnasium task stays the general learner the defaults describe)."""
    if env != "op3-court":
        return RunConfig()
    return RunConfig.from_dict(preset(agent))
