"""``ckik view``: the page's frames, slider, strategies and geometry, its errors, and the page in a real browser.

The browser test loads a generated page in headless Chromium (selenium and
chromedriver, with the browser's network switched off), and fails on any console
error, on a request for anything but the page itself, on a page where plotly did
not draw, or on a blank screenshot. It skips only when no Chromium and
chromedriver can be found (``.ci/run`` installs Debian's ``chromium`` and
``chromium-driver``).
"""

from __future__ import annotations

import io
import json
import os
import re
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from ckik_qp import forward
from ckik_qp.exceptions import InvalidInput, MissingExtra, UnknownName
from experiments.cli import main
from experiments.identity import ordered, strategy_style
from experiments.view import DEFAULT_FRAMES, View, build_view, frame_indices, load_source, view_html, write_view
from experiments.view.arrays import decode
from experiments.view.geometry import backbone_parts, polyline
from experiments.view.limits import CLAMPED, HELD
from experiments.view.sampling import envelope_indices
from experiments.view.source import file_kind

from .problems import TABLE3

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "experiments" / "configs"

# Table III #2 cut to 400 iterations: DRM converges (189 iterations); CRMRC is clamped
# at the theta2 limit from the first update and runs to the end.
CASES = f"""
robot: paper
settings: {{max_iterations: 400}}
strategies: [drm, crmrc]
cases:
  - name: "#1"
    start: {TABLE3["#1"][0]}
    target: {{configuration: {TABLE3["#1"][1]}}}
  - name: "#2"
    start: {TABLE3["#2"][0]}
    target: {{configuration: {TABLE3["#2"][1]}}}
  - name: pose
    start: {TABLE3["#1"][0]}
    target: {{position: [10, -40, 150], axis_angle: [0.1, 0.0, 0.3]}}
"""

# A short line from Table III #2's start (theta2 at its limit), 0.3 s of 1 ms periods.
TRACKS = f"""
robot: paper
settings: {{dt: 1.0e-3}}
strategies: [crmrc, drm, {{name: hqp, velocity_limits: scaled, label: hqp-scaled}}]
paths:
  - name: roll
    start: {TABLE3["#1"][0]}
    path: {{type: line, by: [0, 0, 0.001], speed: 0.01, rotate: [0, 0, 0.2]}}
  - name: line
    start: {TABLE3["#2"][0]}
    path: {{type: line, by: [6, 0, 0], speed: 20}}
"""


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("view")
    (d / "cases.yaml").write_text(CASES)
    (d / "tracks.yaml").write_text(TRACKS)
    return {"cases": d / "cases.yaml", "tracks": d / "tracks.yaml", "dir": d}


@pytest.fixture(scope="module")
def case_view(files: dict[str, Path]) -> View:
    return build_view(load_source(files["cases"], "#2"), 50)


@pytest.fixture(scope="module")
def track_view(files: dict[str, Path]) -> View:
    return build_view(load_source(files["tracks"], "line", ["drm", "hqp-scaled"]), 40)


# --- frames, slider, strategies ------------------------------------------------------------------


def test_one_frame_per_subsampled_time_and_one_slider_step_per_frame(case_view: View) -> None:
    fig = case_view.figure
    longest = max(run.entries for run in case_view.source.runs)
    assert longest == 401  # CRMRC runs to max_iterations
    assert len(case_view.indices) == 50
    assert case_view.indices[0] == 0 and case_view.indices[-1] == longest - 1
    assert 189 in case_view.indices  # DRM's last entry (it converged after 189 updates)
    assert np.all(np.diff(case_view.indices) > 0)
    frames = fig["frames"]
    assert [f["name"] for f in frames] == [str(j) for j in range(50)]
    steps = fig["layout"]["sliders"][0]["steps"]
    assert [s["args"][0] for s in steps] == [[f["name"]] for f in frames]
    assert [s["label"] for s in steps] == [f"{t:.3f}" for t in case_view.times]
    np.testing.assert_allclose(case_view.times, case_view.indices * 1e-3)
    for f, t in zip(frames, case_view.times, strict=True):
        assert f["traces"] == list(case_view.animated)
        assert len(f["data"]) == len(case_view.animated)
        assert [s["x0"] for s in f["layout"]["shapes"]] == [pytest.approx(t)] * 3  # the time cursor of 3 panels
    play, pause = fig["layout"]["updatemenus"][0]["buttons"]
    assert play["method"] == pause["method"] == "animate"
    assert play["args"][0] is None and play["args"][1]["fromcurrent"]


