"""A run's learning curves from its metrics.jsonl, as PNG files in ``RUN/plots/`` (what ``wildwalk plot`` draws),
and the two pieces every figure of :mod:`wildwalk.eval.figures` shares: a headless pyplot and the trailing mean.

Two figures, as the paper draws them: episode return against environment steps, and against experiment time
(the env's ``experiment_time`` — which on the OP3 court includes stand-ups and pauses — or, for envs without an
experiment clock, the run's training time). Training episodes are shown raw and smoothed; evaluation episodes
(mean action) as markers. A third shows the learner's own metrics (:func:`plot_learner`), which can be compared
across runs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wildwalk.errors import WildwalkError
from wildwalk.training.metrics import read_metrics


def pyplot():
    """matplotlib's pyplot on the Agg backend: figures are files, and no display is needed (servers, CI)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def smooth(y: np.ndarray, window: int) -> np.ndarray:
    """Trailing mean of the last ``window`` episodes (fewer at the start, so the curve begins at the data)."""
    c = np.concatenate([[0.0], np.cumsum(y, dtype=np.float64)])
    i = np.arange(1, len(y) + 1)
    lo = np.maximum(0, i - max(window, 1))
    return (c[i] - c[lo]) / (i - lo)


def _experiment_hours(rows: list[dict]) -> tuple[np.ndarray, str]:
    if rows and all(r.get("experiment_time") is not None for r in rows):
        return np.array([r["experiment_time"] for r in rows]) / 3600.0, "experiment time (h)"
    return np.array([r.get("time", 0.0) for r in rows]) / 3600.0, "training time (h)"


def plot_run(run_dir: Path, out: Path | None = None, window: int = 20) -> list[Path]:
    """Write the run's two learning-curve figures to ``out`` (default ``RUN/plots``); returns their paths."""
    plt = pyplot()
    run_dir = Path(run_dir)
    rows = read_metrics(run_dir / "metrics.jsonl")
    train = [r for r in rows if r.get("eval") is False and r.get("episode_return") is not None]
    evals = [r for r in rows if r.get("eval") is True and r.get("episode_return") is not None]
    if not train:
        raise WildwalkError(f"{run_dir / 'metrics.jsonl'} has no training episodes to plot yet")
    out = out or run_dir / "plots"
    out.mkdir(parents=True, exist_ok=True)
    ret = np.array([r["episode_return"] for r in train])
    written = []
    for name, (x_train, x_eval, label) in {
        "return_vs_env_steps": (np.array([r["env_steps"] for r in train]),
                                np.array([r["env_steps"] for r in evals]), "environment steps"),
        "return_vs_experiment_time": (*[_experiment_hours(group)[0] for group in (train, evals)],
                                      _experiment_hours(train)[1]),
    }.items():
        fig, ax = plt.subplots(figsize=(7, 4))
        ax.plot(x_train, ret, ".", alpha=0.25, color="C0", label="training episodes")
        ax.plot(x_train, smooth(ret, window), color="C0", label=f"training (mean of {window})")
        if evals:
            ax.plot(x_eval, [r["episode_return"] for r in evals], "o", color="C1", label="evaluation (mean action)")
        ax.set_xlabel(label)
        ax.set_ylabel("episode return")
        ax.set_title(run_dir.name)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
        fig.tight_layout()
        path = out / f"{name}.png"
        fig.savefig(path, dpi=100)
        plt.close(fig)
        written.append(path)
    for extra in (plot_learner([run_dir], out / "learner.png"), plot_checkpoints(run_dir, out / "checkpoints.png")):
        if extra is not None:
            written.append(extra)
    return written


FALLS_CLIP = 20.0  # falls/min drawn at most this high: a policy that falls every 3 s is simply "falling"


