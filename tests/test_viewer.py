"""The interactive 3-D view in a real browser: headless Chromium driven by Selenium.

Needs Debian's chromium and chromium-driver (``.ci/run`` installs them). Without them the tests
skip, unless NDSO_REQUIRE_BROWSER=1 (set by ``.ci/run``), where they fail.
"""

import base64
import io
import os
import re
import shutil

import numpy as np
import pytest

from ndso.cli import main

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
REQUIRED = os.environ.get("NDSO_REQUIRE_BROWSER") == "1"


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    if not (CHROMIUM and CHROMEDRIVER):
        if REQUIRED:
            pytest.fail("chromium and chromedriver are required (NDSO_REQUIRE_BROWSER=1) but not installed")
        pytest.skip("headless Chromium not installed (apt-get install chromium chromium-driver)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update", "--disable-sync",
                 "--window-size=1000,800", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
                 f"--user-data-dir={tmp_path_factory.mktemp('chromium-profile')}"):  # fmt: skip
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    driver.set_page_load_timeout(60)
    yield driver
    driver.quit()


@pytest.fixture(scope="module")
def view_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    assert main(["run", "4.2", "--out", str(out), "--quiet"]) == 0
    assert main(["view", str(out / "4.2"), "--out", str(out / "view.html")]) == 0
    return out / "view.html"


def _canvas_png(driver):
    from PIL import Image
    from selenium.webdriver.common.by import By

    canvas = driver.find_element(By.CSS_SELECTOR, ".gl-container canvas")
    return np.asarray(Image.open(io.BytesIO(canvas.screenshot_as_png)).convert("RGB"), dtype=np.int16)


def _errors(driver):
    return [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]


