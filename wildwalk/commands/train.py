"""``wildwalk train``: learn on one machine with no outside services (actors and learner in one process).

Settings come from, in increasing precedence: the defaults (the paper's), the agent's preset on the OP3 court
(:mod:`wildwalk.presets`) or instead ``--config FILE`` (a config.json of another run, or any subset of its
sections, on top of the defaults), the resumed run's own config.json (``--resume``), and flags — one per setting.
"""

from __future__ import annotations

import argparse
import signal
import time
from pathlib import Path

from wildwalk.config import RunConfig, TrainConfig, add_config_arguments, apply_overrides, overrides_from_args
from wildwalk.errors import WildwalkError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.usage = ("wildwalk train [--agent vision|pose|blind] [--env op3-court|gym:ENV_ID] [--steps N] "
                    "[--actors N] [--run-dir DIR] [--resume] [--seed S] [--location NAME] [--sgd-per-env-step R] "
                    "[--prior-episodes RUN_OR_DIR ...] [--prior-fraction F] [--init-from RUN] "
                    "[--quiet] [--config FILE] [--SETTING VALUE ...]")
    parser.add_argument("--run-dir", type=Path, default=None,
                        help="run directory (default: runs/<env>-<agent>-<date>-<time>)")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run in --run-dir: replay from its episodes/, learner from its last checkpoint")
    parser.add_argument("--config", type=Path, default=None, metavar="FILE",
                        help="a JSON config (sections train, replay, dmpo, task, sim) on top of the paper's defaults, "
                             "instead of the agent's preset (wildwalk.presets; experiments/paper.json: the paper's "
                             "settings); flags override it")
    parser.add_argument("--quiet", action="store_true", help="plain log lines instead of a live progress bar")
    from wildwalk.presets import PRESETS

    add_config_arguments(parser, PRESETS)
    add_runner_arguments(parser)


def add_runner_arguments(parser: argparse.ArgumentParser) -> None:
    """The runner's flags (``--actors`` itself is the config's ``train.actors``)."""
    g = parser.add_argument_group("distributed (Ray)")
    g.add_argument("--runner", choices=("inline", "ray"), default="inline",
                   help="inline (default): the learner and --actors actor threads in this process; ray: the "
                        "learner, replay and --actors simulated robots as Ray actors (--ray-address, --locations)")
    g.add_argument("--ray-address", default=None, metavar="ADDRESS",
                   help="an existing Ray cluster (default: a local Ray instance started for the run)")
    g.add_argument("--locations", default=None, metavar="A,B",
                   help="comma-separated robot locations, dealt to the actors in turn (e.g. lab,home)")


def wants_ray(args: argparse.Namespace, config: RunConfig) -> bool:
    """The runner is chosen explicitly: Ray's flags without ``--runner ray`` are refused, not taken as a hint."""
    if getattr(args, "runner", "inline") == "ray":
        return True
    for flag in ("ray_address", "locations"):
        if getattr(args, flag, None):
            raise WildwalkError(f"--{flag.replace('_', '-')} is a Ray runner setting: add --runner ray")
    return False


def resolve_config(args: argparse.Namespace) -> RunConfig:
    if args.resume:
        if args.run_dir is None:
            raise WildwalkError("--resume needs --run-dir DIR (the run to continue)")
        path = args.run_dir / "config.json"
        if not path.exists():
            raise WildwalkError(f"--resume: {path} does not exist (no run to resume in {args.run_dir})")
        config = RunConfig.load(path)
    elif args.config is not None:
        if not args.config.exists():
            raise WildwalkError(f"--config: {args.config} does not exist")
        config = RunConfig.load(args.config)
    else:
        from wildwalk.presets import starting_config

        train = overrides_from_args(args).get("train", {})
        config = starting_config(str(train.get("env", TrainConfig.env)), str(train.get("agent", TrainConfig.agent)))
    from wildwalk.training.prior_data import absolute_paths  # config.json names prior data wherever it is read

    return absolute_paths(apply_overrides(config, overrides_from_args(args)))


def _terminate_as_interrupt(signum, frame):  # SIGTERM stops a run like Ctrl-C: checkpoint, then exit
    raise KeyboardInterrupt


def run(args: argparse.Namespace) -> int:
    config = resolve_config(args)
    run_dir = args.run_dir
    if run_dir is None:
        env = config.train.env.replace("gym:", "").replace("/", "_")
        run_dir = Path("runs") / f"{env}-{config.train.agent}-{time.strftime('%Y%m%d-%H%M%S')}"
    if wants_ray(args, config):  # --actors N > 1, --ray-address or --locations: Ray actors
        from wildwalk.distributed.ray_runner import RayRunner  # Ray imported only to run

        locations = [x.strip() for x in args.locations.split(",") if x.strip()] if args.locations else None
        runner = RayRunner(config, run_dir, resume=args.resume, quiet=args.quiet, address=args.ray_address,
                           locations=locations)
    else:
        from wildwalk.training.inline import InlineRunner  # JAX and the simulator load only now

        runner = InlineRunner(config, run_dir, resume=args.resume, quiet=args.quiet)
    previous = signal.signal(signal.SIGTERM, _terminate_as_interrupt)
    try:
        summary = runner.run()
    finally:
        signal.signal(signal.SIGTERM, previous)
    print(f"run {run_dir}: {summary['env_steps']:,} env steps, {summary['sgd_steps']:,} SGD steps, "
          f"{summary['episodes']:,} episodes in {summary['time']:.0f} s"
          + (" (interrupted; continue with --resume)" if summary["interrupted"] else ""))
    return 130 if summary["interrupted"] else 0
