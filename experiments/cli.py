"""The ``ckik`` command line.

Every sub-command lives in its own module of :mod:`experiments.commands` and is
listed once in :data:`experiments.commands.COMMANDS`. Errors caused by the user
(:class:`~ckik_qp.exceptions.CkikError`, wrong command-line syntax, and any
file-system error a command did not turn into one) are printed as one line and
exit with status 2; no traceback.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Sequence
from typing import NoReturn

from ckik_qp import __version__
from ckik_qp.exceptions import CkikError
from experiments.commands import COMMANDS

_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|nan)$", re.IGNORECASE)


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line, like every other error of ``ckik``.

    argparse prints the whole usage block before the message; for a wrong
    option value that buries the one line that says what is wrong. The
    sub-command parsers are of this class too (``add_subparsers`` uses the
    parent's class).
    """

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered sub-command."""
    parser = _Parser(
        prog="ckik",
        description="Compare constrained IK strategies on constant-curvature continuum manipulators.",
    )
    parser.add_argument("--version", action="version", version=f"ckik-qp {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMANDS:
        module.register(sub)
    return parser


def protect_negative_numbers(argv: Sequence[str]) -> list[str]:
    """Let negative numbers such as ``-1e-3`` be positionals.

    argparse treats ``-1e-3`` as an unknown option. A leading space makes it a
    positional; ``float(" -1e-3")`` still parses it.
    """
    return [f" {a}" if _NUMBER.match(a) else a for a in argv]


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ckik`` console script; returns the exit status."""
    args_in = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(protect_negative_numbers(args_in))
    try:
        return int(args.handler(args) or 0)
    except CkikError as e:
        print(f"ckik {args.command}: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `ckik run ... | head`
        return 0
    except OSError as e:  # a file-system error no command anticipated (disk full, ...): still one line
        where = f"{e.filename}: " if e.filename else ""
        print(f"ckik {args.command}: error: {where}{type(e).__name__}: {e.strerror or e}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