def test_every_strategy_appears_in_identity_order_with_its_colour(case_view: View) -> None:
    labels = list(case_view.source.labels)
    assert labels == ordered(["drm", "crmrc"]) == ["crmrc", "drm"]  # the file says drm first
    data = case_view.figure["data"]
    layout = case_view.figure["layout"]
    assert [k for k in layout if k.startswith("scene")] == ["scene", "scene2"]
    for k, label in enumerate(labels):
        scene = "scene" if k == 0 else f"scene{k + 1}"
        body = next(t for t in data if t["name"] == label and t["type"] == "scatter3d")
        assert body["scene"] == scene
        assert body["line"]["color"] == strategy_style(label).color
        curves = [t for t in data if t["name"] == label and t["type"] == "scatter" and t["mode"] == "lines"]
        assert len(curves) == 2  # eps_p and eps_R
        assert {c["line"]["dash"] for c in curves} == {strategy_style(label).dash}
        assert label in layout["annotations"][k]["text"]  # the scene's title
        for f in case_view.figure["frames"]:
            assert label in f["layout"]["annotations"][k]["text"]


def test_the_drawn_backbone_is_the_model_s(case_view: View) -> None:
    source = case_view.source
    data = case_view.figure["data"]
    for run in source.runs:
        body = data.index(next(t for t in data if t["name"] == run.label and t["type"] == "scatter3d"))
        slot = case_view.animated.index(body)
        for j in (0, 17, len(case_view.indices) - 1):
            e = min(int(case_view.indices[j]), run.entries - 1)
            update = case_view.figure["frames"][j]["data"][slot]
            drawn = np.stack([decode(update[a]) for a in "xyz"], axis=1)
            expected = polyline(backbone_parts(source.robot, run.trace.q[e]))
            np.testing.assert_allclose(drawn, expected, atol=1e-4)
            np.testing.assert_allclose(drawn[-1], forward(source.robot, run.trace.q[e]).position, atol=1e-4)


def test_limits_are_marked_in_the_strip_and_the_scene_titles(case_view: View) -> None:
    crmrc, drm = case_view.limits
    assert crmrc.names == ("L0", "theta1", "theta2")
    assert (crmrc.states[1:, 2] == CLAMPED).any()  # CRMRC sits clamped at theta2's limit
    assert not (drm.states == CLAMPED).any()  # DRM never needs the loop's guard
    strip = next(t for t in case_view.figure["data"] if t["type"] == "heatmap")
    z = decode(strip["z"])
    assert strip["y"] == ["crmrc L0", "crmrc theta1", "crmrc theta2", "drm L0", "drm theta1", "drm theta2"]
    assert z.shape[0] == 6 and np.nanmax(z[2]) == CLAMPED
    assert np.isnan(z[3:, -1]).all()  # DRM's run has ended at the last bucket
    titles = [f["layout"]["annotations"][0]["text"] for f in case_view.figure["frames"]]
    assert any("theta2 clamped" in t for t in titles)
    if (drm.states == HELD).any():
        assert any(" held" in f["layout"]["annotations"][1]["text"] for f in case_view.figure["frames"])


def test_the_target_pose_and_the_start_are_drawn(files, case_view: View, track_view: View) -> None:
    names = {t["name"] for t in case_view.figure["data"]}
    assert {"start", "target", "target axes", "target configuration"} <= names
    target = next(t for t in case_view.figure["data"] if t["name"] == "target")
    np.testing.assert_allclose([decode(target[a])[0] for a in "xyz"], case_view.source.target_positions[0], atol=1e-4)
    # A path's target moves: its marker is updated by every frame.
    data = track_view.figure["data"]
    moving = [i for i in track_view.animated if data[i]["name"] == "target"]
    assert len(moving) == 2  # one per scene
    slot = track_view.animated.index(moving[0])
    j = len(track_view.indices) // 2
    drawn = [decode(track_view.figure["frames"][j]["data"][slot][a])[0] for a in "xyz"]
    np.testing.assert_allclose(drawn, track_view.source.target_positions[track_view.indices[j]], atol=1e-4)
    assert "target path" in {t["name"] for t in data}
    # A target given as a pose has no configuration to draw, only its position and axes.
    pose = build_view(load_source(files["cases"], "pose", ["drm"]), 5)
    names = {t["name"] for t in pose.figure["data"]}
    assert {"target", "target axes"} <= names and "target configuration" not in names
    axes = next(t for t in pose.figure["data"] if t["name"] == "target axes")
    tip = np.array([decode(axes[a])[0] for a in "xyz"])
    np.testing.assert_allclose(tip, [10, -40, 150], atol=1e-4)  # the axes start at the target position


