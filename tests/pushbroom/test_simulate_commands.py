"""``pushbroom simulate frame|ads|satellite`` (issue 13, item 5): every option has help and shows its
default, and the printed figures are rounded."""

import argparse
import re

import pytest

from pushbroom.cli import build_parser, figures_text, main


def _simulate_kinds():
    parser = build_parser()
    commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    simulate = commands.choices["simulate"]
    kinds = next(a for a in simulate._actions if isinstance(a, argparse._SubParsersAction))
    return kinds.choices


def _entries(help_text):
    """{option: its help entry, line breaks removed} of an argparse help text."""
    entries, name = {}, None
    for line in help_text.split("options:", 1)[1].splitlines():
        match = re.match(r"  (?:-\w, )?(--[\w-]+)", line)
        if match:
            name = match.group(1)
            entries[name] = ""
        if name:
            entries[name] += " " + line.strip()
    return {k: " ".join(v.split()) for k, v in entries.items()}


@pytest.mark.parametrize("kind", ["frame", "ads", "satellite"])
def test_every_simulate_option_has_help_and_shows_its_default(kind):
    parser = _simulate_kinds()[kind]
    entries = _entries(parser.format_help())
    options = [a for a in parser._actions if a.option_strings and a.dest != "help"]
    assert len(options) >= 10 and {a.option_strings[-1] for a in options} <= set(entries)
    for action in options:
        entry = entries[action.option_strings[-1]]
        assert action.help and action.help.strip(), action.option_strings
        if action.required or isinstance(action, argparse._StoreTrueAction):
            assert "(default:" not in entry, entry
        else:
            assert "(default: " in entry, entry
    if kind == "frame":
        assert entries["--strips"] == "--strips STRIPS parallel strips, flown alternately in opposite directions " \
                                      "(default: 4)"
        assert entries["--lever-arm"].endswith("(default: 0.0 0.0 0.0)")
        assert entries["--free"].endswith("(default: none)")  # an empty list


def test_simulate_frame_prints_its_figures_rounded(tmp_path, capsys):
    assert main(["simulate", "frame", "--out", str(tmp_path / "sim"), "--strips", "2", "--images-per-strip", "4",
                 "--points-per-image", "30", "--control-points", "4", "--check-points", "3"]) == 0
    out = capsys.readouterr().out
    assert "base_m 307.2," in out and "base_to_height 0.3072," in out and "images 8," in out
    numbers = re.findall(r" (-?\d+\.\d+)", out.split("): ", 1)[1])
    assert numbers and all(len(n.replace("-", "").replace(".", "").lstrip("0")) <= 6 for n in numbers), numbers


def test_figures_text_rounds_numbers_and_keeps_counts_and_text():
    assert figures_text({"a_m": 307.20000000000005, "n": 12, "kind": "dmc", "ratio": 0.6002000000000001,
                         "big": 1234567.8, "skipped": [1, 2]}) == "a_m 307.2, n 12, kind dmc, ratio 0.6002, big 1.23457e+06"
