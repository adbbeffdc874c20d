"""Numbers for people: every report formats through here (the JSON files keep full precision).

Precision is what the evidence supports: forces 3 significant digits (the Panda reports force
to better than 0.05 N, robust_core.paper_values ``force_resolution_N``, so a third digit of a
10 N force is real and a fourth is not), probabilities 2 (with a few hundred Monte Carlo samples
the Clopper-Pearson interval is several hundredths wide: a third digit says nothing), lengths
in mm (SI inside, mm at the edge). Infinity is written ``∞``, a missing number ``no data``, never
``None``, ``nan`` or ``inf``. verdict.json spells an infinite ρ ``"inf"`` / ``"-inf"``; those
strings are read as numbers here.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = [
    "NO_DATA",
    "INFINITY",
    "as_number",
    "sig",
    "force",
    "prob",
    "prob_interval",
    "quantity",
    "cell",
    "length_mm",
    "yes_no",
    "seconds",
    "DIGITS",
    "display_unit",
    "display_scale",
    "setting",
]

NO_DATA = "no data"
INFINITY = "∞"

DIGITS = {"N": 3, "deg": 3, "dB": 3, "ms": 3, "mm": 3, "s": 3, "1": 2, "bool": 2, "Hz": 3, "N/m": 3}
"""Significant digits per unit (default 3)."""


def as_number(x: Any) -> float | None:
    """``x`` as a float (``"inf"``/``"-inf"``/``"nan"`` strings too), None if it is not a number."""
    if isinstance(x, bool) or x is None:
        return None
    if isinstance(x, str):
        try:
            return float(x)
        except ValueError:
            return None
    try:
        return float(x)
    except (TypeError, ValueError):
        return None


def sig(x: Any, digits: int = 3) -> str:
    """``x`` to ``digits`` significant digits, without an exponent for 1e-4 <= |x| < 1e6:
    9.950000000000003 -> "9.95", 1234.5 -> "1230", 0.36941 -> "0.369" (3); ±∞; no data."""
    v = as_number(x)
    if v is None or math.isnan(v):
        return NO_DATA
    if math.isinf(v):
        return INFINITY if v > 0 else "-" + INFINITY
    if v == 0:
        return "0"
    exponent = math.floor(math.log10(abs(v)))
    if not -4 <= exponent < 6:
        return f"{v:.{digits - 1}e}"
    decimals = digits - 1 - exponent
    r = round(v, decimals)
    if r != 0 and math.floor(math.log10(abs(r))) > exponent:  # 9.996 -> 10.0: one digit fewer after the point
        decimals -= 1
        r = round(v, decimals)
    return f"{r:.{max(decimals, 0)}f}"


def force(x_N: Any) -> str:
    """A force in N, 3 significant digits: "9.95 N"."""
    s = sig(x_N, DIGITS["N"])
    return s if s == NO_DATA else f"{s} N"


def prob(p: Any) -> str:
    """A probability to 2 significant digits ("0.37", "0.0012"); exact 0 and 1 as "0" and "1"."""
    v = as_number(p)
    if v is None or math.isnan(v):
        return NO_DATA
    if v in (0.0, 1.0):
        return f"{v:.0f}"
    return sig(v, 2)


def prob_interval(p: Any, low: Any, high: Any) -> str:
    """ "0.5 [0.16, 0.84]": the estimate and its interval, each to 2 significant digits."""
    if as_number(p) is None:
        return NO_DATA
    return f"{prob(p)} [{prob(low)}, {prob(high)}]"


def length_mm(x_m: Any, digits: int = 3) -> str:
    """A length given in m, written in mm: 0.0012 -> "1.2 mm"."""
    v = as_number(x_m)
    s = sig(None if v is None else 1e3 * v, digits)
    return s if s in (NO_DATA, INFINITY, "-" + INFINITY) else f"{s} mm"


def quantity(x: Any, unit: str) -> str:
    """``x`` in ``unit`` (SI) for people: metres as mm, each unit at its precision (DIGITS); a
    dimensionless or boolean value bare."""
    if unit == "m":
        return length_mm(x)
    s = sig(x, DIGITS.get(unit, 3))
    if s in (NO_DATA, INFINITY, "-" + INFINITY) or unit in ("", "1", "bool"):
        return s  # an infinite margin has no unit to speak of
    return f"{s}°" if unit == "deg" else f"{s} {unit}"


def display_unit(unit: str) -> str:
    """The unit ``quantity`` writes ``unit``'s values in (m -> mm)."""
    return "mm" if unit == "m" else unit


def display_scale(unit: str) -> float:
    """Factor from ``unit`` to ``display_unit(unit)``."""
    return 1e3 if unit == "m" else 1.0


def setting(x: Any) -> str:
    """An input as it was given (no rounding, no padding zeros): 20.0 -> "20", 0.05 -> "0.05"."""
    v = as_number(x)
    if v is None or isinstance(x, str):
        return cell(x)
    return sig(v) if math.isinf(v) or math.isnan(v) else f"{v:.12g}"


def yes_no(x: Any) -> str:
    return NO_DATA if x is None else ("yes" if x else "no")


def seconds(x_s: Any) -> str:
    s = sig(x_s, 3)
    return s if s == NO_DATA else f"{s} s"


def cell(v: Any, digits: int = 3) -> str:
    """Any value of a JSON file for a table cell: numbers to ``digits`` significant digits, a
    boolean yes/no, a short list joined, None as no data."""
    if v is None:
        return NO_DATA
    if isinstance(v, bool):
        return yes_no(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, (list, tuple)):
        return ", ".join(cell(x, digits) for x in v) if v else "none"
    if isinstance(v, str):
        return v if as_number(v) is None or v.strip().lower() not in ("inf", "-inf", "nan") else sig(v, digits)
    n = as_number(v)
    return sig(n, digits) if n is not None else str(v)
