"""The HTML report opened in headless Chromium, offline: no console error, no network
request, a 3D canvas that shows the plan and changes as it plays, every plot drawn; and
the PNG figures. Screenshots go to out/ for a person to look at."""

from __future__ import annotations

import io
import os
import re

import numpy as np
import pytest
from browser import Browser, find_chromium, save
from report_synthetic import synthetic_report
from ros_harness import ROOT

from locoman_planner.report.data import ReportOptions, report_data
from locoman_planner.report.figures import write_figures
from locoman_planner.report.html import render_html, write_html
from locoman_planner.report.timeline import Timeline, load_plan_file

OUT = ROOT / "out"
READY_TIMEOUT = 90  # s: plotly lays out nine plots on a loaded 2-core machine


def _chromium() -> str:
    path = find_chromium()
    if path is None:
        if os.environ.get("CI") == "true":
            pytest.fail("chromium is missing: scripts/setup.sh should have installed it")
        pytest.skip("chromium is not installed (scripts/setup.sh installs Debian's chromium)")
    return path


@pytest.fixture(scope="module")
def d3_data(tmp_path_factory, scene, d3_result):
    """The paper's D3 (one walking step, then module_4 carried) with its locomotion graph
    and the offline validator's verdict and profiles, the plan written as the CLI writes it
    and read back with load_plan_file."""
    import yaml

    from locoman_planner.ros.conversions import graph_msg, plan_msg
    from locoman_planner.ros.fields import to_data
    from locoman_planner.ros.report_command import validate_offline

    path = tmp_path_factory.mktemp("plan") / "D3_plan.yaml"
    path.write_text(yaml.safe_dump(to_data(plan_msg(scene, d3_result.plan))))
    plan = load_plan_file(path)
    assert plan.ok, plan.message
    timeline = Timeline.build(scene, plan.value)
    assert timeline.ok, timeline.message
    validation = validate_offline(scene, plan.value)
    assert validation.ok, validation.message
    graph = to_data(graph_msg(d3_result.graph))
    return report_data(timeline.value, ReportOptions(), graph, validation.value, task=3)


def _png_pixels(png: bytes) -> np.ndarray:
    from PIL import Image
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)


def _open(browser: Browser, path):
    page = browser.open(path.as_uri())
    page.wait_for("window.locomanReport && window.locomanReport.ready === true", READY_TIMEOUT)
    return page


def _plots_drawn(page) -> dict:
    """For each plot id the page lists: its number of drawn SVG line traces."""
    return page.evaluate("""Object.fromEntries(locomanReport.plots.map(id => {
        const div = document.getElementById(id);
        const paths = div ? div.querySelectorAll('.main-svg .scatterlayer .trace path.js-line')
                          : [];
        return [id, [...paths].filter(p => (p.getAttribute('d') || '').length > 10).length];
    }))""")


def _canvas_pixels(page) -> np.ndarray:
    import base64
    url = page.evaluate("document.getElementById('scene3d').toDataURL('image/png')")
    return _png_pixels(base64.b64decode(url.split(",", 1)[1]))


def _seek_canvas(page, t: float) -> np.ndarray:
    page.evaluate(f"locomanReport.seek({t})")
    assert page.evaluate("locomanReport.time") == pytest.approx(t, abs=1e-9)
    return _canvas_pixels(page)


