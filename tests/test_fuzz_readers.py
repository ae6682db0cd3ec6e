"""A bounded fuzz test of the file readers (issue 11): every mutated input is read or refused.

A small seeded mutator (no extra dependency, the same cases on every run) damages one file of a
valid input at a time: truncation, deleted, duplicated or swapped lines, a number replaced by an
extreme or malformed one (1e308, -1e308, 1e-320, nan, inf, 0, abc, 0x10, full-width digits,
twenty nines), a field emptied, garbage and invalid UTF-8 inserted, flipped bytes.  Readers:

- the project reader (``read_project``) on a frame block, a pushbroom (ADS) block and a block of
  RPC images, where a TOML file is also damaged as a document (a value replaced by one of another
  type or range, a key deleted or an unknown one added) and any refusal must be a
  ``ProjectFormatError``;
- the RPC readers (``read_rpc``) on the model in every text and XML format and a GDAL VRT;
- the WorldView, DIMAP and CSM ISD readers (``read_satellite_metadata`` and the sensor model it
  builds, as ``pushbroom georef`` does) on the real metadata of ``../shared/data`` (optional
  outside CI, see tests/helpers/shared_data.py);
- the BAL reader (``read_bal``), plain and bzip2-compressed;
- the exchange formats of ``pushbroom convert``: COLMAP models (text and binary, read, checked and
  mapped onto a frame block), an omega-phi-kappa text file, the three PAT-B files.

Every outcome must be a result or an :class:`frame.errors.InputError` (``ProjectFormatError``
included) whose message names a file of the input; any other exception is a defect and is
reported with the seed, the file and the mutation that reproduce it.  The run is bounded by its
case count and by a time budget (a minute at most on a slow CI machine).
"""

from __future__ import annotations

import bz2
import shutil
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import tomli_w

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from frame.bal import read_bal, simulate_bal, write_bal
from frame.errors import InputError, ProjectFormatError
from helpers.satellite_project import write_satellite_project
from helpers.shared_data import optional_shared_data
from helpers.synthetic_rpc import digitalglobe_xml, dimap_xml, gdal_text, gdal_vrt, ikonos_text, json_text, plane_rpc
from pushbroom.exchange import convert, write_conversion
from pushbroom.exchange.colmap_binary import read_binary_model
from pushbroom.exchange.colmap_model import check_model
from pushbroom.exchange.colmap_project import ColmapReading, block_from_model
from pushbroom.exchange.colmap_text import read_text_model
from pushbroom.exchange.conversions import PATB_FILES
from pushbroom.exchange.opk_text import OpkLayout, read_opk
from pushbroom.exchange.patb import read_control_points, read_image_coordinates, read_orientations
from pushbroom.project import read_project
from pushbroom.project.linescan_writer import write_linescan_project
from pushbroom.rpc import read_rpc
from pushbroom.rpc.writers import rpb_text
from pushbroom.satellite import read_satellite_metadata
from pushbroom.simulate import FrameBlockSpec, simulate_frame_block
from pushbroom.simulate.ads_block import AdsBlockSpec, simulate_ads_block

#: Seconds the whole fuzz run may take; the remaining cases are skipped (and counted) beyond it.
TIME_BUDGET_S = 45.0

#: Replacements of a number: extreme, degenerate and malformed values.
NUMBERS = ["1e308", "-1e308", "1e-320", "nan", "inf", "-inf", "0", "-0", "abc", "0x10", "\uff11\uff12",
           "99999999999999999999", "1e400", "", "1,5", "+", "--1"]
#: Replacements of a TOML value: other types, extreme numbers and integers, other choices.
VALUES = [{}, [], "x", "", True, 1e308, -1e308, float("nan"), float("inf"), 10 ** 29, 100000000, -1, 0, 1e-320, 1.5,
          "\uff11\uff12", [1, 2, 3], [1.0, "a"], [{"a": 1}], {"id": "x"}, "local", "EPSG:4979", "linescan", "rpc"]
