"""Figures of the reports draw the user's ids and names as they are (no mathtext).

A ``$`` in an image id or a block name would start matplotlib's mathtext, whose parser refuses
most such strings when the figure is drawn: ``pushbroom adjust`` crashed with a traceback on an
image called ``x$_^$1``.
"""

import csv
import io

import numpy as np
import pytest

pytest.importorskip("matplotlib", reason="the plots extra draws the figures")

from pushbroom.cli import main  # noqa: E402
from pushbroom.figure_canvas import new_figure, png_bytes  # noqa: E402
from pushbroom.simulate import FrameBlockSpec, simulate_frame_block  # noqa: E402

HOSTILE = "x$_^$"


def test_a_title_that_is_not_mathtext_is_drawn_literally():
    from PIL import Image

    figure = new_figure(3, 2)
    axes = figure.subplots()
    axes.set_title(f"image {HOSTILE}1")
    axes.plot([0, 1], [0, 1], label="$\\unknown{")
    axes.legend()
    png = png_bytes(figure)
    image = np.asarray(Image.open(io.BytesIO(png)))
    assert image.shape[:2] == (200, 300)


def test_valid_mathtext_is_kept_so_log_axes_keep_their_tick_labels():
    figure = new_figure(3, 2)
    axes = figure.subplots()
    axes.set_yscale("log")
    axes.plot([1, 2], [0.1, 10.0])
    axes.set_title(f"block {HOSTILE}")
    png_bytes(figure)
    assert not axes.title.get_parse_math()  # the user's text, drawn as it is
    ticks = [t for t in axes.get_yticklabels() if "$" in t.get_text()]
    assert ticks and all(t.get_parse_math() for t in ticks)  # 10^-1, 10^0, 10^1 as mathtext


def test_adjust_writes_every_figure_for_ids_with_dollars(tmp_path, capsys):
    folder = tmp_path / "block"
    simulate_frame_block(FrameBlockSpec(strips=2, images_per_strip=4, points_per_image=30, control_points=5,
                                        check_points=3, seed=5), folder)
    for name in ("images.csv", "image_points.csv"):
        path = folder / name
        path.write_text(path.read_text().replace("s01_0", f"{HOSTILE}0"))
    assert main(["adjust", str(folder), "--quiet"]) == 0
    page = (folder / "out" / "report.html").read_text()
    assert "x$_^$01" in page and page.count("data:image/png;base64,") >= 4
    rows = list(csv.DictReader(io.StringIO((folder / "out" / "images.csv").read_text())))
    assert any(row["image"].startswith(HOSTILE) for row in rows)
    assert "Traceback" not in capsys.readouterr().err
