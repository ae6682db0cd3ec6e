"""Decimal text <-> float64 in bulk: whole columns at once, exactly as Python reads and writes them.

Reading (:func:`parse_decimals`).  A cell in the plain decimal grammar
``[+-]? (digits [. digits?] | . digits) ([eE] [+-]? digits)?`` is the number
``(-1)^s * M * 10^e`` with an integer significand ``M`` (its digits, the decimal point
removed) and ``e`` = exponent - (digits after the point).  When ``M < 2^53`` and
``|e| <= 22``, both ``M`` and ``10^|e|`` are exact doubles, so the one IEEE operation
``M * 10^e`` (or ``M / 10^-e``) is the correctly rounded value of the decimal: the value
``float()`` and numpy's own conversion return (Clinger's fast path, W. D. Clinger, "How to read
floating point numbers accurately", PLDI 1990); up to 15 digits ``M < 10^15 < 2^53`` always.
The grammar is run as a small finite automaton over the character columns of the whole array,
one numpy step per character position, its tables indexed by state and character.  Every other
cell (more than 15 significant digits, a large exponent, ``nan``, ``inf``, ``1_0``, non-ASCII
digits, text) is *irregular*: it is left to the caller's strict scalar path, which either
converts it or names it in an error.

Writing (:func:`format_fixed`).  ``"%.Nf" % v`` rounds the exact binary value ``v * 10^N`` to
the nearest integer, ties to even, and prints it with a point before its last ``N`` digits
(a minus sign for every negative ``v``, -0.0 included).  For ``|v| * 10^N < 2^52`` that integer
is found exactly here: the product is split into ``p + err`` without rounding error (Dekker's
two-product, T. J. Dekker, "A floating-point technique for extending the available precision",
Numer. Math. 18, 1971), ``r = rint(p)``, ``d = p - r`` is exact (Sterbenz), and the only case
where ``err`` matters is ``|d| = 1/2`` exactly: ``K = r + [d = 1/2 and err > 0] - [d = -1/2 and
err < 0]``.  Larger values are formatted by Python one by one.

Character arrays are ``(n, width)`` arrays of code points (``uint32``, numpy's ``str_`` layout),
``0`` past the end of a cell.
"""

from __future__ import annotations

import re

import numpy as np

__all__ = ["char_codes", "parse_decimals", "format_fixed", "FIXED_FORMAT"]

#: ``%.Nf``, the printf format :func:`format_fixed` implements (N = group 1).
FIXED_FORMAT = re.compile(r"%\.(\d{1,2})f")

_POW10 = np.array([float(10 ** k) for k in range(23)])  # exact doubles
_MAX_SIGNIFICAND_DIGITS = 15  # 10^15 < 2^53: any 15 digits are an exact double
_EXPONENT_CLAMP = 10 ** 6  # an exponent beyond any double: the cell is irregular anyway

# Character classes of the automaton (code points >= 128 are clipped to 128: other).
_END, _DIGIT, _POINT, _E, _PLUS, _MINUS, _OTHER = range(7)
_CHARACTERS = 129
_CLASS = np.full(_CHARACTERS, _OTHER, dtype=np.uint8)
_CLASS[0] = _END
_CLASS[ord("0"):ord("9") + 1] = _DIGIT
_CLASS[ord(".")] = _POINT
_CLASS[[ord("e"), ord("E")]] = _E
_CLASS[ord("+")] = _PLUS
_CLASS[ord("-")] = _MINUS

# States, and what a transition does with the character it reads.
_START, _SIGN, _INT, _POINT_ONLY, _FRAC, _EXP_MARK, _EXP_SIGN, _EXP_DIGITS, _DONE, _FAIL = range(10)
_STATES = 10
_NONE, _INT_DIGIT, _FRAC_DIGIT, _EXP_DIGIT, _EXP_NEGATIVE = range(5)