GARBAGE = [b"\x00\xff\xfe", b"\xc3\x28", b"<", b"]]>", b'"', b"{", b"=", b",,,", b"\n\n", b"#", b"\t", b" " * 3]


@dataclass
class Target:
    """A valid input: a folder (project) or one file, the files to damage and the reader."""

    name: str
    path: Path
    files: list
    read: object
    cases: int
    valid: bool = True  # False: the undamaged input is refused already (an RPC-only DIMAP file)
    refusal: type = InputError  # what a refusal must be


def _mutate(data: bytes, rng) -> tuple[bytes, str]:
    """One random damage of ``data`` and its description."""
    lines = data.split(b"\n")
    kind = int(rng.integers(9))
    if kind == 0:
        at = int(rng.integers(len(data) + 1))
        return data[:at], f"truncated at byte {at}"
    if kind == 1 and len(lines) > 1:
        at = int(rng.integers(len(lines)))
        return b"\n".join(lines[:at] + lines[at + 1:]), f"line {at + 1} deleted"
    if kind == 2:
        at = int(rng.integers(len(lines)))
        return b"\n".join(lines[:at + 1] + lines[at:]), f"line {at + 1} duplicated"
    if kind == 3 and len(lines) > 2:
        a, b = sorted(int(v) for v in rng.choice(len(lines), 2, replace=False))
        lines[a], lines[b] = lines[b], lines[a]
        return b"\n".join(lines), f"lines {a + 1} and {b + 1} swapped"
    if kind in (4, 5, 6):  # the most telling damage: a number replaced (several kinds draw it)
        import re

        numbers = list(re.finditer(rb"[-+]?\d+(\.\d*)?([eE][-+]?\d+)?", data))
        if numbers:
            match = numbers[int(rng.integers(len(numbers)))]
            value = NUMBERS[int(rng.integers(len(NUMBERS)))]
            return (data[:match.start()] + value.encode() + data[match.end():],
                    f"number {match.group().decode()!r} at byte {match.start()} -> {value!r}")
    if kind == 7:
        at = int(rng.integers(len(data) + 1))
        junk = GARBAGE[int(rng.integers(len(GARBAGE)))]
        return data[:at] + junk + data[at:], f"{junk!r} inserted at byte {at}"
    if len(data):
        at = int(rng.integers(len(data)))
        flipped = bytes([data[at] ^ (1 << int(rng.integers(8)))])
        return data[:at] + flipped + data[at + 1:], f"bit flipped at byte {at}"
    return data, "unchanged (empty file)"


def _mutate_toml(data: bytes, rng) -> tuple[bytes, str]:
    """A TOML file damaged as a document: a value replaced, a key deleted or an unknown key added."""
    document = tomllib.loads(data.decode())
    paths = list(_key_paths(document))
    path = paths[int(rng.integers(len(paths)))]
    parent = document
    for key in path[:-1]:
        parent = parent[key]
    value = VALUES[int(rng.integers(len(VALUES)))]
    kind = rng.random()
    if kind < 0.15 and isinstance(parent, dict):
        del parent[path[-1]]
        description = f"key {path} deleted"
    elif kind < 0.25 and isinstance(parent, dict):
        parent["colour"] = value
        description = f"unknown key colour = {value!r} beside {path}"
    else:
        parent[path[-1]] = value
        description = f"value of {path} -> {value!r}"
    return tomli_w.dumps(document).encode(), description


def _key_paths(document, path=()):
    """The key path of every value of a parsed TOML document, tables and arrays included."""
    for key, value in (document.items() if isinstance(document, dict) else enumerate(document)):
        yield path + (key,)
        if isinstance(value, (dict, list)):
            yield from _key_paths(value, path + (key,))


