"""The report's "Prior data" section: which earlier runs' episodes and networks a run started from, how much of
them, and with which reward (from ``RUN/prior.json``, :mod:`wildwalk.training.prior_data`).

Why in the report and not only in config.json: config.json says what was asked for; this says what was found — the
episodes and steps actually loaded per source, what was skipped, whether rewards were recomputed exactly or from the
observation, and how the reward changed — so a learning curve is never read without knowing what it started from.
"""

from __future__ import annotations

import html
from pathlib import Path

from wildwalk.training.prior_data import read_record


def _source_row(source: dict) -> str:
    changes = source.get("reward_changes")
    if changes is None:
        changed = "unknown (no readable config.json)"
    elif changes:
        changed = ", ".join(f"{k} {v[0]!r} → {v[1]!r}" for k, v in sorted(changes.items()))
    else:
        changed = "same reward"
    modes = ", ".join(f"{k} {v}" for k, v in (source.get("rewards") or {}).items() if v)
    skipped = ", ".join(f"{k} {v}" for k, v in (source.get("skipped") or {}).items() if v) or "none"
    per_step = source.get("reward_per_step_relabelled")
    cells = [f"<code>{html.escape(str(source.get('path')))}</code>", str(source.get("episodes")),
             f"{source.get('steps', 0):,}", html.escape(modes or "–"), html.escape(changed),
             "–" if per_step is None else f"{source.get('reward_per_step_stored'):.4f} → {per_step:.4f}",
             html.escape(skipped), html.escape(", ".join(source.get("dropped_observation_keys") or []) or "–")]
    return "<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>"


def prior_html(run_dir: Path) -> str:
    """The section's HTML, or "" for a run that used no prior data and no initial networks."""
    loads = read_record(Path(run_dir))
    if not loads:
        return ""
    head = "".join(f"<th>{h}</th>" for h in ("Source", "Episodes", "Steps", "Rewards (how recomputed)",
                                             "Reward changes", "Reward per step stored → used", "Skipped",
                                             "Observation keys dropped"))
    parts = ['<h2>Prior data</h2><p>Episodes of earlier runs in a second replay, mixed into every batch; rewards '
             "recomputed for this run's task (<code>prior.json</code>).</p>"]
    for entry in loads:
        what = "resume" if entry.get("resume") else "start"
        line = f"<p><b>{html.escape(str(entry.get('time')))}</b> ({what}): "
        if entry.get("sources"):
            line += (f"{entry.get('episodes', 0)} prior episodes, {entry.get('steps', 0):,} steps, "
                     f"{entry.get('fraction', 0):g} of every batch.")
        else:
            line += "no prior episodes."
        init = entry.get("init_from")
        if init:
            line += f" Networks initialised from <code>{html.escape(str(init.get('checkpoint')))}</code>."
        parts.append(line + "</p>")
        if entry.get("sources"):
            parts.append(f'<table class="prior"><tr>{head}</tr>'
                         + "".join(_source_row(s) for s in entry["sources"]) + "</table>")
    return "".join(parts)