def _drawn_fraction(pixels: np.ndarray) -> float:
    """The fraction of pixels that differ from the canvas's background colour."""
    background = pixels[0, pixels.shape[1] // 2]
    return float(np.mean(np.abs(pixels - background).sum(axis=2) > 30))


def test_the_html_is_one_offline_file(d3_data):
    """Nothing loaded from elsewhere: no src/href to a URL, a CSP that forbids fetching, the
    data embedded once as JSON, and D3's data well under 2 MB."""
    html = render_html(d3_data)
    markup = re.sub(r"<script[^>]*>.*?</script>", "", html, flags=re.S)  # plotly.js names URLs
    assert re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", markup) is None
    assert "<link" not in markup and "@import" not in markup
    csp = re.search(r'http-equiv="Content-Security-Policy" content="([^"]+)"', html).group(1)
    assert "default-src 'none'" in csp and "connect-src 'none'" in csp
    data = re.search(r'<script type="application/json" id="report-data">(.*?)</script>', html, re.S)
    assert data is not None
    assert html.count("<script") == 3  # the data, plotly.js, the page's own
    # The plan's own data (replay, plots, graph, summary) is well under 2 MB. The validator's
    # profiles come at their own rate (D3: some 4,000 points, 1 MB more), not thinned by
    # report_data's max_plot_points.
    planned = re.search(r'id="report-data">(.*?)</script>',
                        render_html(dict(d3_data, simulated=None)), re.S).group(1)
    assert len(planned) < 1_600_000, len(planned)


def test_values_json_cannot_carry_become_null():
    """NaN and infinity (a ratio over a zero limit) reach the page as null, which plotly
    draws as a gap, and the embedded data is valid JSON that no '</script>' in a name ends."""
    import json

    data = synthetic_report(frames=5)
    data["series"]["si_load"]["ratios"]["shear"][1] = float("nan")
    data["series"]["si_load"]["force"]["fx"][2] = float("inf")
    data["summary"]["task"] = "</script><b>task"
    html = render_html(data)
    embedded = re.search(r'<script type="application/json" id="report-data">(.*?)</script>',
                         html, re.S)
    parsed = json.loads(embedded.group(1))
    assert parsed["series"]["si_load"]["ratios"]["shear"][1] is None
    assert parsed["series"]["si_load"]["force"]["fx"][2] is None
    assert parsed["summary"]["task"] == "</script><b>task"


def test_write_html_is_atomic(tmp_path):
    target = tmp_path / "r.html"
    target.write_text("old")
    write_html(synthetic_report(frames=5), target)
    assert target.read_text().startswith("<!DOCTYPE html>")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.html"]


@pytest.mark.slow
def test_d3_report_renders_offline_in_chromium(d3_data, tmp_path):
    executable = _chromium()
    path = tmp_path / "D3_report.html"
    write_html(d3_data, path)
    with Browser(executable) as browser:
        page = _open(browser, path)
        report = page.evaluate("({duration: locomanReport.duration,"
                               " frames: locomanReport.frameCount, plots: locomanReport.plots})")
        assert report["duration"] == pytest.approx(d3_data["duration"], rel=1e-4)
        assert report["frames"] == len(d3_data["replay"]["times"])
        chains = [c["name"] for c in d3_data["series"]["joints"]["chains"]]
        expected = {f"plot-{q}-{c}" for c in chains for q in ("torque", "velocity", "acceleration")}
        expected |= {"plot-si-ratios", "plot-si-force", "plot-si-moment", "plot-graph"}
        assert set(report["plots"]) == expected
        drawn = _plots_drawn(page)
        joints = len(d3_data["series"]["joints"]["chains"][0]["joints"])
        for plot_id in expected - {"plot-graph"}:
            # fx, fy, fz or one a joint, planned and simulated
            lines = 2 * (3 if plot_id.startswith("plot-si") else joints)
            assert drawn[plot_id] >= lines, (plot_id, drawn)
        # The graph: the chosen path and a marker for each contact state.
        assert drawn["plot-graph"] >= 1, drawn
        markers = page.evaluate("document.querySelectorAll('#plot-graph .scatterlayer .point')"
                                ".length")
        graph = d3_data["graph"]
        supports = {s["id"] for s in d3_data["replay"]["supports"]}
        unreached = ({e["to_support"] for e in graph["edges"] if e["to"] is None}
                     & supports) - {n["support"] for n in graph["nodes"]}
        # A marker a node, an invisible one at each edge's middle (its hover text), one at
        # each support an untried edge points at.
        assert markers == len(graph["nodes"]) + len(graph["edges"]) + len(unreached)
        assert page.evaluate("document.querySelector('#summary .verdict').textContent") == (
            "VALID" if d3_data["validation"]["valid"] else "INVALID")

        start = _seek_canvas(page, 0.0)
        save(OUT / "report_t0.png", page.screenshot(clip=page.element_clip("#scene3d")))
        mid_time = d3_data["duration"] / 2
        middle = _seek_canvas(page, mid_time)
        save(OUT / "report_mid.png", page.screenshot(clip=page.element_clip("#scene3d")))
        page.evaluate("locomanReport.seek(0)")
        save(OUT / "report_page.png", page.screenshot(full_page=True))

        # The scene fills a real part of the canvas, and the robot moved between the two.
        assert _drawn_fraction(start) > 0.05 and _drawn_fraction(middle) > 0.05
        changed = float(np.mean(np.abs(start - middle).sum(axis=2) > 30))
        assert changed > 0.003, changed

        # The plots' cursor follows the replay; a click in a plot seeks the replay there.
        page.evaluate(f"locomanReport.seek({mid_time})")
        area = page.viewport_box("#plot-si-force .nsewdrag")  # the plot's area, axis 0..duration
        cursor = page.evaluate("(() => { const r = document.querySelector("
                               "'#plot-si-force + .cursor').getBoundingClientRect();"
                               " return [r.left + r.width / 2, r.top, r.height]; })()")
        assert (cursor[0] - area["x"]) / area["width"] == pytest.approx(0.5, abs=0.01)
        assert cursor[1] == pytest.approx(area["y"], abs=2)
        assert cursor[2] == pytest.approx(area["height"], abs=2)
        page.click(area["x"] + 0.25 * area["width"], area["y"] + 0.5 * area["height"])
        clicked = page.wait_for("locomanReport.time < " + str(0.4 * d3_data["duration"])
                                + " && locomanReport.time", 10)
        assert clicked == pytest.approx(0.25 * d3_data["duration"], abs=0.03 * d3_data["duration"])

        # Dragging orbits the view; reset view draws exactly the first picture again.
        page.evaluate("locomanReport.seek(0)")
        canvas = page.viewport_box("#scene3d")
        centre = (canvas["x"] + canvas["width"] / 2, canvas["y"] + canvas["height"] / 2)
        page.drag(centre, (centre[0] + 120, centre[1] + 40))
        orbited = _canvas_pixels(page)
        assert float(np.mean(np.abs(orbited - start).sum(axis=2) > 30)) > 0.02
        page.evaluate("document.getElementById('reset-view').click()")
        assert np.array_equal(_canvas_pixels(page), start)
        assert browser.errors == [], browser.errors
        assert browser.requests == [], browser.requests


@pytest.mark.slow
def test_synthetic_report_with_graph_and_validation(tmp_path):
    """A graph, a verdict with a violation and simulated curves: all drawn; clicking the
    violation seeks the replay to its time; the slider follows."""
    executable = _chromium()
    data = synthetic_report()
    data["series"]["si_load"]["ratios"]["shear"][3] = float("nan")  # drawn as a gap
    data["summary"]["task"] = "<b>bold</b></script>"  # shown as text, never as markup
    path = tmp_path / "synthetic.html"
    write_html(data, path)
    with Browser(executable) as browser:
        page = _open(browser, path)
        drawn = _plots_drawn(page)
        assert "plot-graph" in drawn and drawn["plot-graph"] >= 1, drawn
        # Planned and simulated: twice the lines of the planned alone.
        assert drawn["plot-torque-wm"] == 2 * len(data["series"]["joints"]["chains"][0]["joints"])
        points = page.evaluate("document.querySelectorAll('#plot-graph .scatterlayer .point')"
                               ".length")
        # A marker a node, and an invisible one at each edge's middle for its hover text.
        assert points == len(data["graph"]["nodes"]) + len(data["graph"]["edges"])
        violation = data["validation"]["violations"][0]
        page.evaluate("[...document.querySelectorAll('#summary tr.seek')]"
                      f".find(r => r.textContent.includes({violation['code']!r})).click()")
        assert page.evaluate("locomanReport.time") == pytest.approx(violation["time"])
        assert int(page.evaluate("document.getElementById('slider').value")) == round(
            1000 * violation["time"] / data["duration"])
        ticks = page.evaluate("document.querySelectorAll('#ticks .tick').length")
        assert ticks == len(data["events"])
        page.evaluate("document.querySelector('#ticks .tick').click()")
        assert page.evaluate("locomanReport.time") == pytest.approx(data["events"][0]["time"])
        # The arrow keys step the replay frame by frame.
        times = data["replay"]["times"]
        key = "document.dispatchEvent(new KeyboardEvent('keydown', {key: '%s'}))"
        page.evaluate(f"locomanReport.seek({times[3]}); " + key % "ArrowRight")
        assert page.evaluate("locomanReport.time") == pytest.approx(times[4])
        page.evaluate(key % "ArrowLeft")
        page.evaluate(key % "ArrowLeft")
        assert page.evaluate("locomanReport.time") == pytest.approx(times[2])
        # Play runs the clock (1x: the 5.6 s left leave time to pause before the end); pause
        # stops it.
        page.evaluate("document.getElementById('play').click()")
        page.wait_for(f"locomanReport.time > {times[2] + 0.2}", 30)
        page.evaluate("document.getElementById('play').click()")
        paused = page.evaluate("locomanReport.time")
        assert paused < data["duration"]
        page.wait_for("new Promise(r => setTimeout(() => r(true), 300))", 10)
        assert page.evaluate("locomanReport.time") == paused
        summary = page.evaluate("document.getElementById('summary').textContent")
        assert "<b>bold</b></script>" in summary
        assert page.evaluate("document.querySelectorAll('#summary b').length") == 0
        assert browser.errors == [], browser.errors
        assert browser.requests == [], browser.requests


@pytest.mark.slow
def test_a_network_load_would_be_seen_and_refused(tmp_path):
    """The checks above can fail: a page that fetches is refused by the report's CSP (a
    console error), and without the CSP the request is recorded."""
    import time

    executable = _chromium()
    fetching = render_html(synthetic_report(frames=5)).replace(
        "</body>", "<script>fetch('http://192.0.2.1/x').catch(() => {});</script></body>")
    without_csp = re.sub(r'<meta http-equiv="Content-Security-Policy"[^>]*>', "", fetching)
    assert without_csp != fetching
    seen = {}
    for name, html in (("csp", fetching), ("open", without_csp)):
        path = tmp_path / f"{name}.html"
        path.write_text(html)
        with Browser(executable) as browser:
            _open(browser, path)
            deadline = time.monotonic() + 15
            while not (browser.errors or browser.requests) and time.monotonic() < deadline:
                time.sleep(0.2)
            seen[name] = (list(browser.errors), list(browser.requests))
    errors, requests = seen["csp"]
    assert requests == [] and any("Content Security Policy" in e for e in errors), seen
    assert seen["open"][1] == ["http://192.0.2.1/x"], seen


def test_png_figures_are_written(d3_data, tmp_path):
    from PIL import Image

    paths = write_figures(d3_data, tmp_path)
    names = sorted(p.name for p in paths)
    assert names == ["graph.png", "joints_acceleration.png", "joints_torque.png",
                     "joints_velocity.png", "si_load.png"]
    for p in paths:
        image = Image.open(p)
        assert image.format == "PNG" and image.width >= 800 and image.height >= 400
        pixels = np.asarray(image.convert("L"))
        assert p.stat().st_size > 20_000 and pixels.std() > 10, p  # not a blank canvas
    without_graph = write_figures(synthetic_report(with_graph=False), tmp_path / "no_graph")
    assert "graph.png" not in [p.name for p in without_graph] and len(without_graph) == 4
