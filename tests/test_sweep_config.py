"""Sweep configs: valid files load, every kind of bad input names the key path, value and expectation."""

from __future__ import annotations

import pytest

from ckik_qp import InvalidInput
from experiments.cli import main
from experiments.config.sweep import load_sweep, parse_sweep
from experiments.config.yamlio import parse_yaml
from experiments.runner import config_path

GOOD = """
name: small
robot: paper
settings: {max_iterations: 300}
strategies: [crmrc, {name: drm, label: drm-always, priority: always}, drm]
grid:
  strategy.damping: [1.0e-6, 1.0e-3]
  strategy.priority: [reduced, always]
sampler: {kind: near_limit, count: [1, 2]}
seed: 0
trials: 10
"""


def _parse(text: str, source: str = "sweep.yaml"):
    return parse_sweep(parse_yaml(text), source)


def test_good_config_and_grid_expansion():
    cfg = _parse(GOOD)
    assert cfg.name == "small" and cfg.trials == 10 and cfg.seed == 0 and cfg.settings.max_iterations == 300
    assert [s.label for s in cfg.strategies] == ["crmrc", "drm-always", "drm"]
    points = cfg.points()
    assert [p.values for p in points] == [
        (1e-6, "reduced"),
        (1e-6, "always"),
        (1e-3, "reduced"),
        (1e-3, "always"),
    ]
    runs = cfg.runs()
    # crmrc has no `priority`: it runs only where priority is at its first value, without a priority column
    crmrc = [r for r in runs if r.strategy.label == "crmrc"]
    assert [r.point.index for r in crmrc] == [0, 2]
    assert [r.grid for r in crmrc] == [{"strategy.damping": 1e-6}, {"strategy.damping": 1e-3}]
    drm = [r for r in runs if r.strategy.label == "drm-always"]
    assert [r.strategy.params for r in drm][1] == {"priority": "always", "damping": 1e-6}
    # the grid overrides a strategy's own parameter
    assert drm[2].strategy.params == {"priority": "reduced", "damping": 1e-3}
    assert len(runs) == 2 + 4 + 4


def test_name_defaults_to_file_stem_and_settings_grid_applies_to_everyone():
    text = GOOD.replace("name: small\n", "").replace(
        "  strategy.priority: [reduced, always]\n", "  settings.twist: [saturated, constant]\n"
    )
    cfg = _parse(text, "/some/where/my_sweep.yaml")
    assert cfg.name == "my_sweep"
    runs = cfg.runs()
    assert len(runs) == 4 * 3
    assert {r.settings.twist.value for r in runs} == {"saturated", "constant"}
    assert all(r.grid.keys() == {"strategy.damping", "settings.twist"} for r in runs)


def test_fingerprint_ignores_trials_and_strategies_but_not_inputs():
    a = _parse(GOOD)
    assert a.with_trials(3).fingerprint() == a.fingerprint()
    assert a.with_strategies(["drm"]).fingerprint() == a.fingerprint()
    assert _parse(GOOD.replace("seed: 0", "seed: 1")).fingerprint() != a.fingerprint()
    assert _parse(GOOD.replace("max_iterations: 300", "max_iterations: 301")).fingerprint() != a.fingerprint()


def test_shipped_sweep_configs_load():
    for name, sampler in (
        ("sweep_uniform.yaml", "uniform"),
        ("sweep_near_limit.yaml", "near_limit"),
        ("sweep_damping.yaml", "near_limit"),
    ):
        cfg = load_sweep(config_path(name))
        assert cfg.trials >= 1000 and cfg.sampler.kind == sampler
        assert [s.name for s in cfg.strategies] == ["crmrc", "drm", "hqp"]
        assert cfg.settings.damping == 1e-6 and cfg.settings.max_iterations == 10_000
    damping = load_sweep(config_path("sweep_damping.yaml"))
    assert [a.key for a in damping.grid] == ["strategy.damping"]
    assert [a.values for a in damping.grid] == [(1e-6, 1e-4, 1e-3, 1e-2)]
    assert len(damping.runs()) == 4 * 3
    # same pairs as the near-limit sweep: trial i is the same start and target in both
    near = load_sweep(config_path("sweep_near_limit.yaml"))
    a, b = near.sampler.pairs(5, near.seed), damping.sampler.pairs(5, damping.seed)
    assert all(
        (p.start == q.start).all() and (p.target.position == q.target.position).all() for p, q in zip(a, b, strict=True)
    )


