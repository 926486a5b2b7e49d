"""Paired lever tests: branches of one run (``wildwalk branch``), resumed with and without a change, compared seed
by seed on 10-episode ``wildwalk eval`` results of their checkpoints.

Why paired: one seed's curve is chaotic, so a lever run from scratch against a control from scratch mostly
measures that chaos. Branches of one run at one checkpoint share the learner, the replay and the sampler state up to
there (and, with lockstep, everything until the change first matters); the control branch is the lever's own
baseline on that seed. The layout this reads is ``ROOT/s<SEED>-<VARIANT>``, e.g. runs/pair/s1-c, runs/pair/s1-p60.

Per variant and seed: the checkpoints' speed and falls per minute from the branch point on (the first past each
``--every`` env steps, evaluated now where ``RUN/checkpoint_evals.json`` has no result yet), the first that walks
``--speed`` at ≤ ``--max-falls-per-min``, the best such speed, and the mean speed and falls per minute over those
checkpoints; per variant, the median and the worst seed of each, and its differences from the control seed by seed.

    python benchmarks/paired_branches.py --root runs/pair --seeds 1,2 --variants c,p60,e01 --control c --from-steps 60000 --out docs/learning_blind_pairs_60k

With ``--make SOURCE_ROOT`` the same command also builds the experiment, so that one command re-creates it from
the source runs (``SOURCE_ROOT/seed-<SEED>``, the layout of ``learn_to_walk.py --seeds``): each missing branch is
cut (``wildwalk branch``) at the source's first checkpoint at or after ``--from-steps``, and every branch is resumed
(``wildwalk train --resume``, a no-op for one already there) to ``--steps`` with its variant's flags, ``--parallel``
at a time; then the comparison runs as above. The flags of each variant are kept in the JSON.

    python benchmarks/paired_branches.py --make runs/ctl --root runs/pair --seeds 1,2 --control c --from-steps 60000 --steps 150000 --variant c= --variant "g995=--discount 0.995 --v-max 250" --parallel 2 --out docs/learning_blind_pairs_g995
"""

from __future__ import annotations

import argparse
import json
import shlex
import statistics
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path


def parse_variant(text: str) -> tuple[str, list[str]]:
    """``NAME=FLAGS`` → (name, flags split as a shell would); ``c=`` is a variant resumed without a change."""
    name, sep, flags = text.partition("=")
    if not sep or not name or "/" in name or name != name.strip():
        raise ValueError(f"--variant wants NAME=FLAGS (e.g. 'n3=--n-step 3' or 'c='), got {text!r}")
    return name, shlex.split(flags)


def branch_point(source: Path, from_steps: int) -> str:
    """The source's first checkpoint at or after ``from_steps`` env steps (its file name)."""
    from wildwalk.training.checkpoint import checkpoint_env_steps

    later = [name for steps, name in checkpoint_env_steps(source / "checkpoints") if steps >= from_steps]
    if not later:
        raise SystemExit(f"error: {source} has no checkpoint at or after {from_steps:,} env steps")
    return later[0]


def make_branches(source_root: Path, root: Path, seeds: list[int], levers: dict[str, list[str]], from_steps: int,
                  steps: int, parallel: int) -> None:
    """Cut the missing branches and resume every one to ``steps`` (``parallel`` training processes at a time).

    Why subprocesses: each branch is an ordinary ``wildwalk train --resume`` (what a user would type), so a branch
    made here and one made by hand are the same run, and a crash in one leaves the others running."""
    from wildwalk.training.branch import branch_run
    from wildwalk.training.checkpoint import checkpoint_env_steps

    for seed in seeds:
        source = source_root / f"seed-{seed}"
        config = json.loads((source / "config.json").read_text()) if (source / "config.json").exists() else None
        if config is None:
            raise SystemExit(f"error: {source} is not a run directory (no config.json)")
        if not config.get("train", {}).get("lockstep"):
            raise SystemExit(f"error: {source} was not trained with --lockstep true: its branches would not stay "
                             "one run until the lever matters, so they would not be paired")
        checkpoint = None
        for name in levers:
            dest = root / f"s{seed}-{name}"
            if not (dest / "config.json").exists():
                checkpoint = checkpoint or branch_point(source, from_steps)
                branch_run(source, dest, checkpoint=checkpoint)
                print(f"branched {source} at {checkpoint} -> {dest}", flush=True)

    def resume(job: tuple[int, str]) -> tuple[str, int]:
        seed, name = job
        run = root / f"s{seed}-{name}"
        done = checkpoint_env_steps(run / "checkpoints")
        if done and done[-1][0] >= steps:
            return str(run), 0  # there already (a resume would only write its last checkpoint again)
        cmd = [sys.executable, "-m", "wildwalk.cli", "train", "--resume", "--run-dir", str(run), "--steps", str(steps), "--quiet",
                                *levers[name]]
        with open(root / f"s{seed}-{name}.log", "a") as log:
            print(f"resuming {run}: {' '.join(cmd)}", flush=True)
            rc = subprocess.run(cmd, stdout=log, stderr=subprocess.STDOUT).returncode
        print(f"{'done' if rc == 0 else f'FAILED (exit {rc})'}: {run}", flush=True)
        return str(run), rc

    jobs = [(seed, name) for seed in seeds for name in levers]
    with ThreadPoolExecutor(max_workers=max(1, parallel)) as pool:
        failed = [(run, rc) for run, rc in pool.map(resume, jobs) if rc != 0]
    if failed:
        raise SystemExit("error: training failed for " + ", ".join(f"{run} (exit {rc}; see {run}.log)"
                                                                  for run, rc in failed))


