#!/usr/bin/env python
"""The paper's simulation study (Section 4.1, Figures 3 and 4, Table 2) at a budget of your choosing.

For each agent (vision, pose, blind) and seed, train in the open court with one ``wildwalk train`` that keeps a
checkpoint every ``--steps``/``--chunks`` env steps; evaluate each of those with ``wildwalk eval`` in the open
court (``nominal``) and with the extra wall it never saw (``extra-wall``). Then:

* ``figures/fig4_return_vs_env_steps.png`` and ``fig4_return_vs_experiment_time.png`` — learning curves, mean over
  seeds with a 95% band, tested with and without the extra wall (Figure 4);
* for the first seed of the first agent (vision by default, the paper's best): ``wildwalk eval --all-contexts``
  (Table 2 as ``eval/table2.md`` / ``.json`` in its run directory, copied to ``figures/``), Figures 3 and 6
  (top-down trajectories, wall-reaction test) and ``wildwalk report``;
* with ``--distributed``: a run with two actors sharing one learner, compared with the single-actor run of the same
  agent and seed (Figure 5 left and right, in simulation).

The script is restartable: a run continues where it stopped (``--resume``) and evaluations already made are
skipped. A run trained elsewhere joins the study when linked as ``OUT/runs/AGENT-seedK`` (e.g. a
``benchmarks/learn_to_walk.py`` run with ``--checkpoint-every-steps`` dividing steps/chunks). Anything after
``--`` is passed to every ``wildwalk train`` call. Without a ``--config`` there, each agent starts from its own
preset (``wildwalk/presets.py``: the same reward and reset-free protocol, but 1 SGD step per env step for pose and
blind and 0.5 for vision); for the paper's comparison at one setting pass one file to all, e.g.
``-- --config experiments/vision_reset_free.json`` (``--agent`` overriding the file's).

    python experiments/sim_study.py --out runs/study --steps 1000000 --seeds 3
    python experiments/sim_study.py --out /tmp/study --steps 2000 --chunks 2 --seeds 2 -- --min-replay-steps 200
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
from pathlib import Path

AGENTS = ("vision", "pose", "blind")
TEST_CONTEXTS = ("nominal", "extra-wall")


def wildwalk(*args: str) -> None:
    """Run one ``wildwalk`` subcommand in a fresh process (as a user would), failing loudly."""
    cmd = [sys.executable, "-m", "wildwalk.cli", *args]
    print("+ wildwalk " + " ".join(args), flush=True)
    subprocess.run(cmd, check=True)


def trained_steps(run_dir: Path) -> int:
    """Env steps of the run's newest checkpoint (0 if none)."""
    from wildwalk.training.checkpoint import checkpoint_env_steps

    found = checkpoint_env_steps(run_dir / "checkpoints")
    return found[-1][0] if found else 0


def evaluated(run_dir: Path, context: str, env_steps: int) -> bool:
    for path in (run_dir / "eval").glob(f"{context}-*[0-9].json"):
        s = json.loads(path.read_text())
        if s.get("context") == context and s.get("env_steps") == env_steps:
            return True
    return False


def train_and_evaluate(run_dir: Path, agent: str, seed: int, args, extra: list[str], actors: int = 1) -> None:
    """One uninterrupted ``wildwalk train`` (resumed if the run exists) that checkpoints every steps/chunks env
    steps and keeps every checkpoint; then each of those checkpoints evaluated in the open court and with the
    extra wall. Training in one go (rather than stopping at each evaluation point) keeps the learner, its replay
    and its actors as a plain run has them, and a run started elsewhere (e.g. by learn_to_walk.py, linked in as
    ``runs/AGENT-seedK``) is evaluated the same way."""
    from wildwalk.training.checkpoint import checkpoint_env_steps, first_past_each_multiple

    every = max(1, args.steps // args.chunks)
    if trained_steps(run_dir) < args.steps:
        resume = ["--resume"] if (run_dir / "config.json").exists() else []
        wildwalk("train", "--run-dir", str(run_dir), *resume, "--agent", agent, "--seed", str(seed),
                 "--steps", str(args.steps), "--actors", str(actors), "--checkpoint-every-steps", str(every),
                 "--keep-checkpoints", "0", "--quiet", *extra)
    for k, (steps, name) in enumerate(first_past_each_multiple(checkpoint_env_steps(run_dir / "checkpoints"), every,
                                                              args.steps), start=1):
        for context in TEST_CONTEXTS:
            if not evaluated(run_dir, context, steps):
                wildwalk("eval", "--run-dir", str(run_dir), "--context", context, "--checkpoint", name,
                         "--episodes", str(args.eval_episodes), "--seed", str(10_000 + k))


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    argv = argv[: argv.index("--")] if "--" in argv else argv
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--out", type=Path, required=True, help="study folder: runs/ and figures/ go here")
    parser.add_argument("--steps", type=int, default=1_000_000, help="env steps per run (paper: ~1M)")
    parser.add_argument("--chunks", type=int, default=10, help="evaluation points per run (default: 10)")
    parser.add_argument("--seeds", type=int, default=3, help="seeds per agent (default: 3)")
    parser.add_argument("--agents", default=",".join(AGENTS), help="comma-separated (default: vision,pose,blind)")
    parser.add_argument("--eval-episodes", type=int, default=3, help="episodes per evaluation (default: 3)")
    parser.add_argument("--distributed", action="store_true",
                        help="also train the first agent with two actors for Figure 5 (shared vs single)")
    parser.add_argument("--figures-only", action="store_true", help="only redraw the figures from existing runs")
    args = parser.parse_args(argv)
    agents = [a.strip() for a in args.agents.split(",") if a.strip()]
    runs = {agent: [args.out / "runs" / f"{agent}-seed{seed}" for seed in range(args.seeds)] for agent in agents}

    if not args.figures_only:
        for agent, dirs in runs.items():
            for seed, run_dir in enumerate(dirs):
                train_and_evaluate(run_dir, agent, seed, args, extra)
        if args.distributed:
            train_and_evaluate(args.out / "runs" / f"{agents[0]}-2actors", agents[0], 0, args, extra, actors=2)
        best = runs[agents[0]][0]
        wildwalk("eval", "--run-dir", str(best), "--all-contexts", "--episodes", str(args.eval_episodes))
        wildwalk("report", "--run-dir", str(best))

    from wildwalk.eval.figures import court_figures, distributed_rewards, learning_curves, uptime_rewards

    figures = args.out / "figures"
    written = learning_curves(runs, figures)
    best = runs[agents[0]][0]
    written += court_figures(best, figures)
    for name in ("table2.md", "table2.json"):
        if (best / "eval" / name).exists():
            shutil.copy(best / "eval" / name, figures / name)
            written.append(figures / name)
    shared = args.out / "runs" / f"{agents[0]}-2actors"
    if (shared / "metrics.jsonl").exists():
        written.append(distributed_rewards(shared, figures / "fig5_left_rewards_per_robot.png", sim_run=best))
        written.append(uptime_rewards(shared, figures / "fig5_right_reward_vs_uptime.png", single_run=best))
    for path in written:
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
