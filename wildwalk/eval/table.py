"""Table 2: a policy's evaluation in every context, as Markdown (to read) and JSON (to compare runs).

Why built from the saved evaluation summaries: each row is exactly one ``wildwalk eval`` result
(``RUN/eval/<context>-<time>.json``, written by :func:`wildwalk.eval.evaluate.evaluate`), so the table can never
disagree with the numbers ``wildwalk eval --json`` printed, and a report can rebuild it without re-running.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from wildwalk.eval.contexts import EVAL_CONTEXTS, TABLE2_CONTEXTS

# (summary key, column title, decimals); "±" columns use <key>_mean and <key>_std
COLUMNS: tuple[tuple[str, str, int], ...] = (
    ("per_step_reward", "Per-step reward", 3),
    ("episode_length", "Episode length (steps)", 0),
    ("forward_speed_mean", "Forward speed (m/s)", 3),
    ("distance", "Distance (m)", 2),
    ("falls_per_minute", "Falls / min", 2),
    ("wall_contacts_mean", "Wall contacts / episode", 2),
)
ROW_KEYS = ("episodes", "per_step_reward_mean", "per_step_reward_std", "episode_length_mean", "episode_length_std",
            "episode_return_mean", "forward_speed_mean", "distance_mean", "distance_std", "falls", "falls_per_minute",
            "wall_contacts_mean", "wall_side", "checkpoint", "env_steps")


def latest_summaries(run_dir: Path) -> dict[str, tuple[Path, dict[str, Any]]]:
    """The newest saved evaluation summary of each context in ``RUN/eval/`` (context -> (path, summary))."""
    found: dict[str, tuple[Path, dict[str, Any]]] = {}
    for path in sorted((Path(run_dir) / "eval").glob("*.json")):  # names end in a timestamp: newest last
        if path.name.endswith(".trajectories.json") or path.name.startswith("table2"):
            continue
        summary = json.loads(path.read_text())
        if summary.get("context"):
            found[summary["context"]] = (path, summary)
    return found


def build_table(summaries: dict[str, tuple[Path, dict[str, Any]]]) -> dict[str, Any]:
    """Table 2 as data: one row per context (in :data:`EVAL_CONTEXTS` order), the summary's numbers as they are."""
    rows = []
    for name in sorted(summaries, key=lambda n: list(EVAL_CONTEXTS).index(n) if n in EVAL_CONTEXTS else 99):
        path, summary = summaries[name]
        label = EVAL_CONTEXTS[name].label if name in EVAL_CONTEXTS else name
        row = {"context": name, "label": label, "source": path.name}
        row.update({k: summary[k] for k in ROW_KEYS if k in summary})
        rows.append(row)
    return {"columns": [title for _, title, _ in COLUMNS], "rows": rows}


def cell(row: dict[str, Any], key: str, decimals: int) -> str:
    if f"{key}_mean" in row:
        mean, std = row[f"{key}_mean"], row.get(f"{key}_std")
        return f"{mean:.{decimals}f} ± {std:.{decimals}f}" if std is not None else f"{mean:.{decimals}f}"
    return f"{row[key]:.{decimals}f}" if row.get(key) is not None else "–"


def to_markdown(table: dict[str, Any]) -> str:
    header = ["Evaluation context", *table["columns"], "Episodes"]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join(["---"] + ["---:"] * (len(header) - 1)) + "|"]
    for row in table["rows"]:
        cells = [row["label"], *(cell(row, key, d) for key, _, d in COLUMNS), str(row.get("episodes", "–"))]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def write_table(run_dir: Path) -> tuple[Path, Path, dict[str, Any]]:
    """Build Table 2 from ``RUN/eval/`` and write ``table2.md`` and ``table2.json`` there."""
    table = build_table(latest_summaries(run_dir))
    out = Path(run_dir) / "eval"
    md, js = out / "table2.md", out / "table2.json"
    md.write_text("Table 2: evaluation of the learned policy under various contexts (mean ± std over episodes; "
                  "speed, distance, falls and contacts from the simulator's true state).\n\n" + to_markdown(table))
    js.write_text(json.dumps(table, indent=2, sort_keys=True) + "\n")
    return md, js, table


def evaluate_all_contexts(run_dir: Path, episodes: int, seed: int) -> dict[str, Any]:
    """``wildwalk eval`` in every context, ``nominal`` first (its turning bias places the wall-reaction wall)."""
    from wildwalk.eval.evaluate import evaluate  # the simulator and JAX load only now

    for name in TABLE2_CONTEXTS:
        evaluate(Path(run_dir), name, episodes, seed)
    return write_table(Path(run_dir))[2]
