"""``wildwalk bench [--json]``: the project's performance figures, measured in one run on this machine.

Each figure comes from the module that owns the thing measured (``wildwalk.sim.bench``,
``wildwalk.agents.dmpo.bench``, ``wildwalk.replay.bench``, ``wildwalk.distributed.bench``), so tests and the
benchmark agree on what is timed. Figures are medians of several timed windows; machines here are noisy, so
compare ratios measured in the same run rather than figures from different runs.

Simulation, rendering and inference are single-threaded by construction (one robot, one core); the learner uses
what XLA gets (all cores).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from collections.abc import Callable

TARGETS = {  # the project's speed targets on the 2-core CPU machine: (key, comparison, value)
    "sim_steps_per_s_blind": (">=", 1000.0),
    "sim_steps_per_s_vision": (">=", 500.0),
    "render_fps": (">=", 1000.0),
    "learner_sgd_per_s_vision": (">=", 10.0),
    "train_env_steps_per_s_vision": (">=", 300_000 / (2.5 * 3600)),  # a 300k-step vision run in <= 2.5 h
    "inference_ms_p99": ("<=", 5.0),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print one JSON object (the figures by key)")
    parser.add_argument("--quick", action="store_true", help="shorter timing windows (rougher figures)")
    parser.add_argument("--only", default=None,
                        help="comma-separated sections: sim,learner,replay,gateway,train (default: all)")


def machine() -> dict:
    import jax

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            names = [line.split(":", 1)[1].strip() for line in f if line.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "jax": jax.__version__,
        "jax_backend": jax.default_backend(),
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
    }


def sections(quick: bool) -> dict[str, Callable[[], dict]]:
    seconds = 3.0 if quick else 10.0
    runs = 3 if quick else 5

    def sim() -> dict:
        from wildwalk.sim import bench

        return {
            "sim_steps_per_s_blind": bench.control_steps_per_s(camera=False, runs=runs),
            "sim_steps_per_s_vision": bench.control_steps_per_s(camera=True, runs=runs),
            "render_fps": bench.render_fps(runs=runs),
        }

    def learner() -> dict:
        from wildwalk.agents.dmpo import bench

        return bench.run_all(seconds=seconds)

    def replay() -> dict:
        from wildwalk.replay.bench import replay_rates

        return replay_rates(vision=True, sample_seconds=seconds / 5, runs=runs)

    def gateway() -> dict:
        try:
            from wildwalk.distributed import bench
        except ImportError as exc:  # the gateway's optional dependencies are missing
            return {"gateway_error": f"gateway not available: {exc}"}
        return bench.run_all(quick=quick)

    def train() -> dict:
        from wildwalk.training.bench import train_env_steps_per_s

        # `wildwalk train --agent X` as a user runs it: the agent's preset (wildwalk.presets), at its ratio.
        out = {}
        for agent in ("blind", "vision"):
            steps = (3000, 1500) if quick else (6000, 2000)
            r = train_env_steps_per_s(agent, None, *steps)
            out[f"train_env_steps_per_s_{agent}"] = r["env_steps_per_s"]
            out[f"train_sgd_per_env_step_{agent}"] = r["sgd_per_env_step"]
            out[f"train_preset_{agent}"] = f"wildwalk.presets:{agent}"
        return out

    return {"sim": sim, "learner": learner, "replay": replay, "gateway": gateway, "train": train}


def run(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import Progress

    from wildwalk.errors import WildwalkError

    available = sections(args.quick)
    chosen = list(available) if args.only is None else [s.strip() for s in args.only.split(",") if s.strip()]
    unknown = [s for s in chosen if s not in available]
    if unknown:
        raise WildwalkError(f"--only: unknown section(s) {unknown}; allowed: {', '.join(available)}")
    results: dict = {"machine": machine()}
    console = Console(stderr=True)
    with Progress(console=console, transient=True, disable=not sys.stderr.isatty()) as progress:
        task = progress.add_task("benchmarking", total=len(chosen))
        for name in chosen:
            progress.update(task, description=f"benchmarking {name}")
            start = time.perf_counter()
            results.update(available[name]())
            results[f"{name}_bench_s"] = time.perf_counter() - start
            progress.advance(task)
    if args.json:
        print(json.dumps(results, sort_keys=True))
        return 0
    from rich.table import Table

    table = Table(title=f"wildwalk bench — {results['machine']['cpu']}, {results['machine']['cores']} cores")
    table.add_column("figure")
    table.add_column("median", justify="right")
    table.add_column("target", justify="right")
    for key, value in results.items():
        if key == "machine" or key.endswith("_bench_s"):
            continue
        target = TARGETS.get(key)
        mark = ""
        if target and isinstance(value, float):
            ok = value >= target[1] if target[0] == ">=" else value <= target[1]
            mark = f"{target[0]} {target[1]:g} {'ok' if ok else 'MISSED'}"
        table.add_row(key, f"{value:,.4g}" if isinstance(value, float) else str(value), mark)
    Console().print(table)
    return 0
