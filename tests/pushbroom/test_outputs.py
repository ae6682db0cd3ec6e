"""The result files of ``pushbroom adjust`` never crash on a number and say what a non-number is.

Issue 11, item 2: a check point with z = 1e308 made ground_differences_text fail on the None that
report.json holds for the overflowed RMSE, after the adjustment had run.
"""

import json

import numpy as np
import pytest

from frame.bundle import adjust_block
from pushbroom.project import read_project
from pushbroom.project.outputs import result_files, text_number
from pushbroom.simulate import FrameBlockSpec, simulate_frame_block


def _strict_json(text):
    """json.loads that refuses NaN and Infinity (not JSON)."""
    def refuse(token):
        raise AssertionError(f"{token} in report.json")

    return json.loads(text, parse_constant=refuse)


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    folder = tmp_path_factory.mktemp("outputs") / "block"
    simulate_frame_block(FrameBlockSpec(strips=2, images_per_strip=4, points_per_image=30, control_points=4,
                                        check_points=2, seed=5), folder)
    return adjust_block(read_project(folder))


def test_text_number_says_what_a_non_number_is():
    assert [text_number(v, ".2f") for v in (1.234, np.inf, -np.inf, np.nan, None)] == \
        ["1.23", "inf", "-inf", "nan", "n/a"]
    assert text_number(3) == "3"


def test_every_report_formatter_takes_inf_nan_and_overflow(result):
    result.check = {"rmse": {"x": np.inf, "y": np.nan, "z": 0.1}, "max_abs": {"x": 1e308, "y": -np.inf, "z": 0.2}}
    result.sigma0 = np.nan
    result.image_residuals = {"rmse_px": np.inf, "max_px": np.nan}
    result.blunders = [{"point": "p1", "image": "i1", "w": np.inf}]
    files = result_files(result)
    report = _strict_json(files["report.json"])
    assert report["check"] == {"rmse": {"x": None, "y": None, "z": 0.1}, "max_abs": {"x": 1e308, "y": None, "z": 0.2}}
    assert report["sigma0"] is None and report["blunders"][0]["w"] is None
    text = files["report.txt"]
    check_row = next(line for line in text.splitlines() if line.strip().startswith("check"))
    assert check_row.split() == ["check", "n/a", "n/a", "0.1000", "1.00e+308", "n/a", "0.2000"]
    assert "n/a: not a finite number" in text and "sigma0 = n/a" in text
    assert "image residuals: RMSE n/a px, max n/a px" in text and "w = n/a" in text
