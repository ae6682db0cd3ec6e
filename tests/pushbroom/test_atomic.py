"""Tests of the all-or-nothing writer of result files."""

from __future__ import annotations

import os

import pytest

from frame.errors import InputError
from helpers.umask import UMASKS, mode, process_umask
from pushbroom.project import write_files_atomically
from pushbroom.project.atomic import new_file_mode


def listing(folder):
    return sorted(p.name for p in folder.iterdir())


def contents(folder):
    return {p.name: p.read_bytes() for p in folder.iterdir()}


@pytest.fixture
def earlier(tmp_path):
    """An output folder holding the results of an earlier run."""
    out = tmp_path / "out"
    out.mkdir()
    (out / "report.json").write_text('{"old": true}')
    (out / "points.csv").write_text("old points\n")
    return out


def test_writes_str_and_bytes_and_creates_the_folder(tmp_path):
    out = tmp_path / "a" / "b"
    written = write_files_atomically(out, {"report.txt": "sigma0 = 1.0 \u03c3\n",
                                           "data.bin": b"\x00\x01"})
    assert written == [out / "report.txt", out / "data.bin"]
    assert (out / "report.txt").read_text(encoding="utf-8") == "sigma0 = 1.0 \u03c3\n"
    assert (out / "data.bin").read_bytes() == b"\x00\x01"
    assert listing(out) == ["data.bin", "report.txt"]  # no temporaries left


def test_replaces_existing_files(earlier):
    write_files_atomically(earlier, {"report.json": '{"new": true}'})
    assert (earlier / "report.json").read_text() == '{"new": true}'
    assert (earlier / "points.csv").read_text() == "old points\n"
    assert listing(earlier) == ["points.csv", "report.json"]


def test_unencodable_second_file_leaves_everything_untouched(earlier):
    before = contents(earlier)
    with pytest.raises(UnicodeEncodeError):
        write_files_atomically(earlier, {"report.json": '{"new": true}',
                                         "points.csv": "bad \udc80 surrogate",
                                         "images.csv": "new"})
    assert contents(earlier) == before


def test_content_of_wrong_type_is_refused_before_writing(earlier):
    before = contents(earlier)
    with pytest.raises(InputError) as info:
        write_files_atomically(earlier, {"report.json": "{}", "points.csv": 3.5})
    assert isinstance(info.value, ValueError)
    assert "points.csv" in str(info.value) and "float" in str(info.value)
    assert contents(earlier) == before


@pytest.mark.parametrize("name", ["../evil.txt", "sub/../../file.csv", "/etc/file.csv", "a//b", "", "..", ".",
                                  "models/"])
def test_file_names_must_stay_below_the_folder(earlier, name):
    with pytest.raises(InputError):
        write_files_atomically(earlier, {name: "x"})
    assert not (earlier.parent / "evil.txt").exists()


def test_files_in_a_subfolder_are_written_with_the_others(earlier):
    before = contents(earlier)
    write_files_atomically(earlier, {"report.txt": "new", "models/a.rpb": "rpc a", "models/b.rpb": "rpc b"})
    assert (earlier / "models" / "a.rpb").read_text() == "rpc a"
    assert (earlier / "models" / "b.rpb").read_text() == "rpc b"
    assert (earlier / "report.txt").read_text() == "new"
    assert sorted(p.name for p in (earlier / "models").iterdir()) == ["a.rpb", "b.rpb"]  # no temporaries left
    assert set(before) <= set(listing(earlier))


def test_failure_while_writing_a_temporary(earlier, monkeypatch):
    before = contents(earlier)
    real_fsync = os.fsync
    calls = []

    def failing_fsync(fd):
        calls.append(fd)
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real_fsync(fd)

    monkeypatch.setattr(os, "fsync", failing_fsync)
    with pytest.raises(OSError, match="No space left"):
        write_files_atomically(earlier, {"report.json": "new", "points.csv": "new",
                                         "residuals.csv": "new"})
    assert contents(earlier) == before


def test_failure_of_a_rename_restores_the_files_already_replaced(earlier, monkeypatch):
    before = contents(earlier)
    real_replace = os.replace
    calls = []

    def failing_replace(src, dst):
        calls.append(dst)
        if len(calls) == 3:  # the first two files are already in place
            raise OSError(5, "Input/output error")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(OSError, match="Input/output"):
        write_files_atomically(earlier, {"report.json": "new", "images.csv": "new",
                                         "points.csv": "new"})
    assert contents(earlier) == before  # report.json restored, images.csv removed again


def test_failure_of_the_first_rename(earlier, monkeypatch):
    before = contents(earlier)
    real_replace = os.replace

    def failing_replace(src, dst):
        if str(dst).endswith("report.json") and ".tmp" in str(src):
            raise PermissionError(13, "Permission denied")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", failing_replace)
    with pytest.raises(PermissionError):
        write_files_atomically(earlier, {"report.json": "new", "points.csv": "new"})
    assert contents(earlier) == before


@pytest.mark.parametrize("mask", UMASKS, ids=oct)
def test_written_files_follow_the_umask(tmp_path, mask):
    """Issue 11, item 14: the temporaries of mkstemp (0600) became the results."""
    out = tmp_path / "out"
    with process_umask(mask) as expected:
        write_files_atomically(out, {"report.txt": "new\n", "data.bin": b"\x00"})
        assert new_file_mode() == expected
    assert {name: mode(out / name) for name in ("report.txt", "data.bin")} == {"report.txt": expected,
                                                                              "data.bin": expected}
    assert expected == {0o022: 0o644, 0o007: 0o660}[mask]
