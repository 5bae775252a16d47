"""Absurd but well-formed inputs: each is one line naming the user's field and value, at once."""

from __future__ import annotations

import warnings

import pytest

from ckik_qp import InvalidInput
from ckik_qp.model.task import MAX_ROTATION_ANGLE, Target
from experiments.cli import main
from experiments.config.yamlio import MAX_DOCUMENT_BYTES, parse_yaml
from experiments.sweeps.runner import check_scheduler_address

CASE = """robot: paper
strategies: [drm]
cases:
  - name: {name}
    start: [100, 0, 0.5, 0, 0.5, 0]
    target: {target}
"""


def _run(argv: list[str], capsys) -> tuple[int, str]:
    try:
        rc = main(argv)
    except SystemExit as e:
        rc = int(e.code or 0)
    return rc, capsys.readouterr().err


def test_a_huge_rotation_vector_names_the_users_field_and_value_without_warnings(tmp_path, capsys):
    case = tmp_path / "c.yaml"
    case.write_text(CASE.format(name="a", target="{position: [0, 0, 100], axis_angle: [1e308, 1e308, 0]}"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # not one RuntimeWarning on the way
        rc, err = _run(["run", str(case)], capsys)
    assert rc == 2
    assert err == (
        "ckik run: error: cases[0].target.axis_angle: got [1e+308, 1e+308, 0.0], expected a rotation vector "
        f"(unit axis times angle) of norm at most {MAX_ROTATION_ANGLE:g} rad\n"
    )


def test_rotation_vectors_up_to_the_bound_are_fine() -> None:
    Target.from_axis_angle([0, 0, 0], [0, 0, MAX_ROTATION_ANGLE])
    with pytest.raises(InvalidInput, match=r"^target\.axis_angle: got \[0\.0, 0\.0, 100001\.0\]"):
        Target.from_axis_angle([0, 0, 0], [0, 0, MAX_ROTATION_ANGLE + 1])


@pytest.mark.parametrize("name", ['"\\x1b[31mred"', '"bell\\a"', '"c1\\x85"', '"nul\\0"'])
def test_control_characters_in_names_never_reach_the_terminal(tmp_path, capsys, name):
    case = tmp_path / "c.yaml"
    case.write_text(CASE.format(name=name, target="{configuration: [100, 0, 0.5, 0, 0.5, 0]}"))
    rc, err = _run(["run", str(case)], capsys)
    assert rc == 2 and err.count("\n") == 1
    assert err.startswith(f"ckik run: error: {case}, cases[0].name: got '")
    assert "expected text without control characters (found U+" in err
    assert not any((ord(c) < 0x20 and c != "\n") or 0x7F <= ord(c) <= 0x9F for c in err)  # escaped, not raw


def test_tabs_and_newlines_in_text_are_fine() -> None:
    assert parse_yaml('description: "two\\nlines\\tand a tab"\n') == {"description": "two\nlines\tand a tab"}


def test_a_document_too_large_to_parse_is_rejected_before_parsing(tmp_path, capsys):
    case = tmp_path / "big.yaml"
    vector = "[" + ", ".join(["0"] * 1_000_000) + "]"  # 3 MB: minutes of PyYAML before
    case.write_text(CASE.format(name="a", target="{configuration: " + vector + "}"))
    rc, err = _run(["run", str(case)], capsys)
    assert rc == 2
    size = case.stat().st_size
    assert err == (
        f"ckik run: error: {case}: got '<YAML document of {size} bytes>', expected a document of at most "
        f"{MAX_DOCUMENT_BYTES} bytes (put bulk data in a CSV file)\n"
    )


def test_a_huge_bench_batch_is_one_line(capsys):
    rc, err = _run(["bench", "--section", "batch", "--batch", "1000000000"], capsys)
    assert (rc, err) == (2, "ckik bench: error: --batch: got 1000000000, expected a batch size in [1, 1000000]\n")


@pytest.mark.parametrize(
    "address",
    ["tcp://127.0.0.1:99999", "tcp://127.0.0.1:port", "http://127.0.0.1:8786", "tcp://:8786", "tcp://h:0", "localhost"],
)
def test_a_malformed_scheduler_address_fails_before_any_connection(tmp_path, capsys, address):
    config = tmp_path / "s.yaml"
    config.write_text("name: s\nsampler: {kind: uniform}\ntrials: 2\n")
    rc, err = _run(["sweep", str(config), "--out", str(tmp_path / "out"), "--scheduler", address], capsys)
    assert rc == 2 and err.count("\n") == 1
    assert err.startswith(f"ckik sweep: error: --scheduler: got '{address}', expected a Dask scheduler address")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "address", ["tcp://127.0.0.1:8786", "127.0.0.1:8786", "tls://scheduler.example:8786", "inproc://x"]
)
def test_well_formed_scheduler_addresses_pass(address: str) -> None:
    assert check_scheduler_address(address) == address


def test_a_field_named_by_a_users_key_with_control_characters_stays_one_escaped_line() -> None:
    """Hypothesis found ``{"\\n": None}``: the unknown-key error quoted the raw newline as the field."""
    from experiments.config.cases import parse_case_file

    with pytest.raises(InvalidInput) as e:
        parse_case_file({"\n\x1b": None})
    assert "\n" not in str(e.value) and "\x1b" not in str(e.value)
    assert str(e.value).startswith("\\n\\x1b: got '\\n\\x1b', expected one of 'cases'")
