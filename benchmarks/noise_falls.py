"""How often the exploration noise alone throws a trained policy over: one checkpoint's policy acting in the run's
training court with the run's noise colour at several sizes (multiples of the policy's σ; 0 = the mean action).

Why: a reset-free run learns from its training episodes, and those are the policy *plus* the acting noise. When
the mean policy stands or walks without falling but the noisy one falls, most of what the learner is told about
falling is about the noise, not about the gait it is judged by. This measures that gap on a checkpoint, through
the same actor loop and noise source (``wildwalk.exploration.Exploration``) that training uses, so a run's
``dmpo.exploration_noise_scale`` can be chosen from a number instead of a guess.

    python benchmarks/noise_falls.py --run-dir runs/g995/seed-2 --checkpoint ckpt-0000079817.msgpack --episodes 6 --seed 31 --out docs/noise_falls

Writes PREFIX.json: per scale, episodes, steps, falls, falls per minute, the true forward speed (the simulator's,
as in ``wildwalk eval``) and the noise actually acted with (RMS of action minus the policy's mean action). The
episodes are not stored: they are probes, not training data.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from wildwalk.errors import WildwalkError

def probe(run_dir: Path, checkpoint: str | None, scales: list[float], episodes: int, seed: int,
          progress=None, fade_deg: tuple[float, float] | None = None) -> dict:
    """Falls and true speed of ``checkpoint``'s policy acting with each noise scale (same env seed per scale); with
    ``fade_deg`` each scale > 0 is probed a second time with the noise fading out between those inclinations
    (``dmpo.noise_fade_from_deg``/``_to_deg``), so a fade's effect on the falls is measured on one policy."""
    from wildwalk.actor import Actor
    from wildwalk.builders import load_policy
    from wildwalk.eval.evaluate import load_run_config, make_eval_env
    from wildwalk.eval.metrics import trajectory_summary
    from wildwalk.exploration import Exploration
    from wildwalk.training.evaluation import summarize

    config = load_run_config(run_dir)
    exponent = config.dmpo.exploration_noise_exponent
    rows, policy = [], None
    own = config.dmpo.noise_fade  # the run's own fade (None: off), as its actors acted
    fades = [own] + ([tuple(math.radians(x) for x in fade_deg)] if fade_deg is not None else [])
    for scale, fade in [(s, f) for s in scales for f in (fades if s > 0 else [None])]:
        env, _ = make_eval_env(config, None, seed)  # a fresh court per scale: the same starts for every size
        if policy is None:
            policy, counters, path = load_policy(run_dir, config, env, checkpoint)
        exploration = Exploration(exponent, scale, fade) if scale > 0 else Exploration(exponent)
        actor = Actor(env, policy, None, actor_id="noise-probe", seed=seed, exploration=exploration)
        collected, deviations = [], []
        for _ in range(episodes):
            episode = actor.run_episode(deterministic=scale == 0)
            collected.append(episode)
            means = np.stack([policy.act({k: v[t] for k, v in episode.observations.items()}, 0, deterministic=True)
                              for t in range(len(episode.actions))])
            deviations.append(np.asarray(episode.actions) - means)
            if progress is not None:
                progress()
        env.close()
        s = summarize(collected)
        s.update(trajectory_summary(env.finished(), s.get("falls", 0)))  # falls per minute as `wildwalk eval` has it
        rows.append({"scale": scale, "policy_std_times_scale": scale * config.dmpo.init_policy_std,
                     "fade_deg": None if fade is None else [round(math.degrees(x), 6) for x in fade],
                     "episodes": s["episodes"], "steps": s["steps"], "falls": s.get("falls", 0),
                     "falls_per_min": s["falls_per_minute"],
                     "action_noise_rms": float(np.sqrt(np.mean(np.concatenate(deviations) ** 2))),
                     "forward_speed_mean": s.get("forward_speed_mean")})
    return {"run_dir": str(run_dir), "checkpoint": path.name, "env_steps": counters.get("env_steps"),
            "noise_exponent": exponent, "policy_std": config.dmpo.init_policy_std, "seed": seed, "rows": rows}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--run-dir", type=Path, required=True)
    parser.add_argument("--checkpoint", default=None, help="a file in RUN/checkpoints/ (default: the newest)")
    parser.add_argument("--scales", default="1,0.5,0.25,0",
                        help="noise sizes as multiples of the policy's std, comma-separated; 0 = the mean action")
    parser.add_argument("--fade", default=None, metavar="FROM,TO",
                        help="also probe each scale with the noise fading out from FROM to TO degrees of inclination")
    parser.add_argument("--episodes", type=int, default=6)
    parser.add_argument("--seed", type=int, default=31)
    parser.add_argument("--out", type=Path, help="write PREFIX.json")
    args = parser.parse_args(argv)
    try:
        scales = [float(s) for s in args.scales.split(",") if s.strip()]
    except ValueError:
        parser.error(f"--scales must be numbers separated by commas, got {args.scales!r}")
    if not scales or any(not np.isfinite(s) or s < 0 for s in scales):
        parser.error(f"--scales must be numbers >= 0, got {args.scales!r}")
    if args.episodes < 1:
        parser.error("--episodes must be >= 1")
    fade = None
    if args.fade is not None:
        from wildwalk.exploration import Exploration

        try:
            fade = tuple(float(x) for x in args.fade.split(","))
            lo, hi = fade  # two numbers, checked as the actors check them
            Exploration(fade=(math.radians(lo), math.radians(hi)))
        except ValueError as exc:
            parser.error(f"--fade must be FROM,TO degrees with 0 < FROM < TO <= 90, got {args.fade!r} ({exc})")
    from rich.progress import Progress

    try:
        with Progress() as bar:
            variants = sum(1 + (fade is not None) if s > 0 else 1 for s in scales)
            task = bar.add_task("episodes", total=variants * args.episodes)
            result = probe(args.run_dir, args.checkpoint, scales, args.episodes, args.seed,
                           progress=lambda: bar.advance(task), fade_deg=fade)
    except WildwalkError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    result["command"] = "python benchmarks/noise_falls.py " + " ".join(argv if argv is not None else sys.argv[1:])
    for r in result["rows"]:
        faded = f", fading {r['fade_deg'][0]:g}–{r['fade_deg'][1]:g}°" if r["fade_deg"] else ""
        print(f"scale {r['scale']:g} (σ {r['policy_std_times_scale']:.3f}{faded}): {r['steps']} steps, {r['falls']} falls, "
              f"{r['falls_per_min']:.2f} falls/min, true speed {r['forward_speed_mean']:.3f} m/s, "
              f"action noise RMS {r['action_noise_rms']:.3f}")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.with_suffix(".json").write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
