"""The input schema (pushbroom/project/schema.py, validation.py): every number bounded, every bound
documented, and the building blocks' messages (key path, what was expected, what was found)."""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from frame.errors import ProjectFormatError
from pushbroom.project import schema
from pushbroom.project.csv_table import read_csv
from pushbroom.project.toml_file import load_toml, toml_text
from pushbroom.project.validation import (
    REQUIRED,
    Array,
    CountCells,
    CsvSchema,
    Integer,
    Key,
    KeyPath,
    Number,
    NumberCells,
    ParameterTable,
    Range,
    SigmaCells,
    Table,
)

DOCS = Path(__file__).resolve().parents[2] / "docs" / "project-format.md"
AT = KeyPath(Path("p.toml"))


def _specs(spec, path=""):
    """(key path, spec) of every value spec reachable from ``spec``."""
    if isinstance(spec, Table):
        for key in spec.keys:
            if key.spec is not None:
                yield from _specs(key.spec, f"{path}.{key.name}" if path else key.name)
    elif isinstance(spec, Array):
        yield from _specs(spec.item, f"{path}[]")
    elif isinstance(spec, ParameterTable):
        yield from _specs(spec.item, f"{path}.*")
    else:
        yield path, spec


def _declared():
    tables = {n: v for n, v in vars(schema).items() if isinstance(v, Table)}
    tables.update({f"EMPIRICAL_MODELS[{k}]": v for k, v in schema.EMPIRICAL_MODELS.items()})
    for name, table in tables.items():
        for path, spec in _specs(table):
            yield f"{name}:{path}", spec
    for name, csv in ((n, v) for n, v in vars(schema).items() if isinstance(v, CsvSchema)):
        for column in csv.columns:
            yield f"{name}:{column.name}", column.cells


def test_every_number_and_integer_of_the_schema_is_bounded():
    seen = 0
    for where, spec in _declared():
        bounds = None
        if isinstance(spec, Integer):
            bounds = (spec.minimum, spec.maximum)
            assert spec.maximum <= 10 ** 9, where
        elif isinstance(spec, (Number, NumberCells, SigmaCells)):
            bounds = (0.0 if spec.range.positive else spec.range.minimum, spec.range.maximum)
        elif isinstance(spec, CountCells):
            bounds = (spec.minimum, spec.maximum)
        if bounds is not None:
            seen += 1
            assert all(math.isfinite(b) for b in bounds) and bounds[0] <= bounds[1], (where, bounds)
            assert max(abs(b) for b in bounds) <= 1e15, (where, bounds)
    assert seen > 100


def test_every_integer_key_of_project_toml_has_its_bound_in_the_documentation():
    text = DOCS.read_text()
    section = text[text.index("## Ranges"):]
    section = section[:section.index("\n## ", 4)]
    tables = (schema.PROJECT, schema.CAMERA, schema.LINESCAN_SENSOR, schema.LINE, schema.RPC_SENSOR,
              schema.SATELLITE_SENSOR)
    integers = {path.split(".")[-1]: spec for table in tables for path, spec in _specs(table)
                if isinstance(spec, Integer)}
    integers["self_calibration_degree"] = Integer(1, schema.SELF_CALIBRATION_DEGREE_MAXIMUM)
    assert {"max_iterations", "width", "height", "detectors", "degree", "attitude_degree", "interpolation_order",
            "snooping_max_removed"} <= set(integers)
    for name, spec in integers.items():
        rows = [line for line in section.splitlines() if f"`{name}`" in line]
        assert rows, f"{name} is not in the Ranges section"
        assert any(f"{spec.maximum:,}" in row or str(spec.maximum) in row for row in rows), (name, rows)


@pytest.mark.parametrize("spec, value, words", [
    (Number(Range(maximum=1e5, unit="mm", positive=True)), 0.0, ["expected a positive number <= 1e5", "found 0.0"]),
    (Number(Range(-1e8, 1e8, "m")), 1e308, ["a finite number with |value| <= 1e8", "found 1e+308"]),
    (Number(Range(-1e8, 1e8, "m")), 10 ** 400, ["the integer 100000000000... (401 digits)"]),
    (Number(Range(-1e8, 1e8, "m")), True, ["the boolean true"]),
    (Number(Range(-1e8, 1e8, "m")), float("nan"), ["found nan"]),
    (Number(schema.sigma_range("px", fixed=False)), 1e-31, ["a positive number from 1e-30 to 1e6", "found 1e-31"]),
    (Number(schema.sigma_range("mm"), noun="sigma"), -1, ["a sigma >= 0 (0 = fixed, or from 1e-30 to 1e6 mm)"]),
    (Integer(-1, 20), 10 ** 29, ["an integer >= -1 and <= 20", "found 100000000000000000000000000000"]),
    (Integer(-1, 20), 100000000, ["found 100000000"]),
    (Integer(1, 10), 2.0, ["the number 2.0"]),
    (Array(Number(Range(-1e5, 1e5, "mm")), 2), [1.0], ["an array of two numbers (mm)", "the array [1.0]"]),
])
def test_values_out_of_range_or_of_the_wrong_type_are_refused(spec, value, words):
    with pytest.raises(ProjectFormatError) as info:
        spec.read(value, AT.key("t").index(0))
    assert info.value.column == "t[0]"
    for word in words:
        assert word in str(info.value), str(info.value)


def test_numbers_inside_the_range_come_back_as_floats():
    assert Number(schema.sigma_range("m")).read(0, AT) == 0.0  # a fixed sigma
    assert Number(Range(-90.0, 90.0)).read(-90, AT) == -90.0
    assert Integer(0, 5).read(5, AT) == 5