def _automaton():
    """The automaton as tables indexed by ``state * 129 + character``: the next index base
    (next state * 129), the significand's multiplier and addend (10 and the digit for a digit of
    the significand, else 1 and 0), the count of significand and fraction digits, and the
    exponent's multiplier, addend and sign."""
    transitions = np.full((_STATES, 7), _FAIL, dtype=np.int64)
    actions = np.zeros((_STATES, 7), dtype=np.int64)

    def go(state, cls, new, action=_NONE):
        transitions[state, cls], actions[state, cls] = new, action

    for sign in (_PLUS, _MINUS):
        go(_START, sign, _SIGN)
    for state in (_START, _SIGN):
        go(state, _DIGIT, _INT, _INT_DIGIT)
        go(state, _POINT, _POINT_ONLY)
    go(_INT, _DIGIT, _INT, _INT_DIGIT)
    go(_INT, _POINT, _FRAC)
    go(_POINT_ONLY, _DIGIT, _FRAC, _FRAC_DIGIT)
    go(_FRAC, _DIGIT, _FRAC, _FRAC_DIGIT)
    for state in (_INT, _FRAC):
        go(state, _E, _EXP_MARK)
        go(state, _END, _DONE)
    go(_EXP_MARK, _PLUS, _EXP_SIGN)
    go(_EXP_MARK, _MINUS, _EXP_SIGN, _EXP_NEGATIVE)
    for state in (_EXP_MARK, _EXP_SIGN, _EXP_DIGITS):
        go(state, _DIGIT, _EXP_DIGITS, _EXP_DIGIT)
    go(_EXP_DIGITS, _END, _DONE)
    go(_DONE, _END, _DONE)
    action = actions[:, _CLASS]  # (states, characters)
    digit = np.clip(np.arange(_CHARACTERS) - ord("0"), 0, 9)
    significant = (action == _INT_DIGIT) | (action == _FRAC_DIGIT)
    exponent = action == _EXP_DIGIT
    return {
        "next": (transitions[:, _CLASS] * _CHARACTERS).astype(np.int16).ravel(),
        "multiplier": np.where(significant, 10, 1).astype(np.int64).ravel(),
        "addend": np.where(significant, digit, 0).astype(np.int64).ravel(),
        "significant": significant.astype(np.int32).ravel(),
        "fraction": (action == _FRAC_DIGIT).astype(np.int32).ravel(),
        "exponent_multiplier": np.where(exponent, 10, 1).astype(np.int64).ravel(),
        "exponent_addend": np.where(exponent, digit, 0).astype(np.int64).ravel(),
        "exponent_negative": (action == _EXP_NEGATIVE).ravel(),
    }


_AUTOMATON = _automaton()


def char_codes(texts: np.ndarray) -> np.ndarray:
    """The code points of a ``str_`` array of shape (n,), as a (n, width) ``uint32`` array (a view
    when ``texts`` is contiguous); 0 past the end of each string."""
    texts = np.ascontiguousarray(texts)
    width = texts.dtype.itemsize // 4
    if width == 0:
        return np.zeros((len(texts), 0), dtype=np.uint32)
    return texts.view(np.uint32).reshape(len(texts), width)


