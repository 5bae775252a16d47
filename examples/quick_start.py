"""Quick start: the paper's Table III from Python, as ``ckik reproduce`` runs it.

Loads the shipped case file ``experiments/configs/paper_table3.yaml`` (the two
cases of Table III with the settings of Sec. IV), runs every case with every
registered strategy, prints one row per run and writes the records as JSON.

Run::

    python examples/quick_start.py [--strategy NAME]... [--out DIR]

``--out`` defaults to ``./example-output``; the records go to ``DIR/quick_start.json``.
The first run of the project compiles its kernels (about a minute); later runs
take a few seconds.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import solvers
from experiments.config.cases import load_case_file
from experiments.runner import config_path, run_case_file, with_strategies


def main(argv: list[str] | None = None) -> int:
    """Run Table III and print the outcome of every (case, strategy) run."""
    parser = argparse.ArgumentParser(description="The paper's Table III from Python.")
    parser.add_argument("--strategy", action="append", help="strategy name (repeatable; default: every registered)")
    parser.add_argument("--out", type=Path, default=Path("example-output"), help="output folder")
    args = parser.parse_args(argv)

    # The case file gives the robot (Table II), the settings (Sec. IV) and the two cases.
    case_file = with_strategies(load_case_file(config_path("paper_table3.yaml")), args.strategy or solvers.available())
    s = case_file.settings
    print(f"Table III: dt = {s.dt:g} s, thresholds {s.position_tolerance:g} mm / {s.orientation_tolerance:g} rad")
    records = run_case_file(case_file, record_trace=False)

    print("case  strategy  converged iterations  eps_p [mm] eps_R [rad] failure")
    for rec in records:
        r = rec.result  # a ckik_qp.IKResult
        print(
            f"{rec.case:<5} {rec.label:<9} {'yes' if r.converged else 'no':<9} {r.iterations:>10} "
            f"{r.position_error:>11.3g} {r.orientation_error:>11.3g} {r.failure or '-'}"
        )

    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "quick_start.json"
    path.write_text(json.dumps([rec.record() for rec in records], indent=1))
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
