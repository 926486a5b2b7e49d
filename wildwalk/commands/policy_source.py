"""The ``--run-dir RUN`` / ``--pretrained NAME`` pair of the commands that run a trained policy (eval, video, show):
one definition, so they take and resolve it alike."""

from __future__ import annotations

from pathlib import Path

from wildwalk.errors import WildwalkError


def add_policy_source(parser, what: str) -> None:
    """--run-dir RUN, or --pretrained NAME (a policy shipped in wildwalk.pretrained, copied into --run-dir or
    runs/pretrained-NAME first): shared by the commands that run a trained policy."""
    parser.add_argument("--run-dir", type=Path, default=None, help=f"the run whose latest policy to {what}")
    parser.add_argument("--pretrained", default=None, metavar="NAME",
                        help="a policy shipped with wildwalk instead of a run of yours (e.g. blind); copied into "
                             "--run-dir, default runs/pretrained-NAME")


def resolve_policy_source(args) -> Path:
    if args.pretrained is None:
        if args.run_dir is None:
            raise WildwalkError("give --run-dir RUN, or --pretrained NAME for a policy shipped with wildwalk")
        return args.run_dir
    from wildwalk.pretrained import materialise

    args.run_dir = materialise(args.pretrained, args.run_dir)
    return args.run_dir
