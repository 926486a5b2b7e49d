"""The report's "Joint health" section: per robot, the joints ``wildwalk health`` flags, and the joints x time
picture (:mod:`wildwalk.health`). Empty for a run without OP3 court training episodes (a gym: env)."""

from __future__ import annotations

import html
from pathlib import Path


def health_html(run_dir: Path, fig_dir: Path, figure) -> str:
    """The section's HTML ("" when the run has no joint signals); ``figure(path, run_dir, caption)`` embeds a PNG."""
    from wildwalk.health.plot import plot_health
    from wildwalk.health.run import HEALTH_FILE, assess_run

    report = assess_run(run_dir)
    if not report.robots:
        return ""
    report.save(Path(run_dir) / HEALTH_FILE)
    picture = plot_health(report, Path(fig_dir) / "health.png")
    rows = []
    for name in sorted(report.robots):
        r = report.robots[name]
        mine = [f for f in report.flags if f.robot == name]
        text = "; ".join(f"{f.joint} {f.metric} {f.value:.4g} vs {f.against} {f.reference:.4g}" for f in mine)
        rows.append(f"<tr><td>{html.escape(name)}</td><td class=\"n\">{r.steps:,}</td>"
                    f"<td class=\"n\">{len(r.blocks)}</td><td>{html.escape(text or 'none')}</td></tr>")
    table = ("<table id=\"health\"><tr><th>Robot</th><th>Steps</th><th>Blocks</th><th>Flagged joints</th></tr>"
             + "".join(rows) + "</table>")
    caption = ("Per robot, joints x blocks of training steps: departure of each block's servo estimates from the "
               "reference, as a fraction of the tolerated departure (>1: would be flagged; ! marks flagged joints).")
    return ("<h2>Joint health</h2><p>Servo fits per joint from the commanded and measured joint positions of every "
            f"training episode ({report.block_steps} steps per block, windows of {report.window} blocks), compared "
            f"with the other robots and with each robot's own first window. JSON: <code>{HEALTH_FILE}</code>.</p>"
            + table + figure(picture, run_dir, caption))
