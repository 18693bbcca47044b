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
_ALL = _U(0xFFFFFFFFFFFFFFFF)
_ABOVE_NINE = _U(0x4646464646464646)   # + this sets a byte's top bit when the byte is above '9'
_ONE, _SIX, _SIXTY_FOUR = _U(1), _U(6), _U(64)


#: By decimals 0..15: the power of ten the digits are divided by.
_POW10 = 10.0 ** np.arange(16)
#: Text read per block (whole lines): the arrays stay in the processor's cache.
_BLOCK_BYTES = 1 << 20
#: Fields decoded at once (a few hundred kB of temporaries: they stay in the cache).
_CHUNK = 1 << 14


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
    second point or sign, an exponent)."""
    neg = b[start] == 45
    length = end - start - neg
    odd = (length - 1).astype(np.uint64) > 14
    # The 16 bytes that end with the field, as two little-endian words.
    lo, hi = words[end - 16], words[end - 8]
    # Bytes before the field (16 - length of them) become '0'.
    junk = ((16 - length) * 8).astype(np.uint64)
    keep = _ALL << np.minimum(junk, _SIXTY_FOUR)       # numpy shifts by 64 or more give 0
    lo &= keep
    lo |= _ZEROS & ~keep
    keep = _ALL << (np.maximum(junk, _SIXTY_FOUR) - _SIXTY_FOUR)
    hi &= keep
    hi |= _ZEROS & ~keep
    dot_lo, dot_hi = _zero_bytes(lo ^ _DOTS), _zero_bytes(hi ^ _DOTS)
    lo += dot_lo >> _SIX               # '.' + 2 is '0'
    hi += dot_hi >> _SIX
    # Bytes after the point: the bits above its 0x80 (and all of the second word's when the
    # point is in the first).
    first = dot_lo != 0
    above = np.bitwise_count(~(dot_lo - _ONE)) + np.bitwise_count(~(dot_hi - _ONE))
    decimals = ((above + first * 64) >> 3).astype(np.intp)
    pointed = first | (dot_hi != 0)
    # What is left must be digits: bytes below '0' ('-', '+') or above '9' (an exponent) are
    # not (``float`` reads those fields), nor is a second point.
    wrong = ((lo - _ZEROS) & ~lo) | ((hi - _ZEROS) & ~hi) | (lo + _ABOVE_NINE) | (hi + _ABOVE_NINE) | lo | hi
    odd |= (wrong & _HIGH) != 0
    odd |= (np.bitwise_count(dot_lo) + np.bitwise_count(dot_hi)) > 1
    odd |= length <= pointed           # "." and "-" alone
    whole = _digits8(lo).astype(float) * 1e8 + _digits8(hi).astype(float)
    # ``whole`` read the point as a 0 digit: take it out (all exact: below 2**53).
    power = _POW10.take(decimals)
    scale = power * 10.0
    left = np.floor(whole / scale)
    value = np.where(pointed, (left * power + (whole - left * scale)) / power, whole)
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
    b = np.frombuffer(text, np.uint8, count=end + 1)
    padded = text if len(text) >= 32 else text + bytes(32)   # room for a first field's window
    # Every 8 bytes from every offset, as little-endian integers (a view, not a copy).
    words = np.ndarray((len(padded) - 7,), dtype="<u8", buffer=padded, strides=(1,))
    cols = np.asarray(columns, dtype=np.intp)
    parts = []
    lo = 0
    # Blocks of whole lines: every array made here stays small (no fresh pages to fault in).
    while lo <= end:
        hi = text.find(b"\n", min(lo + _BLOCK_BYTES, end)) + 1
        got = _block(b, words, text, lo, hi, sep[0], width, cols)
        if got is None:
            return None
        parts.append(got)
        lo = hi
    return np.concatenate(parts) if len(parts) > 1 else parts[0]


def _block(b: np.ndarray, words: np.ndarray, text: bytes, lo: int, hi: int, sep: int, width: int,
           cols: np.ndarray) -> np.ndarray | None:
    """:func:`delimited_columns` for the whole lines in ``b[lo:hi]``."""
    part = b[lo:hi]
    # Only the bytes of numbers: '+' to '9' but '/', newlines, the separator, 'e' and 'E'.
    allowed = ((part - np.uint8(43)) <= 14) & (part != 47)
    if sep != 44:
        allowed &= part != 44
    allowed |= (part == 10) | (part == sep) | ((part | np.uint8(32)) == 101)
    if not allowed.all():
        return None
    cuts = np.flatnonzero(part == sep) + lo
    n = int(np.count_nonzero(part == 10))
    per = len(cuts) // n if n else 0
    if per == 0 or len(cuts) != n * per:
        return None
    grid = cuts.reshape(n, per)
    if per == width:   # a separator ends every line: the newlines are right after the last ones
        lines = grid[:, -1] + 1
        if not (b[lines] == 10).all():
            return None
    else:
        lines = np.flatnonzero(part == 10) + lo
    starts = np.empty(n, np.intp)
    starts[0], starts[1:] = lo, lines[:-1] + 1
    # Every line holds exactly ``per`` separators, all trailing or none.
    if not ((grid[:, 0] >= starts) & (grid[:, -1] < lines)).all():
        return None
    trailing = grid[:, -1] == lines - 1
    if (per if trailing[0] else per + 1) != width or not (trailing == trailing[0]).all():
        return None
    # Field c lies between separators c - 1 and c (the line's start before the first, its end after the last).
    s = grid[:, np.maximum(cols - 1, 0)] + 1
    s[:, cols == 0] = starts[:, None]
    e = grid[:, np.minimum(cols, per - 1)]
    e[:, cols == per] = lines[:, None]
    # The first bytes of the text have no 16-byte window before them: such fields go to float.
    first = e < 16 if lo == 0 else None
    # Columns of one character (tracking states) are read straight; the others are decoded.
    short = ((e - s) == 1).all(0)
    values = np.empty(s.shape)
    odd = np.zeros(s.shape, bool)
    # Usually the one-character columns come last: slices then, not gathers.
    split = len(cols) - int(short.sum())
    if short[split:].all():
        general: slice | np.ndarray = slice(0, split)
        single: slice | np.ndarray = slice(split, None)
    else:
        general, single = ~short, short
    if split < len(cols):
        digit = b[s[:, single]] - np.uint8(48)
        values[:, single] = digit
        odd[:, single] = digit > 9
    if split:
        start, stop = s[:, general].ravel(), e[:, general].ravel()
        if first is not None:
            stop = np.maximum(stop, 16)
        value, bad = np.empty(len(start)), np.empty(len(start), bool)
        for at in range(0, len(start), _CHUNK):
            cut = slice(at, at + _CHUNK)
            value[cut], bad[cut] = _decode(b, words, start[cut], stop[cut])
        values[:, general] = value.reshape(n, -1)
        odd[:, general] = bad.reshape(n, -1)
    if first is not None:
        odd |= first & ~short
    if odd.any():
        # The few fields float reads (an exponent, many digits); an empty one or any other
        # text is not a number: the caller's slower reader names the line.
        firsts, lasts = s[odd].tolist(), e[odd].tolist()
        if any(a >= z for a, z in zip(firsts, lasts)):
            return None
        try:
            values[odd] = [float(text[a:z]) for a, z in zip(firsts, lasts)]
        except ValueError:
            return None
    return values