def plot_checkpoints(run_dir: Path, out: Path) -> Path | None:
    """Every checkpoint evaluation the run has cached (``wildwalk eval --select``): speed and falls per minute
    against env steps, one series per (context, episodes, seed), the best of each (fastest at <= 1 fall/min)
    starred. The swings between neighbouring checkpoints are the reason to pick by evaluation; this shows them.
    None when nothing has been evaluated yet."""
    import json

    from wildwalk.eval.selection import CACHE_FILE, MAX_FALLS_PER_MIN, best_checkpoint, parse_cache_key

    path = Path(run_dir) / CACHE_FILE
    cache = json.loads(path.read_text()) if path.exists() else {}
    series = [(key, sorted(rows.values(), key=lambda r: r.get("env_steps") or 0)) for key, rows in sorted(cache.items())
              if rows]
    if not series:
        return None
    plt = pyplot()
    fig, (ax_v, ax_f) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    for i, (key, rows) in enumerate(series):
        context, episodes, seed = parse_cache_key(key)
        x = [r.get("env_steps") or 0 for r in rows]
        ax_v.plot(x, [r.get("forward_speed_mean") or 0.0 for r in rows], "o-", color=f"C{i}", ms=4,
                  label=f"{context}, {episodes} episodes, seed {seed}")
        ax_f.plot(x, [min(r.get("falls_per_min") or 0.0, FALLS_CLIP) for r in rows], "o-", color=f"C{i}", ms=4)
        best = best_checkpoint(rows)
        if best is not None:
            ax_v.plot(best.get("env_steps") or 0, best.get("forward_speed_mean") or 0.0, "*", color=f"C{i}", ms=14)
    ax_f.axhline(MAX_FALLS_PER_MIN, color="grey", ls=":", lw=1)
    ax_v.set_ylabel("true forward speed (m/s)")
    ax_f.set_ylabel(f"falls per minute (clipped at {FALLS_CLIP:g})")
    ax_f.set_xlabel("environment steps")
    ax_v.set_title(f"{Path(run_dir).parent.name}/{Path(run_dir).name}: checkpoints by evaluation (star: fastest at <= {MAX_FALLS_PER_MIN:g} "
                   "fall/min)", fontsize=9)
    ax_v.legend(fontsize=7, loc="best")
    for ax in (ax_v, ax_f):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


# What each panel of the learner figure shows, and why it is there: the metrics that told a stalled run from a
# learning one before any evaluation did (a critic that scores every sampled action alike leaves MPO's E-step
# nothing to prefer: its temperature falls and the Q values stop rising, while the losses look healthy).
LEARNER_PANELS = (
    ("q_mean", "Q of the E-step's sampled actions", "linear"),
    ("temperature", "E-step temperature (spread of Q over sampled actions)", "log"),
    ("kl_mean", "KL of the policy mean per update (dotted: bound)", "log"),
    ("policy_std", "policy std (mean over action dims)", "linear"),
    ("critic_loss", "critic loss (cross-entropy)", "linear"),
    ("sgd_per_env_step", "SGD steps per env step (cumulative)", "linear"),
)


def learner_rows(run_dir: Path) -> list[dict]:
    """The learner's rows of a run's metrics.jsonl, with the cumulative SGD-to-env-step ratio added."""
    rows = [dict(r) for r in read_metrics(Path(run_dir) / "metrics.jsonl")
            if r.get("learner") and r.get("env_steps") is not None]
    for r in rows:
        if r.get("sgd_steps") is not None and r["env_steps"] > 0:
            r["sgd_per_env_step"] = r["sgd_steps"] / r["env_steps"]
    return rows


def plot_learner(run_dirs: list[Path], out: Path, window: int = 20) -> Path | None:
    """One figure of the learner's health against env steps for one or more runs (overlaid, to compare a stalled
    run with a learning one); None when no run has learner rows yet."""
    runs = [(Path(d), learner_rows(d)) for d in run_dirs]
    runs = [(d, rows) for d, rows in runs if rows]
    if not runs:
        return None
    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(13, 6.5), sharex=True)
    for ax, (key, title, scale) in zip(axes.flat, LEARNER_PANELS):
        for i, (run_dir, rows) in enumerate(runs):
            have = [r for r in rows if r.get(key) is not None and np.isfinite(r[key])]
            if not have:
                continue
            x = np.array([r["env_steps"] for r in have])
            y = np.array([r[key] for r in have], dtype=np.float64)
            if scale == "log":
                y = np.maximum(y, 1e-12)
            ax.plot(x, smooth(y, window), color=f"C{i}", label=run_dir.name if len(runs) == 1 else
                    f"{run_dir.parent.name}/{run_dir.name}")
            if key == "kl_mean" and have[-1].get("kl_mean_bound") is not None:
                ax.axhline(have[-1]["kl_mean_bound"], color=f"C{i}", ls=":", lw=1)
        ax.set_yscale(scale)
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("environment steps")
    axes.flat[0].legend(fontsize=7, loc="best")
    fig.suptitle(f"learner (trailing mean of {window} log rows)", fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out
