"""A seeded fuzz test of the project reader (issue 11): every outcome of a mutated project folder is a
block or a ProjectFormatError, never another exception.

Three valid projects (a frame block, a pushbroom ADS block, a block of RPC and DIMAP satellite
images) are mutated the way a hostile user would: truncated files, garbage lines, deleted and
duplicated rows (duplicated and unknown ids), cells replaced by extreme numbers, wrong types and
non-ASCII digits, renamed columns, TOML values replaced by values of other types, deleted or
unknown keys, and broken model files.  Bounded: a fixed number of seeded mutations per project,
and a time budget.
"""

from __future__ import annotations

import random
import shutil
import time
import tomllib
from pathlib import Path

import pytest
import tomli_w

from frame.block import FrameBlock
from frame.errors import ProjectFormatError
from pushbroom.linescan.block import LinescanBlock
from pushbroom.project import read_project
from pushbroom.project.linescan_writer import write_linescan_project
from pushbroom.simulate.ads_block import AdsBlockSpec, simulate_ads_block

from .satellite.test_satellite_project import write_satellite_project
from .test_project_reader import write_project

TRIALS = 140          # per project
BUDGET_S = 8.0        # per project: the whole test stays well under 30 s

CELLS = ["1e308", "-1e308", "nan", "inf", "-inf", "1e-320", "100000000000000000000000000000", "１２", "٣", "0x10",
         "", "abc", "-0", "1_0", "1e", ".", "+", "zz", '"', "1e8", "-1e8", "3601", "1e10", "2e9", "0", "-1", "0.0001"]
VALUES = [{}, [], "x", "", True, 1e308, -1e308, float("nan"), float("inf"), 10 ** 29, 100000000, -1, 0, 1e-320, 1.5,
          "１２", [1, 2, 3], [1.0, "a"], [{"a": 1}], {"id": "x"}, "local", "EPSG:4979", "linescan", "rpc", "satellite"]
GARBAGE = ["\x00\x01\x02", "💥,💥,💥", "[[[", "= = =", "a,b", "#", ",,,,,,,,,,,,,,", "\ufeff", "x" * 500,
           'key = "unterminated', "[cameras]", "format = 2"]


def _files(folder: Path) -> dict:
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _leaves(document, path=()):
    """Key paths of every value of a parsed TOML document (tables and arrays included)."""
    items = document.items() if isinstance(document, dict) else enumerate(document)
    for key, value in items:
        yield path + (key,)
        if isinstance(value, (dict, list)):
            yield from _leaves(value, path + (key,))


def _mutate_toml(text: str, rng: random.Random) -> str:
    try:
        document = tomllib.loads(text)
    except (tomllib.TOMLDecodeError, UnicodeDecodeError):  # already broken by an earlier mutation
        return text + rng.choice(GARBAGE) + "\n"
    paths = list(_leaves(document))
    path = rng.choice(paths)
    parent = document
    for key in path[:-1]:
        parent = parent[key]
    action = rng.random()
    if action < 0.15 and isinstance(parent, dict):
        del parent[path[-1]]
    elif action < 0.25 and isinstance(parent, dict):
        parent[rng.choice(["colour", "fix_intervall", "id2", "sensors", "cameras"])] = rng.choice(VALUES)
    else:
        parent[path[-1]] = rng.choice(VALUES)
    return tomli_w.dumps(document)


def _mutate_csv(text: str, rng: random.Random) -> str:
    lines = text.splitlines()
    if len(lines) < 2:
        return text + rng.choice(GARBAGE) + "\n"
    action = rng.random()
    k = rng.randrange(1, len(lines))
    if action < 0.55:
        fields = lines[k].split(",")
        fields[rng.randrange(len(fields))] = rng.choice(CELLS)
        lines[k] = ",".join(fields)
    elif action < 0.7:
        lines.insert(k, lines[rng.randrange(1, len(lines))])  # a duplicated row: repeated ids
    elif action < 0.8:
        del lines[k]
    elif action < 0.9:
        header = lines[0].split(",")
        header[rng.randrange(len(header))] = rng.choice(["x", "", "sigma", "image", "omega", "roll", "colour"])
        lines[0] = ",".join(header)
    else:
        lines.insert(k, rng.choice(GARBAGE))
    return "\n".join(lines) + "\n"


def _mutate(files: dict, rng: random.Random) -> tuple:
    """A copy of ``files`` with one or two mutations, and what was done."""
    files = dict(files)
    done = []
    for _ in range(rng.choice([1, 1, 2])):
        name = rng.choice(sorted(files, key=str))
        data = files[name]
        action = rng.random()
        if action < 0.12:
            files[name] = data[:rng.randrange(len(data) + 1)]
            done.append(f"truncated {name}")
        elif action < 0.18:
            cut = rng.randrange(len(data) + 1)
            files[name] = data[:cut] + rng.choice(GARBAGE).encode("utf-8", "surrogatepass") + b"\xff" + data[cut:]
            done.append(f"garbage in {name}")
        elif action < 0.22:
            del files[name]
            done.append(f"deleted {name}")
        elif name.suffix == ".toml":
            files[name] = _mutate_toml(data.decode("utf-8", "replace"), rng).encode()
            done.append(f"toml value in {name}")
        elif name.suffix == ".csv":
            files[name] = _mutate_csv(data.decode("utf-8", "replace"), rng).encode()
            done.append(f"csv cells of {name}")
        else:  # model files
            files[name] = data[:rng.randrange(len(data) + 1)]
            done.append(f"truncated model {name}")
    return files, done


def _frame_project(folder: Path) -> Path:
    return write_project(folder)


def _ads_project(folder: Path) -> Path:
    sim = simulate_ads_block(AdsBlockSpec(strips=2, length_m=400.0, tie_spacing_m=150.0, check_points=3, seed=5))
    write_linescan_project(sim.block, folder)
    return folder


@pytest.mark.parametrize("make, kinds", [
    (_frame_project, (FrameBlock,)),
    (_ads_project, (LinescanBlock,)),
    (write_satellite_project, (FrameBlock,)),
], ids=["frame", "ads", "satellite"])
def test_every_mutated_project_is_a_block_or_a_project_format_error(tmp_path, make, kinds):
    base = make(tmp_path / "base")
    assert isinstance(read_project(base), kinds)
    files = _files(base)
    rng = random.Random(20260611)
    outcomes = {"block": 0, "refused": 0}
    failures = []
    start = time.perf_counter()
    for trial in range(TRIALS):
        if time.perf_counter() - start > BUDGET_S:
            break
        mutated, done = _mutate(files, rng)
        folder = tmp_path / f"t{trial}"
        for name, data in mutated.items():
            (folder / name).parent.mkdir(parents=True, exist_ok=True)
            (folder / name).write_bytes(data)
        folder.mkdir(exist_ok=True)
        try:
            block = read_project(folder)
        except ProjectFormatError as exc:
            assert str(exc), done
            outcomes["refused"] += 1
        except Exception as exc:  # noqa: BLE001 - what this test is about
            failures.append(f"trial {trial} ({'; '.join(done)}): {type(exc).__name__}: {exc}")
        else:
            assert isinstance(block, (FrameBlock, LinescanBlock)), done
            outcomes["block"] += 1
        shutil.rmtree(folder)
    assert not failures, "\n".join(failures)
    assert outcomes["refused"] >= 40 and sum(outcomes.values()) >= 60, outcomes
