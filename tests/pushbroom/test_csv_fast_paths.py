"""The fast paths of the project CSV reader give what the general path gives, cell for cell and message for message.

``read_csv`` splits a plain file by byte positions (pushbroom.project.csv_split) and reads numbers
with the bulk decimal parser; the general path (csv module line by line, numpy conversion, the
strict scalar checks) is forced here by switching the fast ones off, and both must agree on
random and adversarial tables: the same columns, line numbers, values, and the same refusals.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest

import pushbroom.project.csv_table as csv_table
from frame.errors import ProjectFormatError
from pushbroom.project import read_csv, read_project
from pushbroom.project.csv_split import split_plain_csv
from pushbroom.simulate import FrameBlockSpec, simulate_frame_block

COLUMNS = ("point", "image", "col", "row", "sigma")


@pytest.fixture
def general_path(monkeypatch):
    """Switch the fast paths off: every file through the csv module, every number the scalar way."""
    def enable():
        monkeypatch.setattr(csv_table, "split_plain_csv", lambda data: None)
        monkeypatch.setattr(csv_table, "parse_decimals",
                            lambda texts: (np.zeros(len(texts)), np.zeros(len(texts), dtype=bool)))
    return enable


def _random_table(rng) -> bytes:
    """A plain table with what the format allows: comments (with commas), blank and indented
    lines, blanks around cells, empty cells, long ids, CRLF or CR line ends, no final line break."""
    lines = []
    for _ in range(rng.integers(0, 3)):
        lines.append(rng.choice(["# a comment, with commas", "", "   ", "\t# indented comment", "#"]))
    lines.append(",".join(rng.choice(["", " ", "\t"]) + c + rng.choice(["", " "]) for c in COLUMNS))
    for i in range(rng.integers(1, 300)):
        if rng.random() < 0.05:
            lines.append(rng.choice(["# comment, , ,", "", " \t ", "  # x"]))
            continue
        point = rng.choice(["p", "t", "g_", "P.", "x" * 70]) + str(rng.integers(0, 50))
        image = "img" + str(rng.integers(0, 5))
        cells = [point, image, "%.3f" % rng.uniform(-1, 5000), str(rng.integers(0, 4000)),
                 rng.choice(["", "0.5", "1e-1", "  0.25", "2."])]
        pad = [rng.choice(["", "", "", " ", "  ", "\t", " " * 12]) for _ in range(10)]
        lines.append(",".join(pad[2 * k] + c + pad[2 * k + 1] for k, c in enumerate(cells)))
    end = rng.choice(["\n", "\r\n", "\r"])
    text = end.join(lines) + (end if rng.random() < 0.8 else "")
    return text.encode("ascii")


def _tables_equal(a, b):
    assert a.header == b.header and a.header_line == b.header_line
    np.testing.assert_array_equal(a.line_numbers, b.line_numbers)
    assert set(a.columns) == set(b.columns)
    for name in a.columns:
        assert a.columns[name].dtype.kind == b.columns[name].dtype.kind == "U"
        assert a.columns[name].tolist() == b.columns[name].tolist(), name


def _read(path):
    return read_csv(path, required=COLUMNS[:4], optional=COLUMNS[4:])


def _outcome(action):
    """The result of ``action()`` or the message and place of its ProjectFormatError."""
    try:
        return action()
    except ProjectFormatError as exc:
        return ("refused", str(exc), exc.line, exc.column)


def test_plain_split_equals_the_csv_module_on_random_tables(tmp_path, general_path):
    rng = np.random.default_rng(7)
    paths = []
    for k in range(60):
        data = _random_table(rng)
        assert split_plain_csv(data) is not None  # the fast path is the one tested
        path = tmp_path / f"t{k}.csv"
        path.write_bytes(data)
        paths.append(path)
    fast = [_read(p) for p in paths]
    general_path()
    for table, path in zip(fast, paths):
        _tables_equal(table, _read(path))


@pytest.mark.parametrize("data", [
    b'point,image,col,row\n"p1",img,1,2\n',          # a quote
    b"\xef\xbb\xbfpoint,image,col,row\np1,img,1,2\n",  # a BOM
    "point,image,col,row\np\u00e41,img,1,2\n".encode(),  # non-ASCII
    b"point,image,col,row\np1,img,1,2\x0c\n",        # a form feed
    b"point,image,col,row\np1\x00,img,1,2\n",        # NUL
    b"point,image,col,row\np1,img,1\n",               # a field missing
    b"# only comments\n\n",
    b"",
    b"point,image,col,row\np1,img," + b"1" * 200_000 + b",2\n",  # beyond the csv module's field limit
])
def test_files_that_are_not_plain_take_the_general_path(data):
    assert split_plain_csv(data) is None


#: Cells of a number column that are not plain decimals (the fuzz test's and more).
ADVERSARIAL = ["nan", "inf", "-Infinity", "abc", "0x10", "1_000", "\uff11\uff12", "\u0661\u0662", "1e400",
               "-1e400", "1e-400", "99999999999999999999", "12345678901234567890.5", "1e308", "-1e308",
               "1e-320", "+", "--1", "1,5", "", "  ", "1.2.3", "1e", ".", "1e23", "5e-30", "4.9e-324"]


@pytest.mark.parametrize("allow_empty", [False, True])
def test_numbers_fast_and_scalar_agree_on_adversarial_cells(tmp_path, general_path, allow_empty):
    rng = np.random.default_rng(11 if allow_empty else 12)
    paths = []
    for k in range(80):
        n = int(rng.integers(1, 400))
        col = ["%.4f" % v for v in rng.uniform(-1e4, 1e4, n)]
        for _ in range(rng.integers(0, 3)):
            col[rng.integers(0, n)] = str(rng.choice(ADVERSARIAL))
        rows = [[f"p{i}", "img", c, "1"] for i, c in enumerate(col)]
        path = tmp_path / f"n{k}.csv"
        with open(path, "w", newline="", encoding="utf-8") as f:
            csv.writer(f).writerows([list(COLUMNS[:4])] + rows)
        paths.append(path)

    def outcomes():
        out = []
        for path in paths:
            table = _read(path)
            out.append(_outcome(lambda: table.numbers("col", allow_empty=allow_empty)))
        return out

    fast = outcomes()
    general_path()
    for path, a, b in zip(paths, fast, outcomes()):
        if isinstance(a, tuple):
            assert a == b, path.read_text()[:200]
        else:
            assert isinstance(b, np.ndarray) and a.tobytes() == b.tobytes(), path


def _first_repeat(keys: list):
    """(row, first row) of the first repeated key in file order: the reference of check_unique."""
    seen = {}
    for row, key in enumerate(keys):
        if key in seen:
            return row, seen[key]
        seen[key] = row
    return None


@pytest.mark.parametrize("seed", range(6))
def test_check_unique_names_the_first_repetition_and_its_first_line(tmp_path, seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 3000))
    alphabet = ["a", "b", "ä", "日", "1", "_"] if seed % 2 else ["a", "b", "1", "_", "."]
    points = ["".join(rng.choice(alphabet, rng.integers(1, 12 if seed < 3 else 3))) for _ in range(n)]
    images = [f"i{rng.integers(0, 3 if seed < 3 else 40)}" for _ in range(n)]
    path = tmp_path / "u.csv"
    path.write_text("# ids\n" + "point,image,col,row\n" + "".join(f"{p},{i},1,2\n" for p, i in zip(points, images)),
                    encoding="utf-8")
    table = _read(path)
    for names, keys in ((("point",), points), (("point", "image"), list(zip(points, images)))):
        expected = _first_repeat(keys)
        outcome = _outcome(lambda: table.check_unique(*names, what="id"))
        if expected is None:
            assert outcome is None
        else:
            row, first = expected
            assert outcome[2] == row + 3 and f"(first on line {first + 3})" in outcome[1], (names, outcome)


def test_check_unique_tells_ids_of_different_widths_and_code_points_apart(tmp_path):
    # numpy pads shorter strings with NUL: "a" and "a\x00"-like padding must not meet, nor
    # code points that share a low byte (U+0101 and U+0001 ... U+4E01 and 'A' + 256 k)
    path = tmp_path / "w.csv"
    path.write_text("point,image,col,row\na,i,1,2\naa,i,1,2\nā,i,1,2\nȁ,i,1,2\nA,ā,1,2\nA,Ł,1,2\n", encoding="utf-8")
    table = _read(path)
    table.check_unique("point", "image", what="pair")
    with pytest.raises(ProjectFormatError, match="found point='A' again"):
        table.check_unique("point", what="point")


def test_a_simulated_block_reads_the_same_both_ways(tmp_path, general_path):
    folder = tmp_path / "block"
    simulate_frame_block(FrameBlockSpec(strips=3, images_per_strip=5, points_per_image=80, control_points=6,
                                        check_points=4), folder)
    fast = read_project(folder)
    general_path()
    general = read_project(folder)
    np.testing.assert_array_equal(fast.observations.col_row, general.observations.col_row)
    assert fast.observations.point_ids.tolist() == general.observations.point_ids.tolist()
    np.testing.assert_array_equal(fast.images.position, general.images.position)
    np.testing.assert_array_equal(fast.ground_points.xyz, general.ground_points.xyz)
    np.testing.assert_array_equal(fast.ground_points.sigma, general.ground_points.sigma)
