"""report.html (issue 12, item 4): self-contained, written for every block kind, and opened in a real browser.

The page is parsed here (every <img> a data: URI holding a valid PNG, no script, no external
reference), written without figures when matplotlib is missing (saying so), and opened in headless
Chromium for a frame, a line-scanner (ADS) and a satellite block: the screenshot must not be blank
(pixel variance) and the DOM Chromium dumps must hold the page's headings and every figure.

Without a browser on the machine the browser test is skipped with the reason; under CI=true it
fails instead when .ci/run installs one (the CI machine is then known to have it).
"""

import base64
import binascii
import io
import json
import os
import shutil
import subprocess
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from frame.bundle import adjust_block
from pushbroom.block_adjustment import adjust_project_block
from pushbroom.project import read_project
from pushbroom.project.linescan_outputs import linescan_result_files
from pushbroom.project.outputs import result_files
from pushbroom.simulate import FrameBlockSpec, simulate_frame_block
from pushbroom.simulate.ads_block import demo_ads_spec, simulate_ads_block, write_ads_project
from pushbroom.simulate.satellite_block import write_satellite_project

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
REPOSITORY = Path(__file__).resolve().parents[2]


class _Page(HTMLParser):
    """Tags, attributes and headings of a page."""

    def __init__(self):
        super().__init__()
        self.tags, self.images, self.references, self.headings = [], [], [], []
        self._heading = None

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        self.tags.append(tag)
        if tag == "img":
            self.images.append(attrs.get("src", ""))
        for key in ("src", "href", "action", "data"):
            if key in attrs and not str(attrs[key]).startswith("data:"):
                self.references.append(attrs[key])
        if tag in ("h1", "h2"):
            self._heading = []

    def handle_data(self, data):
        if self._heading is not None:
            self._heading.append(data)

    def handle_endtag(self, tag):
        if tag in ("h1", "h2") and self._heading is not None:
            self.headings.append("".join(self._heading).strip())
            self._heading = None


def _parse(text) -> _Page:
    page = _Page()
    page.feed(text)
    page.close()
    return page


def _png_of(src: str) -> bytes:
    assert src.startswith("data:image/png;base64,"), src[:40]
    try:
        data = base64.b64decode(src.split(",", 1)[1], validate=True)
    except binascii.Error as exc:  # pragma: no cover - the assertion message
        raise AssertionError(f"not base64: {exc}") from None
    return data


def _check_png(data: bytes):
    from PIL import Image

    assert data.startswith(PNG_SIGNATURE)
    image = Image.open(io.BytesIO(data))
    image.verify()
    image = Image.open(io.BytesIO(data))
    assert image.size[0] > 200 and image.size[1] > 100
    return image


@pytest.fixture(scope="module")
def pages(tmp_path_factory):
    """report.html, report.json and the folder of a frame, an ADS and a satellite block."""
    pytest.importorskip("matplotlib", reason="the plots extra draws the figures of report.html")
    root = tmp_path_factory.mktemp("report_html")
    out = {}
    simulate_frame_block(FrameBlockSpec(strips=3, images_per_strip=5, points_per_image=40, control_points=6,
                                        check_points=5, seed=2), root / "frame")
    files = result_files(adjust_block(read_project(root / "frame")))
    out["frame"] = files
    ads = write_ads_project(simulate_ads_block(demo_ads_spec()), root / "ads")
    out["ads"] = linescan_result_files(adjust_project_block(read_project(ads)))
    write_satellite_project(root / "satellite")
    out["satellite"] = result_files(adjust_project_block(read_project(root / "satellite")))
    for kind, files in out.items():
        (root / f"{kind}.html").write_text(files["report.html"], encoding="utf-8")
    return root, out


