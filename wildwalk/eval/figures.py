"""The paper's figures as PNG files, from what runs leave on disk (metrics.jsonl, RUN/eval/*.json) — no simulator.

* :func:`learning_curves` — Figure 4: evaluation return of three agents against environment steps and against
  experiment time, mean over seeds with a 95% confidence band, tested in the open court and with the extra wall.
* :func:`distributed_rewards` — Figure 5 left: a multi-robot run's training-episode returns, one colour per robot,
  a gap wherever that robot was down, and a simulation run for comparison.
* :func:`uptime_rewards` — Figure 5 right: episode return against each robot's own uptime, robots that shared
  data versus a robot that learned alone.
* :func:`trajectories_figure` — Figures 3 and 6: true top-down paths in the court, walls drawn from the arena
  layout saved with the evaluation, the start marked, the first wall contact as a red dot.

Every figure has a title, axis labels with units and a legend, so it reads without this docstring.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from wildwalk.eval.curves import pyplot as _pyplot
from wildwalk.eval.curves import smooth as _smooth
from wildwalk.eval.metrics import read_trajectories
from wildwalk.training.metrics import read_metrics

AGENT_COLOURS = {"vision": "tab:green", "pose": "tab:blue", "blind": "tab:red"}  # as in the paper's Figure 4
CONTEXT_TITLES = {"nominal": "open court (as in training)", "extra-wall": "court with an extra wall (unseen)"}
HOUR = 3600.0


def _save(fig, path: Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")  # "tight": legends placed below an axis stay in the image
    _pyplot().close(fig)
    return path


# ---------------------------------------------------------------------- Figure 4
def _experiment_clock(rows: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """(env steps, experiment time s) of a run's training episodes: the time by which that many steps were
    collected (running maximum over actors, whose clocks run side by side)."""
    train = sorted((r for r in rows if r.get("eval") is False and r.get("env_steps") is not None),
                   key=lambda r: r["env_steps"])
    steps = np.array([r["env_steps"] for r in train], float)
    t = np.maximum.accumulate([r.get("experiment_time") or r.get("time") or 0.0 for r in train]) if train else []
    return steps, np.asarray(t, float)


def eval_curve(run_dir: Path, context: str) -> dict[str, np.ndarray]:
    """A run's evaluation return over training in ``context``: from the ``wildwalk eval`` summaries in
    ``RUN/eval/`` (one per evaluated checkpoint) or, for the run's own periodic evaluations, its metrics.jsonl
    eval rows (training context only). Experiment time is read off the run's training episodes at each point's
    env-step count."""
    run_dir = Path(run_dir)
    rows = read_metrics(run_dir / "metrics.jsonl")
    points: dict[int, list[float]] = {}
    for path in sorted((run_dir / "eval").glob(f"{context}-*.json")):
        if path.name.endswith(".trajectories.json"):
            continue
        s = json.loads(path.read_text())
        if s.get("context") == context:
            points.setdefault(int(s["env_steps"]), []).append(float(s["episode_return_mean"]))
    if context == _training_context(run_dir):  # the run's own periodic evaluations are in this context too
        for r in rows:
            if r.get("eval") is True and r.get("episode_return") is not None:
                points.setdefault(int(r["env_steps"]), []).append(float(r["episode_return"]))
    steps = np.array(sorted(points), float)
    ret = np.array([np.mean(points[int(s)]) for s in steps])
    clock_steps, clock_t = _experiment_clock(rows)
    hours = np.interp(steps, clock_steps, clock_t) / HOUR if len(clock_steps) else np.zeros_like(steps)
    return {"env_steps": steps, "experiment_hours": hours, "return": ret}


def _training_context(run_dir: Path) -> str:
    config = json.loads((Path(run_dir) / "config.json").read_text())
    return config["train"].get("context") or (config.get("sim") or {}).get("context") or "nominal"


def mean_and_band(curves: Sequence[tuple[np.ndarray, np.ndarray]], points: int = 50):
    """Seeds on a common x grid (their overlap): (x, mean, lower, upper) with a 95% Student-t confidence band
    (no band from one seed)."""
    from scipy import stats

    curves = [(x, y) for x, y in curves if len(x)]
    if not curves:
        return (np.array([]),) * 4
    lo, hi = max(x[0] for x, _ in curves), min(x[-1] for x, _ in curves)
    grid = np.linspace(lo, hi, points) if hi > lo else np.array([lo])
    ys = np.stack([np.interp(grid, x, y) for x, y in curves])
    mean = ys.mean(axis=0)
    n = len(ys)
    if n < 2:
        return grid, mean, mean, mean
    half = stats.t.ppf(0.975, n - 1) * ys.std(axis=0, ddof=1) / np.sqrt(n)
    return grid, mean, mean - half, mean + half


def learning_curves(runs: Mapping[str, Sequence[Path]], out_dir: Path,
                    contexts: Sequence[str] = ("nominal", "extra-wall")) -> list[Path]:
    """Figure 4. ``runs``: agent name -> its seeds' run directories. Writes ``fig4_return_vs_env_steps.png`` and
    ``fig4_return_vs_experiment_time.png``, one panel per test context."""
    plt = _pyplot()
    written = []
    for x_key, x_label, name in (("env_steps", "environment steps", "fig4_return_vs_env_steps.png"),
                                 ("experiment_hours", "experiment time (h)", "fig4_return_vs_experiment_time.png")):
        fig, axes = plt.subplots(1, len(contexts), figsize=(6 * len(contexts), 4.2), sharey=True, squeeze=False)
        for ax, context in zip(axes[0], contexts):
            for agent, dirs in runs.items():
                curves = [(c[x_key], c["return"]) for c in (eval_curve(d, context) for d in dirs)]
                x, mean, lower, upper = mean_and_band(curves)
                if not len(x):
                    continue
                colour = AGENT_COLOURS.get(agent)
                seeds = sum(1 for c in curves if len(c[0]))
                ax.plot(x, mean, color=colour, marker="o" if len(x) == 1 else None,
                        label=f"{agent} ({seeds} seed{'s' if seeds != 1 else ''})")
                if seeds > 1:
                    ax.fill_between(x, lower, upper, color=colour, alpha=0.2, linewidth=0)
            ax.set_title(f"Tested in the {CONTEXT_TITLES.get(context, context)}")
            ax.set_xlabel(x_label)
            ax.grid(alpha=0.3)
            ax.legend(loc="best", fontsize=8, title="agent (shaded: 95% CI)", title_fontsize=8)
        axes[0][0].set_ylabel("evaluation episode return (mean action)")
        fig.suptitle("Learning curves: trained in the open court, tested with and without the extra wall")
        written.append(_save(fig, Path(out_dir) / name))
    return written


# ---------------------------------------------------------------------- Figure 5
def _training_rows(run_dir: Path) -> list[dict]:
    rows = read_metrics(Path(run_dir) / "metrics.jsonl")
    return sorted((r for r in rows if r.get("eval") is False and r.get("episode_return") is not None
                   and r.get("time") is not None), key=lambda r: r["time"])


def downtime_gap(times: list[np.ndarray], gap_s: float | None = None) -> float:
    """Seconds between two episodes of one robot beyond which it counts as down: ``gap_s``, or ten typical
    episode intervals (at least 30 s). Typical is the lower median of every robot's intervals together: the robots
    of one run do one task at one control rate, while one robot alone may have too few episodes to tell (with two,
    its only interval is the downtime itself). The lower median, because with an even number of intervals the mean
    of the middle two would let one long downtime among few episodes raise the bar above itself."""
    if gap_s is not None:
        return float(gap_s)
    d = np.concatenate([np.diff(t) for t in times]) if times else np.zeros(0)
    return max(30.0, 10.0 * float(np.percentile(d, 50, method="lower"))) if len(d) else 30.0


def robot_uptime(rows: list[dict], down: np.ndarray) -> np.ndarray:
    """Seconds a robot had been on at the end of each of its episodes (rows in time order).

    From its own experiment clock when the rows carry ``experiment_time`` — the time the robot was on, stand-ups
    included (:mod:`wildwalk.task.clock`); a clock that went back means the robot's process restarted, and the new
    reading adds on. Otherwise from the wall-clock ``time`` between its episodes, where a downtime gap (``down``)
    counts one typical interval instead of its length."""
    if rows and all(r.get("experiment_time") is not None for r in rows):
        clock = np.array([r["experiment_time"] for r in rows], float)
        step = np.diff(clock, prepend=0.0)
        return np.cumsum(np.where(step >= 0, step, clock))
    t = np.array([r["time"] for r in rows], float)
    d = np.diff(t, prepend=t[0]) if len(t) else t
    typical = float(np.median(d[1:][~down[1:]])) if len(d) > 1 and (~down[1:]).any() else 0.0
    return np.cumsum(np.where(down, typical, d))


def per_robot(rows: list[dict], gap_s: float | None = None) -> dict[Any, dict[str, np.ndarray]]:
    """Per actor: env steps, time, return, ``down`` (True where a downtime gap in ``time`` precedes the episode)
    and its own :func:`robot_uptime` (s)."""
    out = {}
    actors = sorted({r.get("actor") for r in rows}, key=str)
    mine_of = {a: [r for r in rows if r.get("actor") == a] for a in actors}
    times = {a: np.array([r["time"] for r in mine], float) for a, mine in mine_of.items()}
    gap = downtime_gap(list(times.values()), gap_s)
    for actor, mine in mine_of.items():
        t = times[actor]
        down = np.diff(t, prepend=t[0]) > gap
        out[actor] = {"env_steps": np.array([r["env_steps"] for r in mine], float), "time": t,
                      "return": np.array([r["episode_return"] for r in mine], float),
                      "uptime": robot_uptime(mine, down), "down": down}
    return out


def with_gaps(x: np.ndarray, y: np.ndarray, breaks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Insert NaN before every index in ``breaks`` so matplotlib draws no line across a downtime."""
    idx = np.flatnonzero(breaks)
    return np.insert(x.astype(float), idx, np.nan), np.insert(y.astype(float), idx, np.nan)


