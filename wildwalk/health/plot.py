"""The health picture: per robot, joints x time (blocks), coloured by how far each joint is from its reference.

A cell's value is the largest, over the flagged metrics, of |block estimate − reference| / allowed departure
(:mod:`wildwalk.health.assess`): below 1 (pale) within tolerance, above 1 (dark red) a departure that would be
flagged. The reference is the fleet median of the current windows where there are two other robots, else the
robot's own first window (or its first block). Grey: no estimate (the joint was not exercised).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wildwalk.health.assess import TOLERANCES, fleet_reference
from wildwalk.health.run import HealthReport
from wildwalk.robot.base import JOINT_NAMES


def block_scores(report: HealthReport, robot: str) -> tuple[np.ndarray, str]:
    """((20, blocks) largest score over metrics per block, what the reference was)."""
    r = report.robots[robot]
    others = [o.current for name, o in report.robots.items() if name != robot]
    ref = fleet_reference(others)
    if ref is not None:
        reference, label = ref[0], "fleet median"
    elif r.baseline is not None:
        reference, label = r.baseline.value, "own first window"
    else:
        reference, label = r.blocks[0].estimates, "own first block"
    out = np.full((len(JOINT_NAMES), len(r.blocks)), np.nan)
    for i, block in enumerate(r.blocks):
        per_metric = []
        for metric, tol in TOLERANCES.items():
            with np.errstate(invalid="ignore", divide="ignore"):
                per_metric.append(np.abs(block.estimates[metric] - reference[metric]) / tol.of(reference[metric]))
        stack = np.array(per_metric)
        finite = np.isfinite(stack).any(axis=0)
        out[finite, i] = np.nanmax(np.where(np.isfinite(stack), stack, -np.inf)[:, finite], axis=0)
    return out, label


def plot_health(report: HealthReport, path: str | Path, robots: list[str] | None = None) -> Path:
    """Write the picture (PNG) of ``robots`` (default: all) to ``path``."""
    from wildwalk.eval.curves import pyplot

    plt = pyplot()
    names = robots or sorted(report.robots)
    fig, axes = plt.subplots(1, len(names), figsize=(2.2 + 2.6 * len(names), 6.0), squeeze=False, sharey=True)
    cmap = plt.get_cmap("Reds").with_extremes(bad="#cccccc")
    image = None
    flagged = {(f.robot, f.joint) for f in report.flags}
    for ax, name in zip(axes[0], names):
        scores, label = block_scores(report, name)
        image = ax.imshow(np.ma.masked_invalid(scores), aspect="auto", cmap=cmap, vmin=0.0, vmax=2.0,
                          interpolation="nearest")
        blocks = report.robots[name].blocks
        ax.set_title(f"{name}\n({len(blocks)} blocks, vs {label})", fontsize=9)
        ax.set_xlabel(f"block ({report.block_steps} steps each)")
        for j, joint in enumerate(JOINT_NAMES):
            if (name, joint) in flagged:
                ax.annotate("!", (len(blocks) - 0.5, j), xytext=(4, 0), textcoords="offset points", va="center",
                            color="darkred", fontweight="bold", annotation_clip=False)
    axes[0][0].set_yticks(range(len(JOINT_NAMES)), JOINT_NAMES, fontsize=8)
    fig.colorbar(image, ax=axes[0].tolist(), label="departure / allowed (>1: flagged)", shrink=0.8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
