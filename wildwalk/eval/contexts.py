"""Evaluation contexts: the conditions the paper tests a trained policy under, each a way to build the eval env.

The simulator's own contexts (:data:`wildwalk.sim.locations.CONTEXTS`: ``nominal``, ``extra-wall``,
``black-floor``, ``robot3``) change the court or the robot. The paper's wall-reaction test (Figure 6) also fixes
the start: the robot begins beside the extra wall, with the wall on the side it tends to turn to, and the same
start is repeated with the wall removed. Those two are ``wall-reaction`` and ``wall-reaction-open`` here; every
episode of them starts at that pose (teleport resets), so the pair differs only in the wall.

Which side: the policy's turning bias, measured as the mean true yaw rate of its ``nominal`` evaluation
(``turn_rate_mean``, positive = left); the paper's robot turned right, which is the default without one.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from wildwalk.builders import run_context, run_location
from wildwalk.config import RunConfig, evaluation_config
from wildwalk.errors import ConfigError

SIDES = ("right", "left")
WALL_OFFSET = 0.35  # m from the wall's centre line to the start position (the OP3 is ~0.2 m wide)
ALONG_WALL = 0.3  # m from the wall's free end, measured along it


@dataclasses.dataclass(frozen=True)
class EvalContext:
    """One evaluation condition: the simulator context it runs in, its row label in Table 2, and whether it is a
    fixed-start wall-reaction episode (``removed_wall``: the wall exists only as a marker in figures)."""

    name: str
    sim_context: str
    label: str
    wall_reaction: bool = False
    removed_wall: bool = False
    in_table: bool = True  # a row of Table 2 (the paper's contexts); False: a diagnostic evaluated on request only


EVAL_CONTEXTS: dict[str, EvalContext] = {
    c.name: c
    for c in (
        EvalContext("nominal", "nominal", "Nominal (training court)"),
        EvalContext("extra-wall", "extra-wall", "Extra wall (unseen in training)"),
        EvalContext("black-floor", "black-floor", "Black floor"),
        EvalContext("robot3", "robot3", "Robot 3 (worn, recalibrated)"),
        EvalContext("wall-reaction", "extra-wall", "Wall reaction: wall present", wall_reaction=True),
        EvalContext("wall-reaction-open", "nominal", "Wall reaction: wall removed", wall_reaction=True,
                    removed_wall=True),
        EvalContext("open", "open", "Open floor (walls 8 m farther out)", in_table=False),
    )
}  # fmt: skip
# The contexts of Table 2 (``wildwalk eval --all-contexts``, the run report), in its row order.
TABLE2_CONTEXTS: tuple[str, ...] = tuple(name for name, c in EVAL_CONTEXTS.items() if c.in_table)


def get_eval_context(name: str) -> EvalContext:
    if name not in EVAL_CONTEXTS:
        raise ConfigError("context", name, " | ".join(EVAL_CONTEXTS))
    return EVAL_CONTEXTS[name]


def _court_layout(config, sim_context: str = "extra-wall"):
    """The court layout of this run's location in a simulator context; by default *with* the extra wall (for the
    start pose and for figures)."""
    from wildwalk.sim.arena import make_layout
    from wildwalk.sim.locations import get_context, get_location

    return make_layout(get_location(run_location(config)), get_context(sim_context), config.sim.court_size)


def wall_reaction_start(layout, side: str) -> tuple[float, float, float]:
    """(x, y, heading): beside the extra wall, ``ALONG_WALL`` from its free end, facing along it towards the court
    wall it is attached to, with the wall ``WALL_OFFSET`` away on the robot's ``side``."""
    if side not in SIDES:
        raise ConfigError("side", side, " | ".join(SIDES))
    attached, free = (np.asarray(p, float) for p in layout.extra_wall)
    u = (attached - free) / np.linalg.norm(attached - free)  # walking direction
    heading = math.atan2(u[1], u[0])
    right = np.array([math.sin(heading), -math.cos(heading)])
    towards_wall = right if side == "right" else -right
    xy = free + ALONG_WALL * u - WALL_OFFSET * towards_wall
    return float(xy[0]), float(xy[1]), float(heading)


def turning_side(turn_rate: float | None) -> str:
    """The side a policy turns to, from its mean yaw rate (positive = left); the paper's right without one."""
    return "left" if turn_rate is not None and turn_rate > 0 else "right"


def nominal_turn_rate(run_dir: Path) -> float | None:
    """``turn_rate_mean`` of the newest ``nominal`` evaluation saved in ``RUN/eval/``, if any."""
    for path in sorted((run_dir / "eval").glob("nominal-*.json"), reverse=True):
        if path.name.endswith(".trajectories.json"):
            continue
        value = json.loads(path.read_text()).get("turn_rate_mean")
        if value is not None:
            return float(value)
    return None


def court_geometry(config, context: EvalContext) -> dict[str, Any]:
    """Walls to draw for ``context`` (from the arena's layout): court half sizes, the extra wall if present, and
    the removed wall of ``wall-reaction-open`` (drawn as a marker where it would be)."""
    court = _court_layout(config, context.sim_context)
    wall = [list(p) for p in _court_layout(config).extra_wall]
    sim_has_wall = context.sim_context == "extra-wall"
    return {"half_x": court.half_x, "half_y": court.half_y, "extra_wall": wall if sim_has_wall else None,
            "removed_wall": wall if context.removed_wall else None}


def as_named_robot(config: RunConfig) -> RunConfig:
    """The config for a run shown or evaluated on a *named* context's robot. The context names the robot (robot3:
    the worn robot, its own wear); a run's calibration (``wildwalk calibrate``'s kp_scale ... joint_offsets)
    describes the simulator it trains in, so applying both would wear robot3 twice: the calibration is dropped."""
    if config.sim is None:
        return config
    return dataclasses.replace(config, sim=config.sim.uncalibrated())


def eval_setup(config: RunConfig, name: str | None, side: str = "right"
               ) -> tuple[RunConfig, EvalContext, tuple[float, float, float] | None]:
    """How to build the OP3 court's env for evaluation context ``name`` (None: the run's training context): the
    config to build it from (a wall-reaction context fixes every episode's start: teleport resets to that pose; a
    named context's robot carries no calibration of the run's), the context, and that start pose (None for the
    other contexts)."""
    context = get_eval_context(name or run_context(config))
    config = evaluation_config(config)
    if name is not None:  # without a name: the run's own training simulator, calibration included
        config = as_named_robot(config)
    start = None
    if context.wall_reaction:
        start = wall_reaction_start(_court_layout(config), side)
        config = config.replace("sim", start_pose=start).replace("task", reset_mode="teleport")
    return config, context, start
