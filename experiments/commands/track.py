"""``ckik track FILE.yaml [--strategy NAME]... [--json]``: follow moving targets."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from experiments.commands.common import add_set_option, output_folder, print_json, settings_overrides

COLUMNS = (
    ("path", "path"),
    ("strategy", "strategy"),
    ("periods", "periods"),
    ("completed", "completed"),
    ("max_position_error", "max eps_p [mm]"),
    ("rms_position_error", "RMS eps_p [mm]"),
    ("max_orientation_error", "max eps_R [rad]"),
    ("rms_orientation_error", "RMS eps_R [rad]"),
    ("limit_contact_periods", "limit-contact periods"),
    ("clamped_periods", "clamped periods"),
    ("time_per_period_us", "us/period"),
)


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser(
        "track",
        help="track moving targets (one IK iteration per control period)",
        description="Follow every path of FILE with every strategy; print tracking metrics.",
    )
    p.add_argument("file", help="YAML tracking file (schema in docs/tracking.md)")
    p.add_argument("--strategy", action="append", metavar="NAME", help="use this strategy instead (repeatable)")
    add_set_option(p)
    p.add_argument("--json", action="store_true", help="print a JSON list of records")
    p.add_argument("--plot", metavar="DIR", help="also write one figure per path into DIR: track-<path>.<fmt>")
    p.add_argument("--format", default="png", help="figure format: png (default), svg or pdf")
    scale = p.add_mutually_exclusive_group()
    scale.add_argument("--log", action="store_true", help="logarithmic error axes in the figures (the default)")
    scale.add_argument("--linear", action="store_true", help="linear error axes from 0 instead")
    p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from ckik_qp.compiled.precompile import precompile
    from ckik_qp.ik.engine import kernels_of
    from ckik_qp.ik.tracking import track
    from ckik_qp.model.paths import Trajectory
    from experiments.config.cases import strategy_specs
    from experiments.config.tracking import load_tracking_file
    from experiments.reports.tables import markdown_table

    tf = load_tracking_file(args.file, settings_overrides(args.set))
    if args.plot:
        from experiments.plots.style import check_format

        check_format(args.format)
        output_folder(args.plot, "--plot")  # before the runs: a bad folder fails at once
    specs = tf.strategies if args.strategy is None else strategy_specs(args.strategy, tf.settings, "--strategy")
    records = []
    written = []
    first = tf.cases[0]
    warm = Trajectory(first.trajectory.times[:3], first.trajectory.positions[:3], first.trajectory.rotations[:3])
    settings = {spec.label: tf.settings_for(spec) for spec in specs}
    boundaries = {label: s.theta_boundary.value for label, s in settings.items()}
    precompile(kernels_of(spec.build(settings[spec.label]) for spec in specs))
    for spec in specs:  # load each strategy's compiled code before any period is timed
        track(tf.robot, spec.build(settings[spec.label]), first.start, warm, settings[spec.label])
    stems: list[str] = []
    if args.plot:
        from experiments.plots.style import file_stems, save
        from experiments.plots.tracking import figure_name, plot_tracking

        stems = file_stems([c.name for c in tf.cases])
    for i, case in enumerate(tf.cases):
        results = []
        for spec in specs:
            s = settings[spec.label]
            res = track(tf.robot, spec.build(s), case.start, case.trajectory, s)
            records.append({"path": case.name, **res.record(), "strategy": spec.label})
            results.append((spec.label, res))
        if args.plot:
            fig = plot_tracking(
                tf.robot, case.name, case.trajectory, results, tf.settings, log=not args.linear, boundaries=boundaries
            ).figure
            written.append(save(fig, Path(args.plot) / figure_name(stems[i], args.format), args.format))
    if args.json:
        print_json(records)
    else:
        if written:
            print(f"wrote {len(written)} figures to {args.plot}", file=sys.stderr)
        print(
            markdown_table(
                [h for _, h in COLUMNS],
                [[r[k] for k, _ in COLUMNS] for r in records],
                ["l", "l", "r", "l", "r", "r", "r", "r", "r", "r", "r"],
            )
        )
    return 0