def distributed_rewards(run_dir: Path, out: Path, sim_run: Path | None = None, gap_s: float | None = None) -> Path:
    """Figure 5 left: each robot's training-episode returns (unsmoothed) against the run's environment steps.
    A robot that was down leaves a gap in its colour; ``sim_run`` adds a simulation run's curve in grey."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    robots = per_robot(_training_rows(run_dir), gap_s)
    for i, (actor, r) in enumerate(robots.items()):
        x, y = with_gaps(r["env_steps"], r["return"], r["down"])
        downs = int(r["down"].sum())
        ax.plot(x, y, color=f"C{i}", linewidth=1,
                label=f"robot {actor}" + (f" ({downs} downtime{'s' if downs != 1 else ''})" if downs else ""))
    if sim_run is not None:
        sim = _training_rows(sim_run)
        sim.sort(key=lambda r: r["env_steps"])
        ax.plot([r["env_steps"] for r in sim], [r["episode_return"] for r in sim], color="0.45", linewidth=1,
                alpha=0.8, label=f"simulation ({Path(sim_run).name})")
    ax.set_xlabel("environment steps (all robots)")
    ax.set_ylabel("training episode return")
    ax.set_title(f"Training episode returns of {len(robots)} robot{'s' if len(robots) != 1 else ''} sharing one "
                 "learner (unsmoothed; gaps: robot down)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _save(fig, out)


def uptime_rewards(shared_run: Path, out: Path, single_run: Path | None = None, gap_s: float | None = None,
                   smooth: int = 10) -> Path:
    """Figure 5 right: episode return (trailing mean of ``smooth`` episodes) against each robot's own uptime —
    robots of ``shared_run`` (which pooled their data) versus the robot of ``single_run`` (alone)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for i, (actor, r) in enumerate(per_robot(_training_rows(shared_run), gap_s).items()):
        ax.plot(r["uptime"] / HOUR, _smooth(r["return"], smooth), color=f"C{i}", label=f"shared data: robot {actor}")
    if single_run is not None:
        for actor, r in per_robot(_training_rows(single_run), gap_s).items():
            ax.plot(r["uptime"] / HOUR, _smooth(r["return"], smooth), color="k", linestyle="--",
                    label=f"single robot ({Path(single_run).name})")
    ax.set_xlabel("the robot's own uptime (h)")
    ax.set_ylabel(f"training episode return (mean of {smooth})")
    ax.set_title("Episode return against per-robot uptime: shared data vs a single robot")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _save(fig, out)


