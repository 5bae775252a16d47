"""``ckik export DIR --format parquet|csv [--out FILE] [--sweep NAME] [--force]``.

Writes the rows of a sweep folder, the frame of
:func:`experiments.sweeps.store.load_trials`, to one file (encodings:
:mod:`experiments.sweeps.export`, ``docs/sweeps.md``) and prints one line with
the number of rows and the path.
"""

from __future__ import annotations

import argparse
import sys

from experiments.commands.common import sigterm_as_interrupt

#: As :data:`experiments.sweeps.export.FORMATS` (which imports pandas; a test keeps them equal).
FORMATS = ("parquet", "csv")


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "export",
        help="write the rows of a sweep folder to a Parquet or CSV file",
        description="Write every row stored by `ckik sweep ... --out DIR` (the frame of load_trials: one row per "
        "trial x grid point x strategy) to one file. Parquet keeps lists as list columns; CSV writes lists, "
        "mappings and grid values as JSON. The file is written under a temporary name and renamed when complete. "
        "Encodings: docs/sweeps.md.",
    )
    p.add_argument("directory", metavar="DIR", help="output folder of `ckik sweep` (holds sweep.sqlite)")
    p.add_argument("--format", choices=FORMATS, required=True, help="file format (parquet needs ckik-qp[parquet])")
    p.add_argument(
        "--out",
        metavar="FILE",
        help="file to write (default: DIR/trials.<format>, with --sweep DIR/trials-NAME.<format>)",
    )
    p.add_argument("--sweep", metavar="NAME", help="only this sweep of the folder")
    p.add_argument("--force", action="store_true", help="replace FILE if it exists (default: refuse)")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from experiments.sweeps.export import export_trials

    try:
        with sigterm_as_interrupt():  # `kill PID` removes the temporary file, as Ctrl-C does
            result = export_trials(args.directory, args.format, args.out, sweep=args.sweep, force=args.force)
    except KeyboardInterrupt:
        print("ckik export: interrupted; no partial file is left", file=sys.stderr)
        return 130
    print(f"wrote {result.rows} row{'s' if result.rows != 1 else ''} to {result.path}")
    return 0
