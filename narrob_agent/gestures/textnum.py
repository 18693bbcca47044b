"""Decimal numbers in delimited text, parsed with numpy a whole file at once.

``narrob map`` spends most of its time reading Kinect text (a 75 MB file holds 105,000
frames). :func:`delimited_columns` finds the separators of a regular file (the same number
of fields on every line) with two byte scans, then decodes the wanted fields eight
characters at a time inside 64-bit integers: a field is read as the 16 bytes that end at its
last character, the bytes before it are made ``'0'``, the point is found and made ``'0'`` too,
the digits are summed in three multiplications, and the number is the integer of its digits
divided by a power of ten. For up to 15 digits both are exact doubles, so the division
rounds exactly as ``float(text)`` does: the result is bit for bit the same.

Anything else (another separator count on some line, letters, a field of more than 15
characters, an exponent) is either decoded with ``float`` one field at a time (a few
fields) or answered with None, and the caller reads the file its slower way, which also
names the line of any error.
"""

from __future__ import annotations

import numpy as np

__all__ = ["delimited_columns"]

_U = np.uint64
_ZEROS = _U(0x3030303030303030)
_DOTS = _U(0x2E2E2E2E2E2E2E2E)
_ONES = _U(0x0101010101010101)
_HIGH = _U(0x8080808080808080)
_ONE, _THREE, _SIX = _U(1), _U(3), _U(6)


def _byte_masks(keep_bytes: int) -> tuple[int, int]:
    """(lo, hi) masks keeping the last ``keep_bytes`` of a 16-byte window."""
    junk = 16 - keep_bytes
    low = (1 << (8 * junk)) - 1          # the junk bytes of the 128-bit window
    return ~low & (2**64 - 1), ~(low >> 64) & (2**64 - 1)


# By field length 0..16: what to keep of the window's two words, and the '0's that fill the rest.
_KEEP = np.array([_byte_masks(k) for k in range(17)], dtype=np.uint64)
_KEEP_LO, _KEEP_HI = _KEEP[:, 0].copy(), _KEEP[:, 1].copy()
_FILL_LO, _FILL_HI = ~_KEEP_LO & _ZEROS, ~_KEEP_HI & _ZEROS
# By decimals 0..15, and 16 for a number without a point: the power of ten of the point's
# place and of the decimals (a point-less number is taken as it is).
_SCALE = np.append(10.0 ** np.arange(1, 17), 1e300)
_POW10 = np.append(10.0 ** np.arange(16), 1.0)
#: Bytes the fast path accepts (with the separator); anything else sends the file the slow way.
_NUMBER_BYTES = b"0123456789.-+eE\n"
#: Fields decoded per block: the temporaries stay in the processor's cache.
_BLOCK = 1 << 14


def _digits8(x: np.ndarray) -> np.ndarray:
    """The value of eight ASCII digits in each uint64 (the first character in the lowest byte)."""
    x = ((x & _U(0x0F0F0F0F0F0F0F0F)) * _U(2561)) >> _U(8)
    x = ((x & _U(0x00FF00FF00FF00FF)) * _U(6553601)) >> _U(16)
    return ((x & _U(0x0000FFFF0000FFFF)) * _U(42949672960001)) >> _U(32)


def _zero_bytes(t: np.ndarray) -> np.ndarray:
    """0x80 in each byte of ``t`` that is zero (exact for the lowest; the characters allowed
    here never make a false one above it)."""
    return (t - _ONES) & ~t & _HIGH