def _targets(tmp_path) -> list:
    targets = []
    frame = tmp_path / "frame"
    simulate_frame_block(FrameBlockSpec(strips=2, images_per_strip=3, points_per_image=20, control_points=4,
                                        check_points=2, seed=11), frame)
    targets.append(Target("frame project", frame, ["project.toml", "images.csv", "image_points.csv",
                                                   "ground_points.csv"], read_project, 160,
                          refusal=ProjectFormatError))
    ads = tmp_path / "ads"
    write_linescan_project(simulate_ads_block(AdsBlockSpec(strips=1, length_m=300.0, tie_spacing_m=150.0,
                                                           check_points=2, seed=5)).block, ads)
    targets.append(Target("pushbroom project", ads, ["project.toml", "strips.csv", "trajectory.csv",
                                                     "image_points.csv", "ground_points.csv"], read_project, 120,
                          refusal=ProjectFormatError))
    rpc = plane_rpc()
    for name, text in (("gdal_rpc.txt", gdal_text(rpc)), ("ikonos_rpc.txt", ikonos_text(rpc)),
                       ("model.rpb", rpb_text(rpc)), ("model.json", json_text(rpc)), ("dimap_rpc.xml", dimap_xml(rpc)),
                       ("digitalglobe.xml", digitalglobe_xml(rpc)), ("raster.vrt", gdal_vrt(rpc))):
        path = tmp_path / "rpc" / name
        path.parent.mkdir(exist_ok=True)
        path.write_text(text)
        targets.append(Target(f"RPC {name}", path, [name], read_rpc, 90))
    real = optional_shared_data("rpc")
    if real is not None:
        for name in ("rpc_IKONOS.txt", "rpc_PLEIADES.xml", "rpc_WV2.xml", "input_pair_img_01_RPC.json"):
            path = tmp_path / "real_rpc" / name
            path.parent.mkdir(exist_ok=True)
            shutil.copy(real / name, path)
            targets.append(Target(f"RPC {name}", path, [name], read_rpc, 40))
        for name in ("rpc_PLEIADES.xml",):  # DIMAP with an RPC only: the rigorous reader's refusals
            path = tmp_path / "dimap" / name
            path.parent.mkdir(exist_ok=True)
            shutil.copy(real / name, path)
            targets.append(Target(f"DIMAP {name}", path, [name], _satellite_model, 40, valid=False))
    for folder, name, cases in (("worldview", "WV01_2012_full_metadata.xml", 60),
                                ("usgscsm", "orbitalLineScan.json", 60)):
        real = optional_shared_data(folder, name)
        if real is not None:
            path = tmp_path / folder / name
            path.parent.mkdir()
            shutil.copy(real, path)
            targets.append(Target(f"satellite metadata {name}", path, [name], _satellite_model, cases))
    _, bal = simulate_bal(n_cameras=3, n_points=12, seed=2)
    for name in ("problem.txt", "problem.txt.bz2"):
        path = tmp_path / "bal" / name
        path.parent.mkdir(exist_ok=True)
        write_bal(path, bal)
        targets.append(Target(f"BAL {name}", path, [name], read_bal, 120))
    satellite = write_satellite_project(tmp_path / "satellite")  # last: the seeds of the others stay
    targets.append(Target("satellite project", satellite, ["project.toml", "satellite_images.csv", "image_points.csv",
                                                           "ground_points.csv", "models/a.json", "models/b.RPB"],
                          read_project, 120, refusal=ProjectFormatError))
    # the exchange formats (after the others: their seeds stay), from the frame project above
    for kind, files in (("colmap-text", ["cameras.txt", "images.txt", "points3D.txt", "project_ids.csv"]),
                        ("colmap-binary", ["cameras.bin", "images.bin", "points3D.bin", "project_ids.csv"])):
        write_conversion(convert(frame, tmp_path / kind, target_format=kind))
        targets.append(Target(f"COLMAP {kind}", tmp_path / kind, files, _colmap_block, 80, refusal=ProjectFormatError))
    write_conversion(convert(frame, tmp_path / "opk" / "cameras.opk"))
    targets.append(Target("OPK text", tmp_path / "opk" / "cameras.opk", ["cameras.opk"], _opk_file, 60,
                          refusal=ProjectFormatError))
    write_conversion(convert(frame, tmp_path / "patb", target_format="patb"))
    targets.append(Target("PAT-B", tmp_path / "patb", list(PATB_FILES.values()), _patb_files, 90,
                          refusal=ProjectFormatError))
    return targets


