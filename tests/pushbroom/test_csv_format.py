"""Result CSVs built column by column (pushbroom.project.csv_format) are byte for byte those of the per-row way.

``csv_text_by_rows`` is the definition (``fmt % value`` per cell, ``",".join`` per row, an empty
cell for a float that is not finite); ``csv_text`` must equal it on random and adversarial
tables and on the result files of the frame and ADS demos and of satellite blocks.
"""

from __future__ import annotations

import shutil
from importlib import resources

import numpy as np
import pytest

import pushbroom.project.linescan_outputs as linescan_outputs
import pushbroom.project.outputs as outputs
from frame.bundle import BundleOptions
from pushbroom.block_adjustment import adjust_project_block
from pushbroom.linescan.block import LinescanBlock
from pushbroom.project import read_project
from pushbroom.project.csv_format import MAX_VECTOR_ROW_WIDTH, csv_text, csv_text_by_rows
from pushbroom.simulate.satellite_block import SatelliteBlockSpec, write_satellite_project


def _same(header, columns, formats):
    fast = csv_text(header, columns, formats)
    assert fast == csv_text_by_rows(header, columns, formats)
    return fast


def _floats(rng, n):
    values = rng.normal(0, 1, n) * 10.0 ** rng.integers(-10, 14, n)
    specials = np.array([np.nan, np.inf, -np.inf, -0.0, 0.0, 0.5, -2.5, 1e300, -1e308, 5e-324, 2.0 ** 52])
    values[rng.integers(0, n, 8)] = rng.choice(specials, 8)
    return values


@pytest.mark.parametrize("seed", range(8))
def test_random_tables(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 2000))
    ids = np.array([f"{rng.choice(['p', 't', 'Ü', 'x' * 30])}{i}" for i in rng.integers(0, 10 ** 6, n)])
    columns = [ids, np.array([f"img{i}" for i in rng.integers(0, 9, n)])]
    formats = ["s", "s"]
    for decimals in rng.choice([0, 3, 4, 6, 8, 10], 4):
        columns.append(_floats(rng, n))
        formats.append(f"%.{decimals}f")
    _same(["a", "b", "c", "d", "e", "f"], columns, formats)


@pytest.mark.parametrize("columns, formats", [
    ([np.array([1.5, np.nan, -0.0])], ["%.4f"]),
    ([[1.5, float("nan"), 3, -0.0]], ["%.4f"]),                         # a list, an int among floats
    ([np.array([1.5, np.nan], dtype=np.float32)], ["%.4f"]),           # float32 nan is no float: 'nan'
    ([np.array([1, 2, 3])], ["%.3f"]),                                  # ints formatted as floats
    ([np.array([1.23456789e-5, np.nan, 1e30])], ["%.6g"]),              # not a fixed format
    ([np.array(["a", "", "b"]), np.array([1.0, 2.0, 3.0])], ["s", "%.1f"]),  # empty text cells
    ([np.array(["a\x00b", "c"])], ["s"]),                                # NUL inside a cell
    ([["x\x00", "y"]], ["s"]),                                           # NUL at the end of a Python string
    ([np.array(["日本", "ä", "a"]), np.array([1e-3, -1e-3, 0.0])], ["s", "%.4f"]),
    ([np.array(["y" * (MAX_VECTOR_ROW_WIDTH + 1), "z"])], ["s"]),        # wider than the matrices go
    ([np.array([1e20, -3e16, 4.5e15, 1.0])], ["%.4f"]),                 # beyond the exact integer path
    ([np.zeros(0), np.zeros(0)], ["%.4f", "s"]),                        # no rows
])
def test_adversarial_columns(columns, formats):
    _same([f"c{i}" for i in range(len(columns))], columns, formats)


def _demo(tmp_path, name):
    folder = tmp_path / name
    with resources.as_file(resources.files("pushbroom") / "data" / name) as source:
        shutil.copytree(source, folder, ignore=shutil.ignore_patterns("out", "truth"))
    return folder


def _with_snooping(folder):
    toml = (folder / "project.toml").read_text().replace("snooping = false", "snooping = true")
    (folder / "project.toml").write_text(toml)
    return folder


@pytest.fixture(scope="module")
def projects(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("csv-format")
    frame, ads = _demo(tmp_path, "demo_frame"), _demo(tmp_path, "demo_ads")
    snooping = _with_snooping(shutil.copytree(frame, tmp_path / "frame_snooping"))
    write_satellite_project(tmp_path / "rpc")
    write_satellite_project(tmp_path / "rigorous", SatelliteBlockSpec(kind="satellite", correction="attitude"))
    return [frame, ads, snooping, tmp_path / "rpc", tmp_path / "rigorous"]


def test_result_files_are_byte_identical_to_the_per_row_writer(projects, monkeypatch):
    for folder in projects:
        block = read_project(folder)
        result = adjust_project_block(block, BundleOptions.from_settings(block.settings))
        files = (linescan_outputs.linescan_result_files if isinstance(block, LinescanBlock) else outputs.result_files)
        with monkeypatch.context() as patch:
            patch.setattr(outputs, "csv_text", csv_text_by_rows)
            patch.setattr(linescan_outputs, "csv_text", csv_text_by_rows)
            by_rows = files(result)
        fast = files(result)
        assert fast.keys() == by_rows.keys()
        for name in fast:
            assert fast[name].encode() == by_rows[name].encode(), (folder.name, name)
        assert len(fast["residuals.csv"].splitlines()) > 100
