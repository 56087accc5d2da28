"""Human-readable sizes and durations for terminal output: a unit chosen so the number stays short.

``format_bytes(1_024_000)`` is ``"1000 KiB"`` and ``format_seconds(7.67)`` is ``"7.67 s"``, never
``"1e+03 KiB"`` or ``"7.67e+03 ms"``: three significant digits, no exponent.
"""

from __future__ import annotations

import math

_BYTE_UNITS = ("B", "KiB", "MiB", "GiB", "TiB", "PiB")
_TIME_UNITS = ((1e-9, "ns"), (1e-6, "us"), (1e-3, "ms"), (1.0, "s"))


def _digits(value: float) -> str:
    """Three significant digits without an exponent (integers of 100 and more keep all their digits)."""
    magnitude = abs(value)
    if magnitude >= 100:
        return f"{value:.0f}"
    if magnitude >= 10:
        return f"{value:.1f}"
    return f"{value:.2f}"


def format_bytes(n: float) -> str:
    """A byte count in B, KiB, MiB, ... (binary units), e.g. ``"18.4 KiB"``."""
    if n is None or not math.isfinite(float(n)):
        return "-"
    value = float(n)
    if abs(value) < 1024:
        return f"{int(round(value))} B"
    for unit in _BYTE_UNITS[1:]:
        value /= 1024
        if abs(value) < 1024 or unit == _BYTE_UNITS[-1]:
            return f"{_digits(value)} {unit}"
    return f"{value} B"  # unreachable


def format_seconds(seconds: float) -> str:
    """A duration in ns, us, ms, s, min or h, e.g. ``"0.192 ms"`` -> ``"192 us"``, ``"7.67 s"``."""
    if seconds is None or not math.isfinite(float(seconds)):
        return "-"
    s = float(seconds)
    if s == 0:
        return "0 s"
    magnitude = abs(s)
    if magnitude >= 3600:
        return f"{_digits(s / 3600)} h"
    if magnitude >= 60:
        return f"{_digits(s / 60)} min"
    for scale, unit in reversed(_TIME_UNITS):
        if magnitude >= scale or unit == "ns":
            return f"{_digits(s / scale)} {unit}"
    return f"{s} s"  # unreachable
