"""Columns of numbers as fixed-point decimal text, formatted by numpy a whole column at a time.

`"%.4f" % v` costs a fifth of a microsecond a number; a plan writes tens of millions of them. Here a column
becomes a byte matrix, one row a number, one byte a character, right-aligned with zero bytes where a
shorter number has no character; rows of several such matrices side by side, with the zero bytes dropped,
are the lines of a CSV. The text is the same as `%.Nf` gives, digit for digit: values whose rounding the
scaled product could get wrong (within a few ulps of a half) are rounded by Python's own formatting.
"""

from __future__ import annotations

import numpy as np

_POW10 = 10 ** np.arange(19, dtype=np.int64)
# Above this the scaled value no longer holds every integer exactly.
_EXACT_LIMIT = float(2 ** 52)


def formattable(values: np.ndarray, decimals: int) -> bool:
    """Whether fixed_point can format these values (finite, and not too large to scale exactly)."""
    scaled = np.abs(values) * 10.0 ** decimals
    return bool(np.all(np.isfinite(scaled)) and (scaled.size == 0 or scaled.max() < _EXACT_LIMIT))


def fixed_point(values: np.ndarray, decimals: int) -> np.ndarray:
    """The bytes of f"{v:.{decimals}f}" for every value (see `formattable`), as a (len, width) uint8 matrix
    with zero bytes left of the shorter ones."""
    values = np.asarray(values, dtype=float)
    scaled = np.abs(values) * 10.0 ** decimals
    digits = np.rint(scaled)
    doubtful = np.flatnonzero(np.abs(scaled - np.floor(scaled) - 0.5) <= 4.0 * np.spacing(scaled))
    digits = digits.astype(np.int64)
    for i in doubtful.tolist():
        digits[i] = int(f"{abs(float(values[i])):.{decimals}f}".replace(".", ""))
    # At least one digit before the point, as %-formatting writes 0.25.
    length = np.maximum(np.searchsorted(_POW10, digits, side="right"), decimals + 1)
    width = int(length.max(initial=decimals + 1))
    powers = _POW10[width - 1::-1]
    chars = (digits[:, None] // powers % 10 + ord("0")).astype(np.uint8)
    chars[np.arange(width - 1, -1, -1)[None, :] >= length[:, None]] = 0
    sign = np.where(np.signbit(values), ord("-"), 0).astype(np.uint8)[:, None]
    point = np.full((values.size, 1), ord("."), dtype=np.uint8)
    return np.hstack([sign, chars[:, :width - decimals], point, chars[:, width - decimals:]])