TABLE = Table((Key("focal_length", Number(schema.LENGTH_MM), REQUIRED), Key("width", schema.IMAGE_SIZE, 1000),
               Key("robust_a", Number(schema.FACTOR))))


def test_tables_refuse_unknown_and_missing_keys_and_fill_defaults():
    assert TABLE.read({"focal_length": 100}, AT.key("camera")) == {"focal_length": 100.0, "width": 1000,
                                                                    "robust_a": None}
    with pytest.raises(ProjectFormatError, match=r"unknown key 'robusta' in \[camera\] \(did you mean 'robust_a'\?\)"
                                                 r"; expected one of: focal_length, width, robust_a") as info:
        TABLE.read({"focal_length": 100, "robusta": 1}, AT.key("camera"))
    assert info.value.column == "camera.robusta"
    # a misspelt required key is named as missing, with what was found instead
    with pytest.raises(ProjectFormatError, match=r"missing required key 'focal_length' in \[camera\] \(found "
                                                 r"'focal_lenght': misspelt\?\)") as info:
        TABLE.read({"focal_lenght": 100}, AT.key("camera"))
    assert info.value.column == "camera.focal_length"
    with pytest.raises(ProjectFormatError, match=r"expected a table \[camera\], found the integer 3"):
        TABLE.read(3, AT.key("camera"))


@pytest.mark.parametrize("cell", ["１２", "١٢", "1２", "1.5e٣"])
def test_csv_numbers_are_ascii_decimals(tmp_path, cell):
    path = tmp_path / "t.csv"
    path.write_text(f"id,v\n# comment\na,1.5\nb,{cell}\n", encoding="utf-8")
    table = read_csv(path, required=("id", "v"))
    with pytest.raises(ProjectFormatError) as info:
        NumberCells(Range(-1e8, 1e8)).read(table, "v")
    assert (info.value.line, info.value.column) == (4, "v")
    assert "ASCII" in str(info.value) or "expected a number" in str(info.value)


def test_ids_need_not_be_ascii(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("id,v\nPunkt-Ä,1.5\n点,2e3\n", encoding="utf-8")
    table = read_csv(path, required=("id", "v"))
    assert not table.ascii_only and list(table.text("id")) == ["Punkt-Ä", "点"]
    np.testing.assert_array_equal(NumberCells(Range(-1e8, 1e8)).read(table, "v"), [1.5, 2000.0])


def test_csv_cells_out_of_range_name_the_first_bad_line(tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("id,v,s,n\na,1,,3\nb,-1e308,0,4\nc,2,1e7,2.5\n", encoding="utf-8")
    table = read_csv(path, required=("id", "v", "s", "n"))
    with pytest.raises(ProjectFormatError, match=r"line 3, column 'v': expected a finite number with \|value\| <= "
                                                 r"1e8 \(m\), found '-1e308'"):
        NumberCells(schema.COORDINATE_M).read(table, "v")
    with pytest.raises(ProjectFormatError, match=r"line 4, column 's': expected a sigma >= 0 \(empty = free, 0 = "
                                                 r"fixed, > 0 = weighted: from 1e-30 to 1e6 m\), found '1e7'"):
        SigmaCells(schema.sigma_range("m")).read(table, "s")
    with pytest.raises(ProjectFormatError, match=r"line 4, column 'n': expected an integer from 1 to 10, found '2.5'"):
        CountCells(1, 10).read(table, "n")


def test_toml_text_reads_back_to_the_same_values():
    document = {"name": 'a "quoted" name \\ with a backslash\nand a new line, ümlaut', "n": np.int64(3),
                "x": np.float64(0.1), "sigma": float("nan"), "flag": np.bool_(True), "skip": None,
                "values": np.array([1.5, -2.0]), "table": {"k-1": 1e-300, "key with space": 2.0},
                "rows": [{"id": "a", "v": 1.0}, {"id": "b", "v": 2.0}]}
    text = toml_text(document, "first line\nsecond line")
    assert text.startswith("# first line\n# second line\n")
    back = tomllib.loads(text)
    assert back["name"] == document["name"] and back["n"] == 3 and back["x"] == 0.1 and back["flag"] is True
    assert math.isnan(back["sigma"]) and "skip" not in back and back["values"] == [1.5, -2.0]
    assert back["table"] == {"k-1": 1e-300, "key with space": 2.0} and back["rows"][1] == {"id": "b", "v": 2.0}


def test_load_toml_names_the_file_and_the_line(tmp_path):
    path = tmp_path / "m.toml"
    path.write_text('a = 1\nb = "x\nc = 3\n')
    with pytest.raises(ProjectFormatError) as info:
        load_toml(path)
    assert info.value.line == 2 and "expected valid TOML" in str(info.value)
    path.write_text("focal_length = １２０\n")  # TOML numbers are ASCII: full-width digits are a syntax error
    with pytest.raises(ProjectFormatError, match="syntax error"):
        load_toml(path)
    with pytest.raises(ProjectFormatError, match="found none"):
        load_toml(tmp_path / "missing.toml", missing="found none")


def test_ranges_section_states_the_ranges_of_the_schema():
    text = DOCS.read_text()
    section = text[text.index("## Ranges"):]
    for value in ("1e8", "-180", "360", "-90", "3600", "1e10", "1e9", "1e5", "1e-30", "1e6"):
        assert re.search(rf"(?<![\d.e]){re.escape(value)}(?![\d])", section), value
