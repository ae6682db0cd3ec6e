"""Bulk decimal text <-> float64 (pushbroom.project.decimal_text) against Python's float() and "%.Nf"."""

from __future__ import annotations

import numpy as np
import pytest

from pushbroom.project.decimal_text import format_fixed, parse_decimals


def _random_decimals(rng, count: int) -> list:
    """Decimal strings of 1..19 digits, with and without point, exponent and sign."""
    out = []
    for _ in range(count):
        digits = "".join(rng.choice(list("0123456789"), rng.integers(1, 20)))
        if rng.random() < 0.7:
            cut = rng.integers(0, len(digits) + 1)
            digits = digits[:cut] + "." + digits[cut:]
        if rng.random() < 0.3:
            digits += rng.choice(["e", "E"]) + rng.choice(["", "+", "-"]) + str(rng.integers(0, 40))
        if rng.random() < 0.4:
            digits = rng.choice(["-", "+"]) + digits
        out.append(digits)
    return out


def _check_against_float(cells):
    values, regular = parse_decimals(np.array(cells, dtype=str))
    for cell, value, is_regular in zip(cells, values, regular):
        if not is_regular:
            continue
        expected = float(cell)
        assert value == expected and np.signbit(value) == np.signbit(expected), cell
    return regular


def test_parse_equals_float_on_random_decimals():
    cells = _random_decimals(np.random.default_rng(3), 50_000)
    regular = _check_against_float(cells)
    # the fast path covers the plain cells: up to 15 digits and a decimal exponent within +-22
    assert 0.5 < regular.mean() < 1.0


@pytest.mark.parametrize("fmt, bound", [("%.3f", 1e7), ("%.4f", 1e7), ("%.6f", 1e7), ("%.8f", 360.0),
                                        ("%.10f", 180.0), ("%g", 1e15), ("%.6e", 1e-10), ("%.9g", 1e6)])
def test_numbers_as_written_by_the_project_are_all_on_the_fast_path(fmt, bound):
    """Coordinates, angles, pixels and sigmas as the simulators and writers print them (at most 15
    significant digits) are all plain decimals."""
    rng = np.random.default_rng(4)
    values = np.concatenate([rng.uniform(-bound, bound, 20_000), rng.normal(0, 1e-3, 20_000)])
    assert _check_against_float([fmt % v for v in values]).all()


@pytest.mark.parametrize("cell", ["", ".", "-", "+", "e5", "1e", "1e+", "1.2.3", "--1", "+-1", "1e5e", "1e5.0",
                                  ".e5", "nan", "NaN", "inf", "-Infinity", "1_000", "0x10", "1d5", "1 2",
                                  "\uff11\uff12", "\u0661\u0662", "1\u00a0", "1\x002",
                                  "99999999999999999999", "1e400", "1e-400", "1e23", "12345678901234567",
                                  "9007199254740991", "0.000000000000000000001", "1" * 300, "0." + "1" * 200])
def test_irregular_cells_are_left_to_the_scalar_path(cell):
    values, regular = parse_decimals(np.array([cell, "1.5"], dtype=str))
    assert not regular[0], cell
    assert regular[1] and values[1] == 1.5


@pytest.mark.parametrize("cell, value", [("5.", 5.0), (".5", 0.5), ("+.5", 0.5), ("-0", -0.0), ("007", 7.0),
                                         ("1e22", 1e22), ("1.5E-3", 0.0015), ("-4305.099", -4305.099),
                                         ("0.00000000000001", 1e-14), ("999999999999999", 999999999999999.0),
                                         ("-1234567.89012345", -1234567.89012345)])
def test_plain_cells(cell, value):
    values, regular = parse_decimals(np.array([cell], dtype=str))
    assert regular[0] and values[0] == value and np.signbit(values[0]) == np.signbit(value)


def _check_format(values, decimals):
    chars, exact = format_fixed(values, decimals)
    for v, row, is_exact in zip(values.tolist(), chars, exact):
        text = row[row != 0].tobytes().decode("ascii")
        if is_exact:
            assert text == "%.*f" % (decimals, v), (v, decimals)
        else:
            assert text == "" and (not np.isfinite(v) or abs(v) * 10.0 ** decimals >= 2.0 ** 52), v


@pytest.mark.parametrize("decimals", [0, 1, 2, 3, 4, 6, 8, 10, 12])
def test_format_equals_printf_on_random_values(decimals):
    rng = np.random.default_rng(decimals)
    values = rng.normal(0, 1, 20_000) * 10.0 ** rng.integers(-14, 16, 20_000)
    _check_format(values, decimals)


@pytest.mark.parametrize("decimals", [0, 1, 2, 4, 6])
def test_format_rounds_exact_ties_to_even_like_printf(decimals):
    rng = np.random.default_rng(10 + decimals)
    # odd multiples of 2^-k: exact binary values, many of them exactly halfway at some decimal
    halves = (2 * rng.integers(0, 10 ** 6, 20_000) + 1) / 2.0 ** rng.integers(1, 24, 20_000)
    near = (rng.integers(0, 10 ** 6, 20_000) + 0.5) / 10.0 ** decimals  # the nearest double to a decimal tie
    for values in (halves, -halves, near, -near):
        _check_format(values, decimals)


def test_format_special_values():
    values = np.array([0.0, -0.0, -1e-9, 1e-9, 0.5, 1.5, 2.5, -0.5, 0.125, 0.00005, -0.00005, 2.0 ** 52,
                       2.0 ** 52 / 1e4 - 1, 4.5e11, 1e300, -1e308, 5e-324, np.inf, -np.inf, np.nan])
    for decimals in (0, 3, 4, 10):
        _check_format(values, decimals)
    chars, exact = format_fixed(np.array([-0.0, np.nan]), 4)
    assert chars[0][chars[0] != 0].tobytes() == b"-0.0000" and not exact[1]
