"""The composition root: the one place that turns a :class:`~wildwalk.config.RunConfig` into the things a run
is made of — its environment, its agent (networks + learner), an actor-side policy, and a trained policy loaded
from a run directory.

Why one place: the runners (inline, Ray, gateway robots), evaluation, videos, ``wildwalk show`` and export all need
the same env for the same config and the same networks for the same spaces. Built in one function each, a
setting (the court's location, the camera's image size, which simulator fields the env owns) is resolved once, and
a policy trained by one runner acts identically under any other.

JAX is imported only inside the functions that build networks, so building an env (or importing this module) does
not pay for it.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Callable

import gymnasium

from wildwalk.config import RunConfig, action_reach_stages, court_stages
from wildwalk.envs import OP3_COURT, make_gym_env
from wildwalk.errors import WildwalkError
from wildwalk.exploration import Exploration
from wildwalk.robot.base import IMAGE_SIZE
from wildwalk.sim.locations import DEFAULT_CONTEXT, DEFAULT_LOCATION

# SimConfig fields the env sets itself: location and context (from train.location / train.context, falling back to
# the sim section's), and the camera (on exactly for the vision agent).
_ENV_OWNED_SIM_FIELDS = ("location", "context", "camera")

ROBOTS = ("sim", "ros")

# Actor ``index`` of a run seeded ``seed`` gets ``seed * ACTOR_SEED_STRIDE + index``: distinct robots (sensor bias,
# starts, textures, exploration) for up to this many actors per run seed, and distinct runs for distinct seeds.
ACTOR_SEED_STRIDE = 1000
# The periodic evaluation's robot is the actor of this index, one no training actor has.
EVAL_ACTOR_INDEX = ACTOR_SEED_STRIDE - 1


def actor_seed(run_seed: int, index: int) -> int:
    """The seed of actor ``index`` (its env and its exploration) in a run seeded ``run_seed``."""
    return run_seed * ACTOR_SEED_STRIDE + index


def run_location(config: RunConfig) -> str:
    """The court's location for this run: ``train.location``, else the sim section's, else the default."""
    if config.train.location:
        return config.train.location
    return config.sim.location if config.sim is not None else DEFAULT_LOCATION


def run_context(config: RunConfig) -> str:
    """The context training episodes run in: ``train.context``, else the sim section's, else the default."""
    if config.train.context:
        return config.train.context
    return config.sim.context if config.sim is not None else DEFAULT_CONTEXT


def run_image_size(config: RunConfig) -> int:
    """The side of the square camera frames the vision agent sees (the simulator's, and so the real robot's)."""
    return config.sim.image_size if config.sim is not None else IMAGE_SIZE


def build_env(config: RunConfig, seed: int | None, *, context: str | None = None, location: str | None = None,
              robot: str = "sim") -> gymnasium.Env:
    """The run's environment, seeded ``seed``.

    ``gym:ENV_ID`` runs get that Gymnasium env (actions in [-1, 1], ``{"proprio": obs}``). On the OP3 court the
    env has the run's task settings and, with ``robot="sim"``, a simulated OP3 with the run's simulator settings in
    ``context`` (default: the run's) at ``location`` (default: the run's); with ``robot="ros"`` the real OP3 through
    its ROS driver, with the safety layer's rate bound from the run's action filter."""
    if robot not in ROBOTS:
        raise WildwalkError(f"--robot must be 'sim' or 'ros', got {robot!r}")
    t = config.train
    if t.env != OP3_COURT:
        if robot == "ros":
            raise WildwalkError(f"--robot ros drives the OP3; this run trains on {t.env!r}")
        return make_gym_env(t.env, seed=seed)
    if robot == "ros":
        return _ros_env(config, location)
    import wildwalk  # noqa: F401  (registers wildwalk/OP3Court-v0)

    options: dict[str, Any] = {"agent": t.agent, "config": config.task,
                               "location": location or run_location(config),
                               "context": context or run_context(config)}
    if config.sim is not None:
        sim = dataclasses.asdict(config.sim)
        options["sim_options"] = {k: v for k, v in sim.items() if k not in _ENV_OWNED_SIM_FIELDS}
    env = gymnasium.make("wildwalk/OP3Court-v0", **options)
    # The robot itself is seeded by the actor's first ``reset(seed=...)``; only the action space is seeded here.
    if seed is not None:
        env.action_space.seed(seed)
    return env


def build_training_env(config: RunConfig, seed: int | None, *, env_steps: Callable[[], int] | None = None,
                       location: str | None = None, robot: str = "sim") -> gymnasium.Env:
    """A training actor's environment: :func:`build_env`, inside the run's court curriculum if it has one
    (``train.court_curriculum``, :mod:`wildwalk.training.court_curriculum`). ``env_steps()`` is the run's env-step
    count, which the curriculum's schedule is in; a runner that cannot give it refuses a curriculum here."""
    env = build_env(config, seed, location=location, robot=robot)
    stages = court_stages(config.train.court_curriculum)
    if not stages:
        return env
    if env_steps is None:
        env.close()
        refuse_court_curriculum(config)
    from wildwalk.training.court_curriculum import CourtCurriculum

    try:
        return CourtCurriculum(env, stages, env_steps)
    except WildwalkError:
        env.close()
        raise