def _check_viewer(driver, url):
    """Load ``url``: the 3-D canvas is drawn (not blank), the slider moves the arms, no console error."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support import expected_conditions as ec
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get(url)
    WebDriverWait(driver, 60).until(ec.presence_of_element_located((By.CSS_SELECTOR, ".gl-container canvas")))
    ready = "const g = document.querySelector('.js-plotly-plot'); return Boolean(g && g._fullLayout);"
    WebDriverWait(driver, 60).until(lambda d: d.execute_script(ready))
    driver.execute_script("document.querySelector('.js-plotly-plot').scrollIntoView({block: 'center'});")
    driver.execute_script("return new Promise(r => setTimeout(r, 500));")
    before = _canvas_png(driver)
    colours = len(np.unique(before.reshape(-1, 3), axis=0))
    assert colours > 20, f"the 3-D canvas looks blank ({colours} colours)"
    # click the middle of the slider's rail (Selenium's offsets are from the element's centre): the
    # arms move to t ≈ T/2, where the closed path is farthest from its start
    rail = driver.find_element(By.CSS_SELECTOR, ".slider-rail-rect")
    ActionChains(driver).move_to_element_with_offset(rail, 0, 0).click().perform()
    WebDriverWait(driver, 30).until(lambda d: d.execute_script(
        "return document.querySelector('.js-plotly-plot')._fullLayout.sliders[0].active") > 0)  # fmt: skip
    driver.execute_script("return new Promise(r => setTimeout(r, 500));")
    after = _canvas_png(driver)
    changed = np.mean(np.any(np.abs(after - before) > 30, axis=2))
    assert changed > 5e-4, f"moving the slider changed {changed:.4%} of the canvas"  # measured: ≈0.2 %
    assert "t = " in driver.find_element(By.CSS_SELECTOR, ".slider-container").text
    assert not _errors(driver), _errors(driver)


def test_viewer_draws_the_arms_and_the_slider_moves_them(browser, view_file):
    _check_viewer(browser, view_file.as_uri())


def test_report_html_embeds_the_viewer_that_draws_and_moves(browser, view_file):
    report = view_file.parent / "report.html"
    _check_viewer(browser, report.as_uri())
    from selenium.webdriver.common.by import By

    images = browser.execute_script("return Array.from(document.images).map(i => i.naturalWidth);")
    assert images and all(w > 0 for w in images), images  # every inlined figure decodes
    assert browser.find_elements(By.XPATH, "//section[@id='4.2']//div[contains(@class, 'js-plotly-plot')]")


def test_view_needs_a_run_folder(tmp_path, capsys):
    assert main(["view", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "result.npz" in err[0]


@pytest.mark.parametrize("name", ["view.html", "report.html"])
def test_viewer_embeds_its_library_once(view_file, name):
    page = view_file.parent / name
    text = page.read_text(encoding="utf-8")
    assert text.count("plotly.js v") == 1  # the library is embedded, and once (its banner appears once in it)
    assert text.count("Plotly.newPlot(") == 1  # one viewer: the run's one experiment
    assert not re.search(r"<script[^>]*\bsrc=", text)  # no script loaded from anywhere
    assert page.stat().st_size < 8_000_000


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    from ndso.report.viewer import load_run

    out = tmp_path_factory.mktemp("short")
    main(["run", "4.1-set4", "--set", "duration=0.3", "--out", str(out), "--quiet", "--no-figures"])
    return load_run(out / "4.1-set4")


def test_viewer_spec_is_what_plotlys_figure_classes_write(short_run):
    """The plain figure of the viewer passes Plotly's validation unchanged: a graph_objects Figure made
    from it writes the same JSON (typed arrays, titles as {"text": ...}, the default template)."""
    import json

    import plotly.graph_objects as go
    import plotly.io as pio
    from plotly.io.json import to_json_plotly

    from ndso.report.viewer import MAX_FRAMES, viewer_spec

    res, system, _ = short_run
    spec = viewer_spec(res, system, "a title")
    assert json.loads(to_json_plotly(go.Figure(spec).to_plotly_json())) == json.loads(to_json_plotly(spec))
    assert spec["layout"]["template"] == json.loads(to_json_plotly(pio.templates["plotly"]))
    assert len(spec["frames"]) == min(MAX_FRAMES, len(res.t))
    # the first frame's arm L: base at its pedestal's top, the end-effector where the run's r starts
    arm = spec["frames"][0]["data"][0]
    pts = np.column_stack([np.frombuffer(base64.b64decode(arm[a]["bdata"]), "<f8") for a in "xyz"])
    assert np.allclose(pts[-1], res.r[0, :3], atol=1e-12)
    assert np.allclose(pts[0], system.arms[0].transform_base_to_world[:3, 3], atol=1e-12)


def test_viewer_div_is_plotlys_fragment_without_autoplay(short_run):
    from ndso.report.viewer import viewer_div

    res, system, _ = short_run
    div = viewer_div(res, system, "a title", "view-x")
    assert div.count("Plotly.newPlot(") == 1 and '<div id="view-x"' in div
    assert "Plotly.addFrames('view-x'" in div and "Plotly.animate(" not in div
    assert '"height":620' in div and "plotly.js v" not in div  # the page embeds the library once


def _plane_normal(rd):
    """The unit normal of the best-fit plane of every arm's desired points (each centred on its mean)."""
    pts = np.vstack([rd[:, j : j + 3] - rd[:, j : j + 3].mean(axis=0) for j in range(0, rd.shape[1], 3)])
    return np.linalg.svd(pts)[2][2]


def test_viewer_camera_sees_the_pentagrams_face_on(short_run):
    """Plotly's default eye (1.25, 1.25, 1.25) lies in the pentagrams' plane (x and (0, 1, 1)): both
    stars were seen edge-on. The viewer's eye is near the plane's normal, above, as far as the default."""
    from ndso.report.viewer import DEFAULT_EYE, viewer_spec

    res, system, _ = short_run
    camera = viewer_spec(res, system)["layout"]["scene"]["camera"]
    eye = np.array([camera["eye"][a] for a in "xyz"])
    normal = _plane_normal(res.rd)
    assert abs(float(np.dot(np.asarray(DEFAULT_EYE), normal))) < 1e-6  # the bug: the default is in the plane
    assert abs(float(eye @ normal)) / np.linalg.norm(eye) >= 0.8
    assert abs(float(eye @ normal)) / np.linalg.norm(eye) <= 0.95  # tilted, so depth still reads
    assert eye[2] > 0 and np.isclose(np.linalg.norm(eye), np.linalg.norm(DEFAULT_EYE))
    assert camera["up"] == {"x": 0.0, "y": 0.0, "z": 1.0}