def _colmap_block(folder):
    """What ``pushbroom convert`` does with a COLMAP model: read it, check it, map it onto a frame block."""
    model = read_binary_model(folder) if (folder / "cameras.bin").exists() else read_text_model(folder)
    check_model(model)
    return block_from_model(model, ColmapReading(pixel_size_mm=0.012))


def _opk_file(path):
    return read_opk(path, OpkLayout())


def _patb_files(folder):
    return (read_image_coordinates(folder / PATB_FILES["im"]), read_control_points(folder / PATB_FILES["con"]),
            read_orientations(folder / PATB_FILES["ori"]))


def _satellite_model(path):
    """What ``pushbroom georef`` does with a metadata file: read it and build its sensor model."""
    return read_satellite_metadata(path).sensor()


def _damage(target: Target, work: Path, rng):
    """A copy of the target with one file damaged: (path to read, file name, description)."""
    if work.exists():
        shutil.rmtree(work)
    if target.path.is_dir():
        shutil.copytree(target.path, work)
        root = work
    else:
        work.mkdir(parents=True)
        root = work / target.path.name
        shutil.copy(target.path, root)
    name = target.files[int(rng.integers(len(target.files)))]
    file = work / name if target.path.is_dir() else root
    data = file.read_bytes()
    if name.endswith(".toml") and rng.random() < 0.5:
        damaged, description = _mutate_toml(data, rng)
        file.write_bytes(damaged)
    elif name.endswith(".bz2") and rng.random() < 0.7:  # damage the text inside, or the compressed bytes
        damaged, description = _mutate(bz2.decompress(data), rng)
        file.write_bytes(bz2.compress(damaged))
        description = "inside the bzip2 stream: " + description
    else:
        damaged, description = _mutate(data, rng)
        file.write_bytes(damaged)
    return root, name, description


def test_every_damaged_input_is_read_or_refused_naming_the_file(tmp_path):
    started = time.perf_counter()
    targets = _targets(tmp_path / "valid")
    for target in targets:  # the undamaged inputs are read (or refused by design)
        if target.valid:
            target.read(target.path)
        else:
            with pytest.raises(InputError):
                target.read(target.path)
    defects, refusals, results, skipped = [], 0, 0, 0
    for index, target in enumerate(targets):
        rng = np.random.default_rng(1000 + index)
        for case in range(target.cases):
            if time.perf_counter() - started > TIME_BUDGET_S:
                skipped += target.cases - case
                break
            path, name, description = _damage(target, tmp_path / "case", rng)
            where = f"{target.name}, case {case} (seed {1000 + index}): {name}, {description}"
            try:
                target.read(path)
                results += 1
            except InputError as exc:
                refusals += 1
                if not any(file in str(exc) for file in target.files):
                    defects.append(f"{where}: the refusal names no file of the input: {exc}")
                if not isinstance(exc, target.refusal):
                    defects.append(f"{where}: expected a {target.refusal.__name__}, found {type(exc).__name__}: {exc}")
            except Exception as exc:  # noqa: BLE001 - any other exception is what the test looks for
                frame = traceback.extract_tb(exc.__traceback__)[-1]
                defects.append(f"{where}: {type(exc).__name__}: {exc} (at {Path(frame.filename).name}:{frame.lineno})")
    seconds = time.perf_counter() - started
    print(f"\nfuzz: {results} read, {refusals} refused, {len(defects)} defects, {skipped} skipped for time, "
          f"{seconds:.1f} s over {len(targets)} inputs")
    assert not defects, f"{len(defects)} damaged input(s) neither read nor refused cleanly:\n" + "\n".join(defects[:25])
    assert skipped < 0.5 * sum(t.cases for t in targets), "the time budget cut off most of the cases"