def refuse_court_curriculum(config: RunConfig) -> None:
    """For runners whose actors do not know the run's env steps (Ray, gateway robots): a clear error if the run
    asks for a court curriculum, before anything starts."""
    if config.train.court_curriculum:
        raise WildwalkError("train.court_curriculum runs with the inline runner on a simulated OP3 (its schedule is "
                            "in the run's env steps, which only the inline runner's actors know); drop the setting "
                            "or use --runner inline")


def _ros_env(config: RunConfig, location: str | None) -> gymnasium.Env:
    try:
        from wildwalk.robot.ros_op3 import RosOP3, RosOP3Config
        from wildwalk.robot.safety import SafetyConfig

        # The camera only where the agent looks, at the size the networks were built for; the safety layer's rate
        # bound from this run's action filter.
        ros_robot = RosOP3(RosOP3Config(camera=config.train.agent == "vision", image_size=run_image_size(config)),
                           SafetyConfig.for_task(config.task))  # connects and waits for first sensor messages
        ros_robot.estop.listen_keyboard()  # e / q / space + Enter stops the policy at once (no-op without a tty)
    except (ImportError, WildwalkError) as exc:
        raise WildwalkError(f"--robot ros needs the ROS OP3 driver (wildwalk.robot.ros_op3) in a ROS 1 Python "
                            f"environment with rospy and a running op3_manager: {exc}") from exc
    from wildwalk.task.env import OP3CourtEnv

    return OP3CourtEnv(agent=config.train.agent, config=config.task, robot=ros_robot,
                       location=location or DEFAULT_LOCATION)


def build_networks(config: RunConfig, env: gymnasium.Env):
    """DMPO's networks for this run's settings and ``env``'s spaces (no parameters yet)."""
    from wildwalk.agents.dmpo.networks import make_networks  # JAX: imported only when networks are built

    return make_networks(config.dmpo, env.observation_space, int(env.action_space.shape[0]))


def build_agent(config: RunConfig, env: gymnasium.Env):
    """The learner side: networks, learner state (with optimisers) and ``make_policy`` for the actors."""
    from wildwalk.agents.dmpo.agent import DMPOAgent  # JAX: imported only when an agent is built

    mirror = None
    if config.dmpo.mirror_probability > 0:  # only the OP3 court knows its mirror; elsewhere the learner refuses
        spec = getattr(env.unwrapped, "mirror_spec", None)
        mirror = spec() if callable(spec) else None
    return DMPOAgent(config.dmpo, env.observation_space, env.action_space, seed=config.train.seed, mirror=mirror)


def build_exploration(config: RunConfig) -> Exploration:
    """How this run's actors explore (noise colour, size and fade), from its DMPO settings."""
    d = config.dmpo
    return Exploration(d.exploration_noise_exponent, d.exploration_noise_scale, d.noise_fade)


def build_policy(config: RunConfig, env: gymnasium.Env, version: int, params: Any, networks=None):
    """The actor-side policy (encoder + policy networks only) holding ``params`` ({"encoder", "policy"})."""
    from wildwalk.agents.dmpo.acting import DMPOPolicy

    return DMPOPolicy.from_networks(networks or build_networks(config, env), version, params)


def build_acting_policy(config: RunConfig, env: gymnasium.Env, version: int, params: Any,
                        env_steps: Callable[[], int], networks=None):
    """:func:`build_policy` with the run's growing action reach (``train.action_reach_ramp``) applied at the
    learner's env-step count ``env_steps()``: what Ray and gateway robots act with, and a checkpoint is loaded as
    (the inline runner wraps its agent's own policy with the same :func:`~wildwalk.training.action_reach.limit_reach`)."""
    from wildwalk.training.action_reach import limit_reach

    policy = build_policy(config, env, version, params, networks)
    return limit_reach(policy, action_reach_stages(config.train.action_reach_ramp), env_steps)


def acting_reference(networks) -> Any:
    """The shapes of the acting parameters ({"encoder", "policy"}) of ``networks``, computed without allocating or
    initialising anything (``jax.eval_shape``): what a loaded policy's parameters must match."""
    import jax

    return jax.eval_shape(lambda key: _acting(networks.init(key)), jax.random.PRNGKey(0))


def _acting(params: dict) -> dict:
    return {"encoder": params["encoder"], "policy": params["policy"]}


def load_policy(run_dir: str | Path, config: RunConfig, env: gymnasium.Env, checkpoint: str | Path | None = None):
    """The acting policy of a run — its newest readable checkpoint, else its exported ``policy.msgpack`` — with no
    learner built (no critic, no target networks, no optimiser state).

    ``checkpoint`` names one file of ``checkpoints/`` instead (the run as it was then).
    Returns (policy, counters {"env_steps", "sgd_steps", ...}, the file it came from). A run with neither file, a
    damaged file, or parameters that do not fit this config's networks is a clear :class:`WildwalkError`."""
    from wildwalk.training.policy_file import read_latest_policy, restore_like

    networks = build_networks(config, env)
    found = read_latest_policy(Path(run_dir), checkpoint)
    params = restore_like(acting_reference(networks), found.params, found.path)
    # with the action reach its actors had then (train.action_reach_ramp): the policy as it was run
    env_steps = int(found.counters.get("env_steps", 0))
    policy = build_acting_policy(config, env, found.version, params, lambda: env_steps, networks)
    return policy, found.counters, found.path
