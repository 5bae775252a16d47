"""``ckik view FILE.yaml [--case NAME] [--strategy NAME]... --out run.html``: an interactive page of runs.

Runs one case of a case file (or one path of a tracking file) with every selected
strategy and writes one self-contained HTML page (plotly.js inlined, works
offline): the manipulator's backbone of every strategy side by side, animated
with a time slider and a play button, the start, the target pose and the
variables at a limit marked, and the error curves with a cursor at the current
frame (see :mod:`experiments.view`).
"""

from __future__ import annotations

import argparse
import sys

from experiments.commands.common import add_set_option

#: Default and largest ``--frames`` (as :data:`experiments.view.sampling.DEFAULT_FRAMES` and ``MAX_FRAMES``;
#: repeated here so that ``ckik view --help`` imports neither numpy nor plotly).
DEFAULT_FRAMES = 200
MAX_FRAMES = 1000


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "view",
        help="an interactive HTML page animating the runs of one case or tracking path",
        description=(
            "Run one case of a case file, or one path of a tracking file, with every strategy and write one "
            "self-contained HTML page (plotly, works offline): one 3-D scene per strategy animated with a time "
            "slider, start, target and limits marked, error curves with a time cursor."
        ),
    )
    p.add_argument("file", help="a case file (cases:, as ckik run takes) or a tracking file (paths:, as ckik track)")
    p.add_argument("--case", metavar="NAME", help="the case, or the tracking path, to show (default: the first)")
    p.add_argument(
        "--strategy", action="append", metavar="NAME", help="use this strategy instead of the file's (repeatable)"
    )
    p.add_argument("--out", required=True, metavar="FILE.html", help="the page to write (parent folders created)")
    p.add_argument(
        "--frames",
        type=int,
        default=DEFAULT_FRAMES,
        metavar="N",
        help=f"at most N animation frames, evenly spaced in time (default {DEFAULT_FRAMES}, 2 to {MAX_FRAMES})",
    )
    add_set_option(p)
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ckik_qp.exceptions import InvalidInput
    from ckik_qp.extras import require
    from experiments.commands.common import settings_overrides

    require("plotly", "view", "interactive views (ckik view)")
    from experiments.view import build_view, load_source, write_view
    from experiments.view.sampling import check_frames

    frames = check_frames(args.frames)
    out = Path(args.out)
    if out.is_dir():
        raise InvalidInput("--out", args.out, "a file path for the HTML page, not a folder")
    if out.exists() and not args.force:  # before the runs: fail at once
        raise InvalidInput("--out", args.out, "a file that does not exist yet (or --force to overwrite it)")
    source = load_source(args.file, args.case, args.strategy, settings_overrides(args.set))
    view = build_view(source, frames)
    size = write_view(view, out, force=args.force)
    what = "case" if source.kind == "case" else "path"
    n = len(source.runs)
    print(
        f"wrote {out}: {size / 1e6:.2f} MB, {what} {source.name!r}, {n} {'strategy' if n == 1 else 'strategies'} "
        f"({', '.join(source.labels)}), {len(view.indices)} frame{'' if len(view.indices) == 1 else 's'}",
        file=sys.stderr,
    )
    print(out)
    return 0
