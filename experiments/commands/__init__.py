"""Sub-commands of ``ckik``: one module each, registered by one line below.

Each module has ``register(subparsers)``, which adds its parser and sets
``handler`` (a function of the parsed arguments returning an exit status).
A module imports at its top only what building its parser needs; everything
else is imported inside its handler, so that ``ckik --help`` and
``ckik CMD --help`` start in a fraction of a second.
"""

from __future__ import annotations

from types import ModuleType

from experiments.commands import (
    bench,
    compare,
    export,
    failures,
    fk,
    plot,
    plot_sweep,
    reproduce,
    run,
    sweep,
    table,
    track,
    view,
    warmup,
)

COMMANDS: list[ModuleType] = [
    fk,
    run,
    reproduce,
    plot,
    sweep,
    table,
    compare,
    export,
    failures,
    plot_sweep,
    bench,
    track,
    view,
    warmup,
]
