"""``wildwalk report``: everything about one run on one self-contained HTML page.

The page holds the run's configuration, its learning curves (``wildwalk plot``, :mod:`wildwalk.eval.curves`), per-robot returns (Figure 5),
Table 2 (``wildwalk eval`` in every context), the top-down trajectories (Figures 3 and 6) and a video of the latest
policy. Why self-contained: images and video are embedded as data URIs, so the one file can be mailed, archived or
opened on a machine without the run directory; each embedded asset also names the file it came from
(``data-file``), which stays in the run directory. Missing pieces are produced first (a context never evaluated is
evaluated, a missing video is recorded); existing ones are reused, so a report costs seconds once they exist.
"""

from __future__ import annotations

import base64
import html
import json
import time
from pathlib import Path
from typing import Any

from wildwalk.eval.contexts import TABLE2_CONTEXTS
from wildwalk.eval.table import COLUMNS, cell, latest_summaries, write_table

STYLE = """body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:4px 8px}
td.n{text-align:right;font-variant-numeric:tabular-nums}th{background:#f3f3f3}
img,video{max-width:100%;border:1px solid #ddd;margin:0.5em 0}pre{background:#f6f6f6;padding:1em;overflow:auto;
max-height:30em}figure{margin:1em 0}figcaption{color:#555;font-size:0.9em}"""


def _data_uri(path: Path, mime: str) -> str:
    return f"data:{mime};base64,{base64.b64encode(Path(path).read_bytes()).decode('ascii')}"


def _figure(path: Path, run_dir: Path, caption: str) -> str:
    rel = html.escape(str(Path(path).relative_to(run_dir)))
    return (f'<figure><img data-file="{rel}" src="{_data_uri(path, "image/png")}" alt="{html.escape(caption)}">'
            f"<figcaption>{html.escape(caption)} <code>{rel}</code></figcaption></figure>")


def _table_html(table: dict[str, Any]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in ["Evaluation context", *table["columns"], "Episodes",
                                                           "Source"])
    body = []
    for row in table["rows"]:
        cells = [f"<td>{html.escape(row['label'])}</td>"]
        cells += [f'<td class="n">{html.escape(cell(row, key, d))}</td>' for key, _, d in COLUMNS]
        cells += [f'<td class="n">{row.get("episodes", "–")}</td>',
                  f"<td><code>{html.escape(row['source'])}</code></td>"]
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f'<table id="table2"><tr>{head}</tr>{"".join(body)}</table>'


def ensure_evaluations(run_dir: Path, episodes: int, seed: int) -> None:
    """Evaluate (``wildwalk eval``) every context that has no saved evaluation yet, ``nominal`` first."""
    from wildwalk.eval.evaluate import evaluate  # the simulator and JAX load only now

    done = latest_summaries(run_dir)
    for name in TABLE2_CONTEXTS:
        if name not in done:
            evaluate(run_dir, name, episodes, seed)


def build_report(run_dir: Path, out: Path | None = None, episodes: int = 2, seed: int = 12345,
                 video: bool = True, video_steps: int | None = None) -> Path:
    """Write the run's report (default ``RUN/report.html``), producing missing evaluations, figures and video."""
    from wildwalk.eval.curves import plot_run
    from wildwalk.eval.figures import court_figures, distributed_rewards, uptime_rewards

    run_dir = Path(run_dir)
    out = Path(out) if out is not None else run_dir / "report.html"
    config = json.loads((run_dir / "config.json").read_text())
    fig_dir = run_dir / "report"
    ensure_evaluations(run_dir, episodes, seed)
    _, table_json, table = write_table(run_dir)

    shown = html.escape(json.dumps(config, indent=2, sort_keys=True))
    sections = [f'<h2>Configuration</h2><pre id="config">{shown}</pre>']
    from wildwalk.eval.prior_section import prior_html  # "" for a run that started from nothing

    sections.append(prior_html(run_dir))
    captions = {"return_vs_env_steps.png": "Episode return against environment steps.",
                "return_vs_experiment_time.png": "Episode return against experiment time.",
                "learner.png": "The learner's metrics against environment steps (a critic that scores all sampled "
                               "actions alike shows as a falling E-step temperature and a flat Q).",
                "checkpoints.png": "Every checkpoint evaluated so far (wildwalk eval --select): speed and falls per "
                                   "minute; the star marks the fastest at <= 1 fall/min."}
    figures = [(path, captions[path.name]) for path in plot_run(run_dir)]
    figures.append((distributed_rewards(run_dir, fig_dir / "fig5_rewards_per_robot.png"),
                    "Training-episode returns per robot (Figure 5 left)."))
    figures.append((uptime_rewards(run_dir, fig_dir / "fig5_reward_vs_uptime.png"),
                    "Return against each robot's uptime (Figure 5 right)."))
    sections.append("<h2>Learning curves</h2>" + "".join(_figure(p, run_dir, c) for p, c in figures))
    sections.append("<h2>Evaluation (Table 2)</h2><p>Mean action; mean ± std over episodes; speed, distance, falls "
                    "and wall contacts from the simulator's true state (privileged, for evaluation only). JSON: "
                    f"<code>{html.escape(str(table_json.relative_to(run_dir)))}</code>.</p>" + _table_html(table))
    from wildwalk.eval.health_section import health_html  # "" for a run without joint signals

    sections.append(health_html(run_dir, fig_dir, _figure))
    trajectories = court_figures(run_dir, fig_dir)
    sections.append("<h2>Trajectories (Figures 3 and 6)</h2>"
                    + "".join(_figure(p, run_dir, "Top-down true trajectories.") for p in trajectories))
    if video:
        path = run_dir / "videos" / "policy.mp4"
        if not path.exists():
            from wildwalk.eval.video import record_video

            record_video(run_dir, path, None, seed, video_steps)
        rel = html.escape(str(path.relative_to(run_dir)))
        sections.append(f'<h2>Video</h2><video id="policy-video" controls loop muted data-file="{rel}" '
                        f'src="{_data_uri(path, "video/mp4")}"></video><p>Left: the robot\'s camera, as the policy '
                        f"sees it; right: a camera following the robot. <code>{rel}</code></p>")
    title = f"wildwalk run {run_dir.name}"
    page = (f"<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>{html.escape(title)}</title>"
            f"<style>{STYLE}</style></head><body><h1>{html.escape(title)}</h1><p>{html.escape(str(run_dir))} — "
            f"agent <b>{html.escape(str(config['train'].get('agent')))}</b>, env "
            f"{html.escape(str(config['train'].get('env')))}; report written "
            f"{time.strftime('%Y-%m-%d %H:%M:%S')}.</p>{''.join(sections)}</body></html>\n")
    out.write_text(page)
    return out