@pytest.mark.parametrize("kind", ["frame", "ads", "satellite"])
def test_report_html_is_self_contained_with_valid_figures(pages, kind):
    _, out = pages
    text = out[kind]["report.html"]
    page = _parse(text)
    assert "script" not in page.tags and "link" not in page.tags and "iframe" not in page.tags
    assert page.references == []
    assert "http://" not in text and "https://" not in text
    # the figures: residuals (mosaic and panels), precision, control/check, variance components; ADS: trajectory
    expected = 6 if kind == "ads" else 5
    assert len(page.images) == expected
    for src in page.images:
        _check_png(_png_of(src))
    report = json.loads(out[kind]["report.json"])
    for heading in ("Observation groups", "Control points", "Check points", "Largest w-tests per group",
                    "Data snooping", "Image residuals", "Precision of the points", "Variance components"):
        assert heading in page.headings
    assert ("Trajectory corrections" in page.headings) == (kind == "ads")
    # the tables are those of report.json
    for group in report["groups"]:
        assert f"<td class=\"t\">{group['label']}</td><td>{group['count']}</td>" in text
    for row in report["control_points"]:
        assert f"<td class=\"t\">{row['point']}</td><td>{row['difference_m']['x']:.4f}</td>" in text
    assert "Not run ([adjustment] snooping = false)." in text


def test_report_html_without_matplotlib_says_so_and_the_adjustment_goes_on(tmp_path, monkeypatch, capsys):
    simulate_frame_block(FrameBlockSpec(strips=2, images_per_strip=4, points_per_image=30, control_points=4,
                                        check_points=2, seed=5), tmp_path / "block")
    import pushbroom.project.report_figures as figures
    from pushbroom.cli import main

    monkeypatch.setattr(figures, "figures_available", lambda: False)
    assert main(["adjust", str(tmp_path / "block"), "--quiet"]) == 0
    text = (tmp_path / "block" / "out" / "report.html").read_text(encoding="utf-8")
    page = _parse(text)
    assert page.images == []
    assert "No figures: matplotlib is not installed" in text
    assert "Observation groups" in page.headings  # the tables are there all the same
    assert capsys.readouterr().err.count("matplotlib is not installed") == 1


def _browser():
    """(path of a Chromium, None) or (None, the reason there is none)."""
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        path = shutil.which(name)
        if path:
            return path, None
    return None, "no headless browser (chromium, chromium-browser, google-chrome) on the PATH"


def _ci_installs_a_browser() -> bool:
    run = REPOSITORY / ".ci" / "run"
    return run.exists() and "chromium" in run.read_text()


def _chromium(browser, *args, cwd):
    command = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
               "--disable-background-networking", "--disable-component-update", "--disable-sync",
               "--hide-scrollbars", f"--user-data-dir={cwd / 'profile'}", *args]
    return subprocess.run(command, cwd=cwd, capture_output=True, timeout=120, text=True)


@pytest.mark.parametrize("kind", ["frame", "ads", "satellite"])
def test_report_html_opens_in_a_headless_browser(pages, kind, tmp_path):
    browser, reason = _browser()
    if browser is None:
        if os.environ.get("CI") == "true" and _ci_installs_a_browser():
            pytest.fail(f"{reason}, although .ci/run installs one")
        pytest.skip(f"{reason}; .ci/run installs none" if os.environ.get("CI") == "true" else reason)
    from PIL import Image

    root, out = pages
    page = root / f"{kind}.html"
    shot = tmp_path / f"{kind}.png"
    run = _chromium(browser, f"--screenshot={shot}", "--window-size=1200,4000", page.as_uri(), cwd=tmp_path)
    assert shot.exists(), run.stderr[-2000:]
    image = np.asarray(Image.open(shot).convert("L"), dtype=float)
    assert image.shape == (4000, 1200)
    # not blank: text, tables and figures give the page contrast
    assert image.std() > 20 and (image < 100).mean() > 0.01
    dom = _chromium(browser, "--dump-dom", page.as_uri(), cwd=tmp_path)
    assert dom.returncode == 0, dom.stderr[-2000:]
    rendered = _parse(dom.stdout)
    source = _parse(out[kind]["report.html"])
    assert rendered.headings == source.headings
    assert len(rendered.images) == len(source.images) and all(src.startswith("data:image/png;base64,")
                                                             for src in rendered.images)
    assert rendered.references == []