@pytest.mark.parametrize("normal", [(0.0, 0.0, 1.0), (0.0, 1.0, 0.0), (1.0, -1.0, 0.0), (0.3, -0.5, 0.8)])
def test_viewer_camera_faces_any_plane_of_any_number_of_arms(normal):
    from ndso.report.viewer import viewer_camera

    n = np.asarray(normal) / np.linalg.norm(normal)
    u = np.cross(n, [0.6, 0.8, 0.0] if abs(n[2]) > 0.9 else [0.0, 0.0, 1.0])
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    s = np.linspace(0.0, 2 * np.pi, 200)
    circle = np.outer(0.1 * np.cos(s), u) + np.outer(0.1 * np.sin(s), v)
    rd = np.hstack([circle + [0.5 * k, 0.2, 1.0] for k in range(3)])  # three arms, one plane each side by side
    eye = np.array([viewer_camera(rd)["eye"][a] for a in "xyz"])
    cos = float(eye @ n) / np.linalg.norm(eye)
    assert 0.8 <= abs(cos) <= 0.95
    assert eye[2] > 0 and np.linalg.norm(eye[:2]) > 0.3  # above, and never straight down along up = z


@pytest.mark.parametrize("rd", [
    np.column_stack([np.linspace(0.0, 0.4, 50), np.full(50, 0.2), np.linspace(1.0, 0.8, 50)] * 2),  # a line
    np.tile([0.3, 0.1, 0.9], (20, 1)),  # a point
    np.full((5, 3), np.nan),  # no finite point
    np.zeros((0, 6)),  # no instant
])  # fmt: skip
def test_viewer_camera_without_a_plane_is_plotlys_default(rd):
    from ndso.report.viewer import DEFAULT_EYE, viewer_camera

    eye = viewer_camera(rd)["eye"]
    assert np.all(np.isfinite(list(eye.values())))
    assert tuple(eye[a] for a in "xyz") == DEFAULT_EYE


def test_viewer_last_frame_is_the_runs_last_instant_and_the_slider_reads_it(short_run):
    """The last frame holds the run's final state (does the arm return?), and the slider's steps are
    labelled readably: few decimals, every step told apart, "t = … s of T s" as the current value."""
    from ndso.report.viewer import MAX_FRAMES, viewer_spec

    res, system, _ = short_run
    spec = viewer_spec(res, system)
    frames, slider = spec["frames"], spec["layout"]["sliders"][0]
    assert float(frames[-1]["name"]) == res.t[-1] and float(frames[0]["name"]) == res.t[0]
    assert len(res.t) > MAX_FRAMES and len(frames) == MAX_FRAMES  # subsampled, the end still kept
    pts = np.column_stack([np.frombuffer(base64.b64decode(frames[-1]["data"][1][a]["bdata"]), "<f8") for a in "xyz"])
    assert np.allclose(pts[-1], res.r[-1, 3:6], atol=1e-12)  # arm R's end-effector where the run ends
    labels = [step["label"] for step in slider["steps"]]
    assert labels[-1] == f"{res.t[-1]:.3f}" and len(set(labels)) == len(labels)  # 0.3 s over 119 gaps: 3 decimals
    assert [step["args"][0] for step in slider["steps"]] == [[f["name"]] for f in frames]
    assert slider["currentvalue"]["suffix"] == f" s of {res.t[-1]:.3f} s"
    assert slider["font"]["color"] == "rgba(0,0,0,0)"  # tick labels hidden: Plotly draws every k-th, crowded


def test_a_view_file_not_named_html_is_refused(view_file, capsys):
    bad = view_file.parent / "v.txt"
    assert main(["view", str(view_file.parent / "4.2"), "--out", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "its name must end in .html" in err and len(err.splitlines()) == 1 and not bad.exists()