def test_the_page_loads_no_script_from_anywhere(case_view: View) -> None:
    page = view_html(case_view)
    assert not re.search(r"<script[^>]*\bsrc\s*=", page, re.IGNORECASE)
    assert not re.search(r"<link[^>]*\bhref\s*=\s*[\"']?https?:", page, re.IGNORECASE)
    assert "Plotly.newPlot" in page and 'id="ckik-view"' in page
    assert page.count("<script") >= 2  # plotly.js itself and the figure, both inline
    assert "<title>ckik view: cases.yaml, case #2</title>" in page


def test_frame_indices_stay_within_the_budget_and_keep_every_run_s_end() -> None:
    assert list(frame_indices([5, 3], 200)) == [0, 1, 2, 3, 4]
    idx = frame_indices([10001, 4809, 190], DEFAULT_FRAMES)
    assert len(idx) <= DEFAULT_FRAMES and {0, 10000, 4808, 189} <= set(idx.tolist())
    assert len(frame_indices([10001], 7)) == 7
    assert list(frame_indices([1001, 500, 300, 200], 2)) == [0, 1000]  # the ends do not fit
    with pytest.raises(InvalidInput, match=r"--frames: got 1, expected an integer from 2 to 1000"):
        frame_indices([10], 1)


def test_the_error_curves_keep_every_spike() -> None:
    v = np.ones(100_000)
    v[12_345], v[54_321] = 1e3, 1e-9
    keep = envelope_indices(v, 100)
    assert len(keep) <= 202 and {0, 12_345, 54_321, 99_999} <= set(keep.tolist())


# --- the command ---------------------------------------------------------------------------------


