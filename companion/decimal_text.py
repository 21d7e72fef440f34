"""Columns of numbers as fixed-point decimal text, formatted by numpy a whole column at a time.

`"%.4f" % v` costs a fifth of a microsecond a number; a plan writes tens of millions of them. Here a column
becomes byte matrices side by side, one row a number, one byte a character, with zero bytes where a shorter
number has no character; the blocks of several columns side by side, with the zero bytes dropped, are the
lines of a CSV. Digits are looked up four at a time in tables, the sign, the point and the separator that
follows the number looked up with them. The text is the same as `%.Nf` gives, digit for digit: values whose
rounding the scaled product could get wrong (within a few ulps of a half) are rounded by Python's own
formatting.
"""

from __future__ import annotations

import functools

import numpy as np

GROUP = 4  # digits looked up at once
# Above this the scaled value no longer holds every integer exactly.
_EXACT_LIMIT = float(2 ** 52)
# Scaling by a power of ten rounds by at most half an ulp (1.1e-16 of the value): a value farther than this
# from a half rounds the same scaled or not.
_DOUBT = 1e-15


@functools.cache
def _digits(width: int) -> np.ndarray:
    """Row i: the `width` digits of i, zero-padded."""
    return np.frombuffer("".join(f"{i:0{width}d}" for i in range(10 ** width)).encode(),
                         dtype=np.uint8).reshape(-1, width)


@functools.cache
def _table(width: int, kind: str, before: bytes = b"", after: bytes = b"") -> np.ndarray:
    """Row i: the digits of i between `before` and `after`. kind "padded": all `width` digits; "bare": no
    leading zeros (0 is "0"); "leading": no leading zeros and nothing for 0; "signed-bare" and
    "signed-leading": rows 10**width + i the same after a minus sign. Zero bytes where a row is shorter."""
    digits = _digits(width).copy()
    if kind != "padded":
        place = np.arange(width - 1, -1, -1)  # the power of ten of each column
        count = np.array([len(str(i)) for i in range(10 ** width)])
        digits[place[None, :] >= count[:, None]] = 0
        if kind.endswith("leading"):
            digits[0] = 0
    if kind.startswith("signed"):
        sign = np.repeat(np.array([0, ord("-")], dtype=np.uint8), 10 ** width)[:, None]
        digits = np.hstack([sign, np.vstack([digits, digits])])
    rows = digits.shape[0]
    return np.hstack([np.frombuffer(before, dtype=np.uint8)[None, :].repeat(rows, axis=0), digits,
                      np.frombuffer(after, dtype=np.uint8)[None, :].repeat(rows, axis=0)])


def formattable(values: np.ndarray, decimals: int) -> bool:
    """Whether fixed_point can format these values (finite, and not too large to scale exactly)."""
    scaled = np.abs(values) * 10.0 ** decimals
    return bool(np.all(np.isfinite(scaled)) and (scaled.size == 0 or scaled.max() < _EXACT_LIMIT))


def fixed_point(values: np.ndarray, decimals: int, after: bytes = b"") -> list[np.ndarray]:
    """Byte blocks (rows, width) whose rows side by side spell f"{v:.{decimals}f}" + after for every value
    (see `formattable`; decimals >= 1), with zero bytes where a number is shorter than the longest."""
    values = np.asarray(values, dtype=float)
    scaled = np.abs(values) * 10.0 ** decimals
    digits = np.rint(scaled).astype(np.int64)
    for i in np.flatnonzero(np.abs(scaled - np.floor(scaled) - 0.5) <= _DOUBT * scaled).tolist():
        digits[i] = int(f"{abs(float(values[i])):.{decimals}f}".replace(".", ""))
    whole, fraction = _divmod(digits, 10 ** decimals)
    rest, group = _divmod(whole, 10 ** GROUP)
    groups = [group]  # of the whole part, least significant first
    while rest.any():
        rest, group = _divmod(rest, 10 ** GROUP)
        groups.append(group)
    groups.reverse()
    # The sign goes with the most significant group: dropping the zero bytes puts it before the first digit.
    signed = groups[0] + np.signbit(values) * 10 ** GROUP
    blocks = [np.take(_table(GROUP, "signed-bare" if len(groups) == 1 else "signed-leading"), signed, axis=0)]
    higher = groups[0] != 0  # some more significant group is not zero
    for i, group in enumerate(groups[1:], start=2):
        bare = np.take(_table(GROUP, "bare" if i == len(groups) else "leading"), group, axis=0)
        blocks.append(np.where(higher[:, None], np.take(_table(GROUP, "padded"), group, axis=0), bare))
        higher |= group != 0
    left = decimals
    while left:  # the fraction's digits, most significant first, after the point and before `after`
        width = left % GROUP or GROUP
        table = _table(width, "padded", b"." if left == decimals else b"", after if left == width else b"")
        left -= width
        high, fraction = _divmod(fraction, 10 ** left)
        blocks.append(np.take(table, high, axis=0))
    return blocks


def _divmod(a: np.ndarray, b: int) -> tuple[np.ndarray, np.ndarray]:
    """np.divmod for non-negative integers, by one division (numpy's integer remainder is the slow part)."""
    quotient = a // b
    return quotient, a - quotient * b