@pytest.mark.parametrize(
    ("old", "new", "message"),
    [
        # wrong type
        ("trials: 10", "trials: ten", r"^trials: got 'ten', expected input should be a valid integer$"),
        ("seed: 0", "seed: 1.5", r"^seed: got 1\.5, expected input should be a valid integer$"),
        ("seed: 0", "seed: -1", r"^seed: got -1, expected input should be greater than or equal to 0$"),
        (
            "grid:\n  strategy.damping: [1.0e-6, 1.0e-3]",
            "grid:\n  strategy.damping: 1.0e-3",
            r"^grid\.strategy\.damping: got 0\.001, expected input should be a valid list$",
        ),
        (
            "settings: {max_iterations: 300}",
            "settings: {max_iterations: 1.5}",
            r"^settings\.max_iterations: got 1\.5, expected an integer >= 0$",
        ),
        (
            "sampler: {kind: near_limit, count: [1, 2]}",
            "sampler: {kind: near_limit, count: one}",
            r"^sampler\.count: got 'one', expected input should be a valid integer$",
        ),
        # unknown key
        ("seed: 0", "seeed: 0", r"^seeed: got 'seeed', expected one of .*'seed'.* \(unknown key\)$"),
        (
            "sampler: {kind: near_limit, count: [1, 2]}",
            "sampler: {kind: near_limit, cont: 1}",
            r"^sampler\.cont: got 'cont', expected one of 'count', 'side', 'spread', 'variables' \(unknown key\)$",
        ),
        (
            "settings: {max_iterations: 300}",
            "settings: {max_iteration: 300}",
            r"^settings\.max_iteration: got 'max_iteration', expected one of .*'max_iterations'",
        ),
        (
            "strategy.priority: [reduced, always]",
            "settings.dtt: [1]",
            r"^grid\.settings\.dtt: got 'dtt', expected one of 'dt', .* \(settings fields\)$",
        ),
        (
            "strategy.priority: [reduced, always]",
            "damping: [1]",
            r"^grid\.damping: got 'damping', expected a key 'settings\.<field>' or 'strategy\.<parameter>'$",
        ),
        (
            "sampler: {kind: near_limit, count: [1, 2]}",
            "sampler: {kind: gaussian}",
            r"^sampler\.kind: got 'gaussian', expected one of 'uniform', 'near_limit', 'file' \(samplers\)$",
        ),
        (
            "sampler: {kind: near_limit, count: [1, 2]}",
            "sampler: {kind: near_limit, variables: [phi]}",
            r"^sampler\.variables\[0\]: got 'phi', expected one of 'L0', 'theta1', 'theta2' "
            r"\(bounded variables of the robot\)$",
        ),
        # inverted limits
        (
            "robot: paper",
            "robot: {preset: paper, feed_limits: [150, 0]}",
            r"^robot\.feed_limits: got \[150\.0, 0\.0\], expected \[low, high\] with low < high "
            r"\(inverted or empty limits\)$",
        ),
        (
            "sampler: {kind: near_limit, count: [1, 2]}",
            "sampler: {kind: uniform, ranges: {L0: [100, 20]}}",
            r"^sampler\.ranges\.L0: got \[100\.0, 20\.0\], expected \[low, high\] with low < high",
        ),
        (
            "sampler: {kind: near_limit, count: [1, 2]}",
            "sampler: {kind: uniform, ranges: {L0: [-10, 20]}}",
            r"^sampler\.ranges\.L0: got \[-10\.0, 20\.0\], expected an interval within the limits of L0 \[0, 150\]$",
        ),
        (
            "sampler: {kind: near_limit, count: [1, 2]}",
            "sampler: {kind: near_limit, count: [2, 1]}",
            r"^sampler\.count: got \[2, 1\], expected \[min, max\] with min <= max \(inverted\)$",
        ),
        # wrong vector length
        (
            "robot: paper",
            "robot: {preset: paper, velocity_limits: [1, 2, 3]}",
            r"^robot\.velocity_limits: got \[1, 2, 3\], expected a list of 6 real numbers \(got length 3\)$",
        ),
        (
            "sampler: {kind: near_limit, count: [1, 2]}",
            "sampler: {kind: uniform, ranges: {L0: [1, 2, 3]}}",
            r"^sampler\.ranges\.L0: got \[1\.0, 2\.0, 3\.0\], expected a list of 2 real numbers \(got length 3\)$",
        ),
        (
            "sampler: {kind: near_limit, count: [1, 2]}",
            "sampler: {kind: near_limit, count: [1, 2, 3]}",
            r"^sampler\.count: got \[1, 2, 3\], expected an integer or \[min, max\] \(got a list of length 3\)$",
        ),
        # NaN
        ("settings: {max_iterations: 300}", "settings: {dt: .nan}", r"^settings\.dt: got nan, expected a finite"),
        (
            "strategy.damping: [1.0e-6, 1.0e-3]",
            "strategy.damping: [1.0e-6, .nan]",
            r"^grid\.strategy\.damping\[1\]: got nan, expected a number, string or bool \(finite\)$",
        ),
        (
            "sampler: {kind: near_limit, count: [1, 2]}",
            "sampler: {kind: near_limit, spread: {angle: .nan}}",
            r"^sampler\.spread\.angle: got nan, expected input should be a finite number$",
        ),
        (
            "sampler: {kind: near_limit, count: [1, 2]}",
            "sampler: {kind: uniform, ranges: {L0: [0, .nan]}}",
            r"^sampler\.ranges\.L0\[1\]: got nan, expected input should be a finite number$",
        ),
        # bad values of the grid and of the sampler
        (
            "strategy.damping: [1.0e-6, 1.0e-3]",
            "strategy.damping: [-1]",
            r"^grid\.strategy\.damping\[0\]: got -1, expected a real number >= 0$",
        ),
        (
            "strategy.damping: [1.0e-6, 1.0e-3]",
            "strategy.damping: [1.0e-3, 1.0e-3]",
            r"^grid\.strategy\.damping: got \[0\.001, 0\.001\], expected values without repeats$",
        ),
        (
            "strategy.priority: [reduced, always]",
            "strategy.priority: [reduced, sometimes]",
            r"^grid\.strategy\.priority\[1\]: got 'sometimes', expected one of 'reduced', 'always'$",
        ),
        (
            "strategy.priority: [reduced, always]",
            "settings.damping: [1.0e-3]",
            r"^grid\.settings\.damping: got 'settings\.damping', expected a key whose column 'damping' no other",
        ),
        (
            "strategy.priority: [reduced, always]",
            "strategy.no_such_parameter: [1]",
            r"^grid\.strategy\.no_such_parameter: got 'no_such_parameter', expected a parameter of at least one",
        ),
        (
            "sampler: {kind: near_limit, count: [1, 2]}",
            "sampler: {kind: near_limit, count: 4}",
            r"^sampler\.count: got 4, expected at most 3, the number of candidate variables$",
        ),
        (
            "sampler: {kind: near_limit, count: [1, 2]}",
            "sampler: {kind: near_limit, spread: {angle: 0}}",
            r"^sampler\.spread\.angle: got 0\.0, expected a real number > 0$",
        ),
        ("trials: 10", "", r"^trials: got None, expected the number of pairs to draw \(an integer >= 1\)"),
        ("name: small", "name: a/b", r"^name: got 'a/b', expected a non-empty sweep name without '/'$"),
    ],
)
def test_schema_errors_name_path_value_and_expectation(old, new, message):
    assert old in GOOD
    with pytest.raises(InvalidInput, match=message):
        _parse(GOOD.replace(old, new))


