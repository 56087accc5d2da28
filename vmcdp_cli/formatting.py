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


def human_bytes(n: float) -> str:
    """A byte count as the compare and bench tables print it: three significant digits, ``"3.15 MiB"``.

    Below 1 KiB the count is whole bytes (``"512 B"``); GiB is the largest unit. Unlike
    :func:`format_bytes` the mantissa may take an exponent for counts beyond 1000 GiB (``"1.1e+03 GiB"``),
    which keeps every table written so far unchanged.
    """
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} B" if unit == "B" else f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} GiB"


def human_seconds(s: float) -> str:
    """A duration as the compare and bench tables print it: ``"192 µs"``, ``"7.67 ms"``, ``"1.5 s"``; NaN is ``"n/a"``."""
    if s != s:  # NaN
        return "n/a"
    if s < 1e-3:
        return f"{s * 1e6:.3g} µs"
    if s < 1:
        return f"{s * 1e3:.3g} ms"
    return f"{s:.3g} s"
