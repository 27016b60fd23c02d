"""How the book prints a computed number: only the digits its computation makes meaningful.

A number that another machine (another BLAS kernel, a 1e-10 change of the building's data, other
solver settings) would print differently is noise, not a result. Searched bounds (the largest
certified box of Table 1, the reach on a slice) move by several per cent between such machines,
because the margins of the solver's points do (see :data:`robsat_lib.stability.SEARCH_MARGIN`),
so they are printed rounded *down* to a power of ten (:func:`floor_decade`): a certified box
contains every smaller box with the same lower bound, so the rounded value is still certified,
and the reader is told no more than is known. tests/test_reproducible.py recomputes every headline number on a
simulated other machine and compares the printed text.
"""
from __future__ import annotations

import math

__all__ = ["floor_significant", "floor_decade", "format_bound", "format_significant"]


def floor_significant(x: float, digits: int = 1) -> float:
    """``x`` rounded down to ``digits`` significant digits (NaN and ±inf pass through).

    >>> floor_significant(189.07), floor_significant(5.41), floor_significant(26.4, 2)
    (100.0, 5.0, 26.0)
    """
    x = float(x)
    if not math.isfinite(x) or x == 0:
        return x
    if int(digits) < 1:
        raise ValueError(f"digits must be a positive integer, got {digits!r}")
    e = math.floor(math.log10(abs(x))) - int(digits) + 1
    # round(·, 9): x / 10**e can land a rounding unit below the integer that x is (0.3 / 0.1)
    return math.floor(round(x / 10.0 ** e, 9)) * 10.0 ** e


def floor_decade(x: float) -> float:
    """The largest power of ten not above ``x`` > 0 (NaN for NaN or x ≤ 0, inf for inf).

    Why not one significant digit: on simulated other machines (tests/test_reproducible.py)
    Table 1's μ_a = 0 search ended anywhere from 4.99 to 5.31 (5.10 here since the driver scales
    the data itself instead of Clarabel, 5.31 before). Its margin function crosses
    SEARCH_MARGIN near 5, and the min-trace P (unique in P0 only) makes the margin at a box
    vary by several per cent with the solver's path, so any one-digit rounding could print
    either side; a decade is wider than that spread everywhere we measured.

    >>> floor_decade(189.07), floor_decade(5.31), floor_decade(4.99), floor_decade(0.0183)
    (100.0, 1.0, 1.0, 0.01)
    """
    x = float(x)
    if math.isnan(x) or x <= 0:
        return float("nan")
    if math.isinf(x):
        return x
    e = math.floor(math.log10(x))
    return 10.0 ** (e + 1) if 10.0 ** (e + 1) <= x else 10.0 ** e     # log10 may round just below


def format_bound(x: float, digits: int = 0) -> str:
    """A searched bound as printed: rounded down to a power of ten (``digits=0``) or to
    ``digits`` significant digits, with no trailing noise.

    >>> format_bound(189.07), format_bound(5.41), format_bound(0.0183), format_bound(float("nan"))
    ('100', '1', '0.01', 'none')
    >>> format_bound(189.07, digits=2)
    '180'
    """
    v = floor_decade(x) if digits == 0 else floor_significant(x, digits)
    if not math.isfinite(v):
        return "none"
    shown = max(int(digits), 1)
    return f"{v:.{max(shown - 1 - math.floor(math.log10(abs(v)) + 1e-9), 0)}f}"


_SUPERSCRIPT = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def format_significant(x: float, digits: int = 3) -> str:
    """``x`` rounded to ``digits`` significant digits, as prose prints it.

    Plain digits for 1e-3 ≤ |x| < 1e6, thousands separated by a no-break space (U+00A0, so
    that a rendered page never breaks "18 500" across two lines or table rows), otherwise a
    power of ten: ``"1.85×10⁷"``.

    >>> format_significant(18532.4), format_significant(0.0012345, 2), format_significant(3.2e7)
    ('18\xa0500', '0.0012', '3.20×10⁷')
    """
    x = float(x)
    if not math.isfinite(x):
        return str(x)
    if int(digits) < 1:
        raise ValueError(f"digits must be a positive integer, got {digits!r}")
    if x == 0:
        return "0"
    r = float(f"{x:.{int(digits)}g}")                   # rounded to the digits
    e = math.floor(math.log10(abs(r)))
    if -3 <= e < 6:
        text = f"{r:,.{max(int(digits) - 1 - e, 0)}f}"
        return text.replace(",", "\u00a0")
    return f"{r / 10.0 ** e:.{int(digits) - 1}f}×10{str(e).translate(_SUPERSCRIPT)}"