def branch_rows(run_dir: Path, episodes: int, seed: int, every: int, from_steps: int) -> list[dict]:
    from wildwalk.eval.selection import evaluate_checkpoints

    rows = evaluate_checkpoints(run_dir, episodes, seed, every=every)
    return [r for r in rows if (r["env_steps"] or 0) >= from_steps]


def summarise(rows: list[dict], speed: float, max_falls_per_min: float) -> dict:
    from wildwalk.eval.selection import best_checkpoint, first_meeting

    first, best = first_meeting(rows, speed, max_falls_per_min), best_checkpoint(rows, max_falls_per_min)
    speeds = [r["forward_speed_mean"] or 0 for r in rows]
    falls = [r["falls_per_min"] or 0 for r in rows]
    return {"checkpoints": len(rows),
            "first_walking": None if first is None else {k: first[k] for k in ("env_steps", "forward_speed_mean",
                                                                                "falls_per_min")},
            "best_steady_speed": None if best is None else best["forward_speed_mean"] or 0,
            "mean_speed": statistics.fmean(speeds) if speeds else None,
            "mean_falls_per_min": statistics.fmean(falls) if falls else None,
            "steady_share": sum(f <= max_falls_per_min for f in falls) / len(rows) if rows else None}


def plot(result: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    seeds = result["seeds"]
    fig, axes = plt.subplots(2, len(seeds), figsize=(5 * len(seeds), 6), squeeze=False, sharex=True)
    for j, seed in enumerate(seeds):
        for variant, by_seed in result["variants"].items():
            rows = by_seed.get(str(seed), {}).get("rows", [])
            x = [r["env_steps"] / 1000 for r in rows]
            style = dict(marker="o", lw=2.5 if variant == result["control"] else 1.5,
                         color="black" if variant == result["control"] else None)
            axes[0][j].plot(x, [r["forward_speed_mean"] for r in rows], label=variant, **style)
            axes[1][j].plot(x, [r["falls_per_min"] for r in rows], label=variant, **style)
        axes[0][j].axhline(result["speed"], color="grey", ls="--", lw=1)
        axes[1][j].axhline(result["max_falls_per_min"], color="grey", ls="--", lw=1)
        axes[0][j].set_title(f"seed {seed}")
        axes[1][j].set_xlabel("env steps (thousands)")
    axes[0][0].set_ylabel("true speed (m/s), 10-episode eval")
    axes[1][0].set_ylabel("falls per minute")
    axes[0][0].legend()
    fig.suptitle(f"branches at {result['from_steps']:,} env steps: control '{result['control']}' against levers")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--root", type=Path, required=True, help="folder of the branches ROOT/s<SEED>-<VARIANT>")
    p.add_argument("--seeds", required=True, help="comma-separated seeds, e.g. 1,2")
    p.add_argument("--variants", default=None,
                   help="comma-separated variant names, the control among them (default: the --variant names)")
    p.add_argument("--control", required=True, help="the variant resumed without a change")
    p.add_argument("--from-steps", type=int, default=0, help="the branch point: earlier checkpoints are shared")
    p.add_argument("--every", type=int, default=10_000, help="the first checkpoint past each multiple of this")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--eval-seed", type=int, default=777)
    p.add_argument("--speed", type=float, default=0.25, help="the milestone's true speed (m/s)")
    p.add_argument("--max-falls-per-min", type=float, default=1.0)
    p.add_argument("--out", type=Path, required=True, help="PREFIX: writes PREFIX.json and PREFIX.png")
    p.add_argument("--make", type=Path, default=None, metavar="SOURCE_ROOT",
                   help="cut missing branches from SOURCE_ROOT/seed-<SEED> at --from-steps and resume all to --steps")
    p.add_argument("--variant", action="append", default=[], metavar="NAME=FLAGS",
                   help="a variant and the training flags it is resumed with (repeat; 'c=' for the control)")
    p.add_argument("--steps", type=int, default=None, help="with --make: env steps to resume every branch to")
    p.add_argument("--parallel", type=int, default=1, help="with --make: training processes at a time")
    args = p.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",")]
    try:
        levers = dict(parse_variant(v) for v in args.variant)
    except ValueError as e:
        p.error(str(e))
    variants = args.variants.split(",") if args.variants else list(levers)
    if not variants:
        p.error("name the variants: --variants a,b or --variant NAME=FLAGS ...")
    if args.control not in variants:
        p.error(f"--control {args.control!r} is not among the variants {variants}")
    if args.make is not None:
        if args.steps is None:
            p.error("--make needs --steps (the env steps to resume every branch to)")
        unknown = [v for v in variants if v not in levers]
        if unknown:
            p.error(f"--make needs the flags of every variant: no --variant NAME=FLAGS for {unknown}")
        make_branches(args.make, args.root, seeds, {v: levers[v] for v in variants}, args.from_steps, args.steps,
                      args.parallel)
    missing = [str(args.root / f"s{s}-{v}") for s in seeds for v in variants
               if not (args.root / f"s{s}-{v}" / "checkpoints").is_dir()]
    if missing:
        p.error("no run at " + ", ".join(missing))

    result = {"command": " ".join(["python", "benchmarks/paired_branches.py", *argv]), "seeds": seeds,
              "control": args.control, "from_steps": args.from_steps, "speed": args.speed,
              "max_falls_per_min": args.max_falls_per_min, "episodes": args.episodes, "eval_seed": args.eval_seed,
              "flags": {v: shlex.join(levers[v]) for v in variants if v in levers}, "variants": {}}
    for v in variants:
        by_seed = {}
        for s in seeds:
            run = args.root / f"s{s}-{v}"
            rows = branch_rows(run, args.episodes, args.eval_seed, args.every, args.from_steps)
            by_seed[str(s)] = {"run": str(run), "rows": rows, **summarise(rows, args.speed, args.max_falls_per_min)}
        result["variants"][v] = by_seed
    for v, by_seed in result["variants"].items():
        agg = {}
        for key in ("mean_speed", "mean_falls_per_min", "best_steady_speed", "steady_share"):
            values = [by_seed[str(s)][key] for s in seeds if by_seed[str(s)][key] is not None]
            control = [result["variants"][args.control][str(s)][key] for s in seeds]
            diffs = [by_seed[str(s)][key] - c for s, c in zip(seeds, control)
                     if by_seed[str(s)][key] is not None and c is not None]
            agg[key] = {"median": statistics.median(values) if values else None,
                        "worst": (max(values) if key == "mean_falls_per_min" else min(values)) if values else None,
                        "minus_control_by_seed": diffs}
        agg["seeds_walking"] = sum(by_seed[str(s)]["first_walking"] is not None for s in seeds)
        result.setdefault("summary", {})[v] = agg
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps(result, indent=2, sort_keys=True) + "\n")
    plot(result, args.out.with_suffix(".png"))
    for v, agg in result["summary"].items():
        print(f"{v:>10}: mean speed median {agg['mean_speed']['median']:.3f}, mean falls/min median "
              f"{agg['mean_falls_per_min']['median']:.2f}, best steady speed median "
              f"{(agg['best_steady_speed']['median'] or 0):.3f}, seeds at {args.speed} m/s: {agg['seeds_walking']}")
    print(f"wrote {args.out.with_suffix('.json')} and {args.out.with_suffix('.png')}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
