"""Every figure and view draws a strategy label the same way, whatever the order of the labels."""

from __future__ import annotations

import subprocess
import sys

import solvers
from experiments.identity import KNOWN, ordered, strategy_style


def test_every_registered_strategy_has_its_own_colour_and_marker() -> None:
    for name in solvers.available():
        assert name in KNOWN, f"{name} has no fixed look in experiments/identity.py"
    looks = [(KNOWN[n].color, KNOWN[n].marker) for n in solvers.available()]
    assert len({c for c, _ in looks}) == len(looks) and len({m for _, m in looks}) == len(looks)


def test_a_variant_keeps_its_family_look_with_a_dash_of_its_own() -> None:
    s = strategy_style("hqp-scaled")
    assert (s.color, s.marker) == (KNOWN["hqp"].color, KNOWN["hqp"].marker)
    assert s.dash != "solid"


def test_other_labels_look_the_same_in_every_process() -> None:
    here = strategy_style("my_module:Mine")
    code = (
        "from experiments.identity import strategy_style as s; x = s('my_module:Mine'); "
        "print(x.color, x.marker, x.dash)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == [here.color, here.marker, here.dash]


def test_the_order_does_not_depend_on_the_input_order() -> None:
    labels = ["zeta", "wln", "hqp-scaled", "drm", "hqp", "alpha", "crmrc"]
    assert ordered(labels) == ["crmrc", "drm", "hqp", "hqp-scaled", "wln", "alpha", "zeta"]
    assert ordered(list(reversed(labels))) == ordered(labels)


def test_figures_and_the_view_mark_held_and_clamped_updates_alike() -> None:
    from experiments import identity
    from experiments.view.limits import CLAMPED, HELD, STATE_COLORS

    assert STATE_COLORS[HELD] == identity.HELD_COLOR and STATE_COLORS[CLAMPED] == identity.CLAMPED_COLOR
    import experiments.plots.style as style

    assert (style.HELD_COLOR, style.CLAMPED_COLOR) == (identity.HELD_COLOR, identity.CLAMPED_COLOR)
