"""Policies trained with wildwalk and shipped in the package, so a new user can watch the OP3 walk before training.

Each is a directory ``wildwalk/pretrained/<name>/`` in the layout :mod:`wildwalk.training.policy_file` describes
(``wildwalk export`` writes it; ``provenance.json`` says which run, how many env steps, and how it evaluated).
``wildwalk eval --pretrained NAME`` and ``wildwalk video --pretrained NAME`` copy it into a run directory of the
user's (default ``runs/pretrained-NAME``), because evaluation writes its episodes and reports next to the policy and
an installed package may be read-only.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from wildwalk.errors import WildwalkError
from wildwalk.training.policy_file import POLICY_FILE

ROOT = Path(__file__).resolve().parent


def names() -> list[str]:
    """The shipped policies."""
    return sorted(p.name for p in ROOT.iterdir() if (p / POLICY_FILE).is_file() and (p / "config.json").is_file())


def source(name: str) -> Path:
    if name not in names():
        raise WildwalkError(f"no pretrained policy {name!r}; shipped: {', '.join(names()) or 'none'}")
    return ROOT / name


def materialise(name: str, run_dir: Path | None = None) -> Path:
    """A run directory holding pretrained policy ``name`` (copied there unless it is already); returns it.

    A directory that already holds another run is refused rather than mixed with it."""
    src = source(name)
    run_dir = Path(run_dir) if run_dir is not None else Path("runs") / f"pretrained-{name}"
    if (run_dir / "config.json").exists():
        held = run_dir / POLICY_FILE
        if not (held.is_file() and held.read_bytes() == (src / POLICY_FILE).read_bytes()):
            raise WildwalkError(f"{run_dir} already holds a run that is not pretrained policy {name!r}; "
                                "choose another --run-dir")
        return run_dir
    run_dir.mkdir(parents=True, exist_ok=True)
    for f in src.iterdir():
        if f.is_file() and not f.name.startswith("__"):
            shutil.copyfile(f, run_dir / f.name)
    return run_dir