def test_overrides_are_checked():
    cfg = _parse(GOOD)
    with pytest.raises(InvalidInput, match=r"^--trials: got 0, expected an integer >= 1$"):
        cfg.with_trials(0)
    with pytest.raises(InvalidInput, match=r"^--strategy: got 'hqp2', expected one of 'crmrc', 'drm-always', 'drm'"):
        cfg.with_strategies(["hqp2"])


def test_cli_reports_a_bad_config_in_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(GOOD.replace("trials: 10", "trials: ten"))
    assert main(["sweep", str(bad), "--out", str(tmp_path / "out"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == "ckik sweep: error: trials: got 'ten', expected input should be a valid integer"
    assert not (tmp_path / "out").exists()  # nothing is created for a config that does not validate


def test_the_seed_is_bounded_by_what_the_store_can_keep(tmp_path):
    """2^63 used to pass validation and crash after the first chunk (SQLite INTEGER is signed 64-bit)."""
    text = "name: s\nrobot: paper\nstrategies: [drm]\nsampler: {kind: uniform}\ntrials: 2\nseed: %d\n"
    with pytest.raises(InvalidInput, match=r"^seed: got 9223372036854775808, expected .*9223372036854775807"):
        _parse(text % 2**63)
    from experiments.sweeps.runner import run_sweep
    from experiments.sweeps.store import load_trials

    summary = run_sweep(_parse(text % (2**63 - 1)), tmp_path, workers=0, quiet=True)
    assert summary.computed == 2 and summary.errors == 0
    trials = load_trials(tmp_path)
    assert len(trials) == 2 and (trials["seed"] == 2**63 - 1).all()