def test_the_command_writes_one_page_for_a_track_file_path(files: dict[str, Path], capsys) -> None:
    out = files["dir"] / "sub" / "track.html"
    argv = ["view", str(files["tracks"]), "--case", "line", "--strategy", "hqp-scaled", "--strategy", "wln"]
    assert main([*argv, "--frames", "30", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.out.strip() == str(out)
    assert re.fullmatch(
        rf"wrote {re.escape(str(out))}: \d+\.\d\d MB, path 'line', 2 strategies \(hqp-scaled, wln\), 30 frames\n",
        captured.err,
    )
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask  # an ordinary file, not a private temporary
    page = out.read_text()
    figure = _figure_of(page)
    assert len(figure["frames"]) == 30 == len(figure["layout"]["sliders"][0]["steps"])
    assert {t["name"] for t in figure["data"]} >= {"hqp-scaled", "wln", "target path"}
    # An existing page is kept unless --force.
    assert main([*argv, "--out", str(out)]) == 2
    assert "--out: got" in capsys.readouterr().err and out.read_text() == page
    assert main([*argv, "--frames", "2", "--out", str(out), "--force"]) == 0
    assert len(_figure_of(out.read_text())["frames"]) == 2


def _figure_of(page: str) -> dict[str, Any]:
    """The figure of a page: the arguments of its ``Plotly.newPlot`` call."""
    call = page[page.index("Plotly.newPlot(") :]
    decoder = json.JSONDecoder()
    rest = call[call.index(",") + 1 :].lstrip()
    data, end = decoder.raw_decode(rest)
    rest = rest[end:].lstrip()[1:].lstrip()
    layout, end = decoder.raw_decode(rest)
    rest = rest[end:].lstrip()[1:].lstrip()
    _config, end = decoder.raw_decode(rest)
    frames_at = call.index("Plotly.addFrames(")
    rest = call[frames_at:]
    rest = rest[rest.index(",") + 1 :].lstrip()
    frames, _ = decoder.raw_decode(rest)
    return {"data": data, "layout": layout, "frames": frames}


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--case", "#9"], r"--case: got '#9', expected one of '#1', '#2', 'pose' \(cases of .*cases.yaml\)"),
        (
            ["--strategy", "nope"],
            r"--strategy: got 'nope', expected one of 'drm', 'crmrc', 'hqp', 'sns', 'wln'(, '[a-z]+')*"
            r" \(the file's strategy",
        ),
        (["--frames", "1"], r"--frames: got 1, expected an integer from 2 to 1000"),
        (["--frames", "5000"], r"--frames: got 5000, expected an integer from 2 to 1000"),
        (["--strategy", "drm", "--strategy", "drm"], r"--strategy: got 'drm', expected each strategy once"),
        (["--set", "dt=-1"], r"settings\.dt: got -1"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(files: dict[str, Path], capsys, args: list[str], message: str) -> None:
    out = files["dir"] / "bad.html"
    assert main(["view", str(files["cases"]), *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert re.search(rf"^ckik view: error: {message}", err), err
    assert not out.exists()


def test_a_file_that_is_neither_a_case_nor_a_track_file_says_what_it_should_be(files, capsys, case_view) -> None:
    other = files["dir"] / "sweep.yaml"
    other.write_text("name: x\nsampler: {type: uniform}\n")
    assert main(["view", str(other), "--out", str(files["dir"] / "x.html")]) == 2
    err = capsys.readouterr().err
    assert "got \"a mapping with neither 'cases:' nor 'paths:'\", expected a case file (with 'cases:'" in err
    with pytest.raises(InvalidInput, match=r"both 'cases:' and 'paths:'"):
        file_kind({"cases": [], "paths": []}, "f.yaml")
    with pytest.raises(UnknownName, match=r"--case: got 'nope', expected one of 'roll', 'line' \(paths of"):
        load_source(files["tracks"], "nope")
    with pytest.raises(InvalidInput, match=r"--out: got .*, expected a file path for the HTML page, not a folder"):
        write_view(case_view, files["dir"])


def test_a_missing_plotly_names_the_view_extra(files: dict[str, Path], capsys, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "plotly", None)  # import plotly now raises ImportError
    for name in [m for m in sys.modules if m == "experiments.view" or m.startswith("experiments.view.")]:
        monkeypatch.delitem(sys.modules, name)
    out = files["dir"] / "none.html"
    assert main(["view", str(files["cases"]), "--out", str(out)]) == 2
    assert capsys.readouterr().err.strip() == (
        "ckik view: error: interactive views (ckik view) need the package 'plotly', which is not installed: "
        "pip install 'ckik-qp[view]'"
    )
    with pytest.raises(MissingExtra, match=r"pip install 'ckik-qp\[view\]'"):
        import experiments.view  # noqa: F401
    assert not out.exists()


# --- in a real browser ---------------------------------------------------------------------------

#: Where Debian's packages put them; else whatever is on PATH.
BROWSERS = ("/usr/bin/chromium", "chromium", "chromium-browser", "google-chrome", "google-chrome-stable")
DRIVERS = ("/usr/bin/chromedriver", "chromedriver")
#: A page that has not drawn within this long fails.
PAGE_TIMEOUT_S = 240


def _find(candidates: tuple[str, ...]) -> str | None:
    for c in candidates:
        path = c if os.path.isabs(c) and os.access(c, os.X_OK) else shutil.which(c)
        if path:
            return path
    return None


@pytest.fixture(scope="module")
def browser():
    binary, driver_path = _find(BROWSERS), _find(DRIVERS)
    if binary is None or driver_path is None:
        pytest.skip(
            "no browser found: the test needs Chromium and chromedriver "
            f"(looked for {', '.join(BROWSERS)} and {', '.join(DRIVERS)}; "
            "Debian: apt-get install chromium chromium-driver, as .ci/run does)"
        )
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = binary
    for arg in (
        "--headless=new",
        "--no-sandbox",  # root in a container
        "--disable-dev-shm-usage",
        "--use-angle=swiftshader",  # WebGL in software: the 3-D scenes need it, and there is no GPU
        "--enable-unsafe-swiftshader",
        "--window-size=1400,2000",
        "--proxy-server=http://127.0.0.1:9",  # belt and braces: no request can leave the machine
        "--proxy-bypass-list=<-loopback>",
    ):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL", "performance": "ALL"})
    driver = webdriver.Chrome(service=Service(driver_path), options=options)
    driver.set_page_load_timeout(PAGE_TIMEOUT_S)
    driver.set_script_timeout(PAGE_TIMEOUT_S)
    try:
        yield driver
    finally:
        driver.quit()


def _wait(driver, script: str, what: str, timeout: float = PAGE_TIMEOUT_S) -> Any:
    end = time.monotonic() + timeout
    while True:
        value = driver.execute_script(script)
        if value:
            return value
        if time.monotonic() > end:
            pytest.fail(f"the page did not {what} within {timeout} s")
        time.sleep(0.25)


def test_the_page_renders_offline_in_a_headless_browser(browser, case_view: View, tmp_path: Path) -> None:
    from PIL import Image

    page = tmp_path / "view.html"
    write_view(case_view, page)
    browser.execute_cdp_cmd("Network.enable", {})
    browser.execute_cdp_cmd(
        "Network.emulateNetworkConditions",
        {"offline": True, "latency": 0, "downloadThroughput": -1, "uploadThroughput": -1},
    )
    browser.get(page.as_uri())
    _wait(browser, "return typeof Plotly === 'object' && !!document.querySelector('.js-plotly-plot')", "load plotly")
    _wait(
        browser,
        "var gd = document.getElementById('ckik-view');"
        "return !!(gd && gd._fullLayout && document.querySelectorAll('.gl-container canvas').length >= 2);",
        "draw its 3-D scenes",
    )
    state = browser.execute_script(
        "var gd = document.getElementById('ckik-view');"
        "return {frames: gd._transitionData._frames.length, traces: gd.data.length,"
        " scenes: document.querySelectorAll('.gl-container canvas').length,"
        " text: document.body.innerText};"
    )
    assert state["frames"] == len(case_view.indices)
    assert state["traces"] == len(case_view.figure["data"])
    assert "WebGL is not supported" not in state["text"]
    # The slider, through plotly's API: go to frame 30, then play from there.
    j = 30
    browser.execute_async_script(
        "var done = arguments[arguments.length - 1]; var gd = document.getElementById('ckik-view');"
        f"Plotly.animate(gd, ['{j}'], {{mode: 'immediate', frame: {{duration: 0, redraw: true}},"
        " transition: {duration: 0}}).then(function () { done(true); }, function (e) { done(String(e)); });"
    )
    moved = browser.execute_script(
        "var gd = document.getElementById('ckik-view'); return [gd.layout.shapes[0].x0, gd.layout.annotations[0].text];"
    )
    assert moved[0] == pytest.approx(case_view.times[j])
    assert moved[1] == case_view.figure["frames"][j]["layout"]["annotations"][0]["text"]
    png = browser.get_screenshot_as_png()
    box = browser.execute_script(
        "var gd = document.getElementById('ckik-view'); var r = gd.getBoundingClientRect();"
        "var s = gd._fullLayout._size, d = gd._fullLayout.scene.domain;"
        "return [r.left + s.l + d.x[0] * s.w, r.top + s.t + (1 - d.y[1]) * s.h,"
        " r.left + s.l + d.x[1] * s.w, r.top + s.t + (1 - d.y[0]) * s.h, window.devicePixelRatio];"
    )
    buttons = browser.find_elements("css selector", ".updatemenu-button")
    assert len(buttons) == 2
    buttons[0].click()  # play
    _wait(
        browser,
        f"return document.getElementById('ckik-view')._fullLayout.sliders[0].active > {j};",
        "advance its slider when playing",
    )
    buttons[1].click()  # pause
    # No console errors, and no request for anything but the page.
    errors = [e for e in browser.get_log("browser") if e["level"] == "SEVERE"]
    assert not errors, errors
    urls = set()
    for entry in browser.get_log("performance"):
        message = json.loads(entry["message"])["message"]
        if message["method"] == "Network.requestWillBeSent":
            urls.add(message["params"]["request"]["url"])
    assert urls and all(u.startswith(("file:", "data:", "blob:", "about:")) for u in urls), urls
    # A real picture: many colours, the strategies' among them, and a drawn first scene.
    image = Image.open(io.BytesIO(png)).convert("RGB")
    pixels = np.asarray(image).reshape(-1, 3)
    colours = np.unique(pixels, axis=0)
    assert len(colours) > 200, len(colours)
    for label in case_view.source.labels:
        rgb = np.array([int(strategy_style(label).color[i : i + 2], 16) for i in (1, 3, 5)])
        near = np.abs(pixels.astype(int) - rgb).max(axis=1) <= 24
        assert near.sum() > 100, (label, int(near.sum()))
    ratio = box[4]
    scene = np.asarray(image.crop(tuple(int(v * ratio) for v in box[:4])))
    drawn = (scene.reshape(-1, 3) < 200).any(axis=1).sum()
    assert drawn > 2000, drawn  # WebGL drew the first scene's axes and lines
    first = case_view.source.labels[0]
    rgb = np.array([int(strategy_style(first).color[i : i + 2], 16) for i in (1, 3, 5)])
    assert (np.abs(scene.reshape(-1, 3).astype(int) - rgb).max(axis=1) <= 24).sum() > 100  # and its backbone