def parse_decimals(texts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The plain decimal numbers of ``texts`` (``str_`` array, shape (n,)), correctly rounded.

    Returns
    -------
    values : ndarray of float64, shape (n,)
        The value of every regular cell (see the module docstring); 0 elsewhere.
    regular : ndarray of bool, shape (n,)
        True where the cell is a plain decimal with at most 15 significand digits and a decimal
        exponent within +-22, i.e. where ``values`` equals ``float(cell)`` exactly; every other
        cell (empty ones included) is for the caller's scalar path.
    """
    n = len(texts)
    codes = char_codes(texts)
    # One row per character position, so that each step of the automaton reads contiguous memory.
    characters = np.ascontiguousarray(np.minimum(codes, _CHARACTERS - 1).astype(np.int16).T)
    table = _AUTOMATON
    with_exponent = bool(np.isin(characters, (ord("e"), ord("E"))).any())
    base = np.full(n, _START * _CHARACTERS, dtype=np.int16)
    significand = np.zeros(n, dtype=np.int64)
    significant_digits = np.zeros(n, dtype=np.int32)  # wide enough for any field the csv module allows
    fraction_digits = np.zeros(n, dtype=np.int32)
    exponent = np.zeros(n, dtype=np.int64)
    exponent_negative = np.zeros(n, dtype=bool)
    for k in range(characters.shape[0]):
        index = (base + characters[k]).astype(np.intp)
        base = table["next"][index]
        # Digits beyond 15 may overflow (int64 wraps): such a cell is irregular anyway.
        significand *= table["multiplier"][index]
        significand += table["addend"][index]
        significant_digits += table["significant"][index]
        fraction_digits += table["fraction"][index]
        if with_exponent:
            exponent = np.minimum(exponent * table["exponent_multiplier"][index] + table["exponent_addend"][index],
                                  _EXPONENT_CLAMP)
            exponent_negative |= table["exponent_negative"][index]
    done = table["next"][base] == _DONE * _CHARACTERS  # the end of the widest cells
    decimal_exponent = np.where(exponent_negative, -exponent, exponent) - fraction_digits
    regular = done & (significant_digits <= _MAX_SIGNIFICAND_DIGITS) & (np.abs(decimal_exponent) <= 22)
    power = _POW10[np.where(regular, np.abs(decimal_exponent), 0)]
    mantissa = np.where(regular, significand, 0).astype(np.float64)
    values = np.where(decimal_exponent >= 0, mantissa * power, mantissa / power)
    negative = characters[0] == ord("-") if characters.shape[0] else np.zeros(n, dtype=bool)
    values = np.where(regular, np.where(negative, -values, values), 0.0)
    return values, regular


def _two_product_error(a: np.ndarray, b: float, p: np.ndarray) -> np.ndarray:
    """``a * b - p`` exactly, for ``p = fl(a * b)`` (Dekker's split into 26-bit halves)."""
    split = 134217729.0  # 2^27 + 1

    def halves(x):
        c = split * x
        high = c - (c - x)
        return high, x - high

    a_high, a_low = halves(a)
    b_high, b_low = halves(np.float64(b))
    return ((a_high * b_high - p) + a_high * b_low + a_low * b_high) + a_low * b_low


def format_fixed(values: np.ndarray, decimals: int):
    """``"%.{decimals}f" % v`` for every finite ``v`` of ``values``, as a character matrix.

    Parameters
    ----------
    values : ndarray of float64, shape (n,)
    decimals : int
        Digits after the point, 0 to 22.

    Returns
    -------
    chars : ndarray of uint8, shape (n, width)
        The text of each cell, right-aligned, NUL (0) before it; all NUL where the value is not
        formatted here.
    exact : ndarray of bool, shape (n,)
        Where the cell is formatted: the finite values with ``|v| * 10^decimals < 2^52``; the
        caller formats the finite values beyond (with Python) and leaves the others empty.
    """
    values = np.asarray(values, dtype=np.float64)
    scale = _POW10[decimals]
    magnitude = np.abs(values)
    with np.errstate(over="ignore", invalid="ignore"):
        product = magnitude * scale
        exact = np.isfinite(values) & (product < 2.0 ** 52)
    product = np.where(exact, product, 0.0)
    error = _two_product_error(np.where(exact, magnitude, 0.0), scale, product)
    nearest = np.rint(product)
    offset = product - nearest
    scaled = nearest.astype(np.int64) + ((offset == 0.5) & (error > 0)) - ((offset == -0.5) & (error < 0))
    # Digits of the scaled integer: at least decimals + 1 (a leading 0 before the point).
    powers = 10 ** np.arange(19, dtype=np.int64)
    count = np.maximum(np.searchsorted(powers, scaled, side="right"), decimals + 1)
    count = np.where(exact, count, 0)
    count_max = int(count.max(initial=decimals + 1))
    point = 1 if decimals else 0
    width = count_max + point + 1
    chars = np.zeros((width, len(values)), dtype=np.uint8)  # one row per position from the right
    remaining = scaled.copy()
    column = width - 1
    for k in range(count_max):
        if k == decimals and point:
            chars[column] = np.where(exact, ord("."), 0)
            column -= 1
        digit = (remaining % 10).astype(np.uint8) + ord("0")
        chars[column] = np.where(k < count, digit, 0)
        remaining //= 10
        column -= 1
    negative = np.flatnonzero(np.signbit(values) & exact)
    # The minus sign just left of the first digit.
    chars[width - 1 - point - count[negative], negative] = ord("-")
    return np.ascontiguousarray(chars.T), exact