# ---------------------------------------------------------------------- Figures 3 and 6
def _draw_court(ax, court: dict[str, Any]) -> None:
    import matplotlib.patches as mpatches

    hx, hy = court["half_x"], court["half_y"]
    ax.add_patch(mpatches.Rectangle((-hx, -hy), 2 * hx, 2 * hy, facecolor="#dbe8f5", edgecolor="0.25",
                                    linewidth=4, zorder=0, label="court walls"))
    if court.get("extra_wall"):
        (x0, y0), (x1, y1) = court["extra_wall"]
        ax.plot([x0, x1], [y0, y1], color="#c8a46e", linewidth=6, solid_capstyle="butt", zorder=1,
                label="extra wall")
    if court.get("removed_wall"):
        (x0, y0), (x1, y1) = court["removed_wall"]
        ts = np.linspace(0, 1, 15)
        ax.plot(x0 + ts * (x1 - x0), y0 + ts * (y1 - y0), "o", color="white", markeredgecolor="0.5",
                markersize=5, zorder=1, label="wall removed (where it was)")
    ax.set_xlim(-hx - 0.2, hx + 0.2)
    ax.set_ylim(-hy - 0.2, hy + 0.2)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def trajectories_figure(panels: Sequence[tuple[str, Path]], out: Path, title: str,
                        start_colour: str = "white") -> Path:
    """Top-down true paths, one panel per (panel title, ``*.trajectories.json`` of an evaluation). Squares mark
    starts, crosses falls, red dots each episode's first wall contact."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 5.4), squeeze=False)
    for ax, (panel_title, path) in zip(axes[0], panels):
        meta, trajectories = read_trajectories(path)
        _draw_court(ax, meta["court"])
        for i, t in enumerate(trajectories):
            colour = f"C{i % 10}"
            ax.plot(t.xy[:, 0], t.xy[:, 1], color=colour, linewidth=1.5, zorder=2,
                    label=f"episode {i + 1}: {t.distance:.1f} m in {t.duration_s:.0f} s")
            ax.plot(*t.xy[0], "s", color=start_colour, markeredgecolor="k", markersize=9, zorder=3,
                    label="start" if i == 0 else None)
            if t.fell:
                ax.plot(*t.xy[-1], "x", color="k", markersize=8, zorder=3, label="fell" if i == 0 else None)
            first = t.first_contact_xy
            if first is not None:
                ax.plot(*first, "o", color="red", markersize=7, zorder=4, label="first wall contact")
        handles, labels = ax.get_legend_handles_labels()
        unique = dict(zip(labels, handles))
        ax.legend(unique.values(), unique.keys(), loc="upper left", bbox_to_anchor=(0.0, -0.12), fontsize=7,
                  ncol=2, frameon=False)
        ax.set_title(f"{panel_title}\n({meta.get('checkpoint')}, {meta.get('env_steps')} env steps)", fontsize=10)
    fig.suptitle(title, y=1.03)
    return _save(fig, out)


def latest_trajectories(run_dir: Path, context: str) -> Path | None:
    """The newest ``RUN/eval/<context>-<time>.trajectories.json``, if any."""
    found = [p for p in sorted((Path(run_dir) / "eval").glob(f"{context}-*.trajectories.json"))
             if p.name[len(context) + 1:][:1].isdigit()]
    return found[-1] if found else None


def court_figures(run_dir: Path, out_dir: Path) -> list[Path]:
    """Figures 3 and 6 from a run's newest evaluations (those contexts that were evaluated)."""
    written = []
    for name, pair, title, colour in (
        ("fig3_trajectories.png", (("nominal", "Training setup: open court"),
                                   ("extra-wall", "Test setup: extra wall")),
         "Top-down true trajectories of the policy (mean action), random starts", "white"),
        ("fig6_wall_reaction.png", (("wall-reaction-open", "Wall removed"), ("wall-reaction", "Wall present")),
         "Reaction to a wall on the robot's turning side (same start, with and without the wall)", "red"),
    ):
        panels = [(t, p) for c, t in pair if (p := latest_trajectories(run_dir, c)) is not None]
        if panels:
            written.append(trajectories_figure(panels, Path(out_dir) / name, title, colour))
    return written