def _decode(b: np.ndarray, words: np.ndarray, start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Values of the fields ``b[start:end]`` (each ending at byte 16 or later), and a mask of
    those this cannot decode exactly (more than 15 characters after the sign, no digit, a
    second point or sign)."""
    neg = b[start] == 45
    length = end - start - neg
    odd = (length - 1).astype(np.uint64) > 14
    lo, hi = words[end - 16], words[end - 8]
    lo &= _KEEP_LO.take(length, mode="clip")
    lo |= _FILL_LO.take(length, mode="clip")
    hi &= _KEEP_HI.take(length, mode="clip")
    hi |= _FILL_HI.take(length, mode="clip")
    dot_lo, dot_hi = _zero_bytes(lo ^ _DOTS), _zero_bytes(hi ^ _DOTS)
    lo += dot_lo >> _SIX               # '.' + 2 is '0'
    hi += dot_hi >> _SIX
    # Bytes after the point: from the bits above its 0x80; 16 stands for "no point".
    above = np.bitwise_count(~(dot_lo - _ONE)) + np.bitwise_count(~(dot_hi - _ONE))
    pointed = (dot_lo | dot_hi) != 0
    decimals = ((above + (dot_lo != 0) * 64) >> 3).astype(np.intp) + (~pointed) * 16
    # What is left must be digits: a '-' (the only other byte here) or a second point is not.
    odd |= ((((lo - _ZEROS) & ~lo) | ((hi - _ZEROS) & ~hi)) & _HIGH) != 0
    odd |= (np.bitwise_count(dot_lo) + np.bitwise_count(dot_hi)) > 1
    odd |= length <= pointed           # "." and "-" alone
    whole = _digits8(lo).astype(float) * 1e8 + _digits8(hi).astype(float)
    # ``whole`` reads the point as a 0 digit: take it out (all exact: below 2**53).
    scale = _SCALE.take(decimals)
    left = np.floor(whole / scale)
    power = _POW10.take(decimals)
    value = (left * power + (whole - left * scale)) / power
    return np.where(neg, -value, value), odd


def delimited_columns(data: bytes, sep: bytes, columns: list[int], width: int) -> np.ndarray | None:
    """The ``columns`` of every line of ``data`` (text of ``width`` numbers a line separated by
    ``sep``, an optional trailing separator), as an (n lines, len(columns)) array; None when
    the text is not that regular (the caller reads it another way).

    ``data`` must not start with a header; blank lines at its end are allowed.
    """
    end = len(data)
    while end and data[end - 1] in b" \t\r\n":
        end -= 1
    if not end or len(sep) != 1 or not hasattr(np, "bitwise_count") or data[end:].strip(b"\n"):
        return None
    text = data if end < len(data) else data + b"\n"   # every line ends with a newline
    if text.translate(None, _NUMBER_BYTES + sep):
        return None
    b = np.frombuffer(text, np.uint8, count=end + 1)
    lines = np.flatnonzero(b == 10)
    cuts = np.flatnonzero(b == sep[0])
    n = len(lines)
    if len(cuts) % n:
        return None
    per = len(cuts) // n
    grid = cuts.reshape(n, per)
    starts = np.empty(n, np.intp)
    starts[0], starts[1:] = 0, lines[:-1] + 1
    # Every line holds exactly ``per`` separators, all trailing or none.
    if per == 0 or not ((grid[:, 0] >= starts) & (grid[:, -1] < lines)).all():
        return None
    trailing = grid[:, -1] == lines - 1
    if trailing.any() and not trailing.all():
        return None
    if (per if trailing[0] else per + 1) != width or max(columns) >= width:
        return None
    # Every 8 bytes from every offset, as little-endian integers (a view, not a copy).
    padded = text if len(text) >= 32 else text + bytes(32)   # room for a first field's window
    words = np.ndarray((len(padded) - 7,), dtype="<u8", buffer=padded, strides=(1,))
    forced = _exponent_fields(text, lines, grid, columns)
    if forced is False:
        return None
    out = np.empty((n, len(columns)))
    cols = np.asarray(columns, dtype=np.intp)
    rows_per_block = max(1, _BLOCK // len(columns))
    bounds = np.empty((min(n, rows_per_block), per + 2), np.intp)
    for lo in range(0, n, rows_per_block):
        hi = min(n, lo + rows_per_block)
        # The separators around each field: field c lies between bounds[:, c] and bounds[:, c + 1].
        edge = bounds[:hi - lo]
        edge[:, 0] = starts[lo:hi] - 1
        edge[:, 1:per + 1] = grid[lo:hi]
        edge[:, per + 1] = lines[lo:hi]
        s, e = edge[:, cols] + 1, edge[:, cols + 1]
        if lo == 0 and e.min() < 16:          # the first bytes have no 16-byte window before them
            odd_first = e < 16
            e = np.where(odd_first, 16, e)
        else:
            odd_first = None
        # Columns of one character (tracking states) are read straight; the others are decoded.
        short = ((e - s) == 1).all(0) if odd_first is None else np.zeros(len(cols), bool)
        values = np.empty(s.shape)
        odd = np.zeros(s.shape, bool)
        if short.any():
            digit = b[s[:, short]] - np.uint8(48)
            values[:, short] = digit
            odd[:, short] = digit > 9
        if not short.all():
            general = ~short
            v, o = _decode(b, words, s[:, general].ravel(), e[:, general].ravel())
            values[:, general] = v.reshape(hi - lo, -1)
            odd[:, general] = o.reshape(hi - lo, -1)
        if odd_first is not None:
            odd |= odd_first
            e = edge[:, cols + 1]
        if forced is not None:
            odd |= forced[lo:hi]
        if odd.any():
            for r, k in zip(*np.nonzero(odd)):
                field = text[s[r, k]:e[r, k]]
                try:
                    values[r, k] = float(field) if field.strip() == field and field else np.nan
                except ValueError:
                    return None
                if not field or values[r, k] != values[r, k]:
                    return None
        out[lo:hi] = values
    return out


#: More exponents than this (a file written in scientific notation): read another way.
_MAX_EXPONENTS = 50_000


def _exponent_fields(text: bytes, lines: np.ndarray, grid: np.ndarray, columns: list[int]):
    """(n, len(columns)) True for the wanted fields written with an exponent or a plus sign
    (``float`` reads those), None when there are none, False when there are too many."""
    found: list[int] = []
    for char in (b"e", b"E", b"+"):
        at = text.find(char)
        while at >= 0:
            found.append(at)
            if len(found) > _MAX_EXPONENTS:
                return False
            at = text.find(char, at + 1)
    if not found:
        return None
    where = np.array(found)
    rows = np.searchsorted(lines, where)
    fields = (grid[rows] < where[:, None]).sum(1)
    forced = np.zeros((len(lines), len(columns)), bool)
    index = {c: k for k, c in enumerate(columns)}
    for row, field in zip(rows.tolist(), fields.tolist()):
        if field in index:
            forced[row, index[field]] = True
    return forced
