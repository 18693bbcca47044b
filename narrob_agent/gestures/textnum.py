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

import mmap

import numpy as np

from narrob_agent.gestures.parallel import each

__all__ = ["delimited_columns"]

_U = np.uint64
_HIGH = _U(0x8080808080808080)
_ZEROS = _U(0x3030303030303030)
_BIT4 = _U(0x1010101010101010)
_NINE_UP = _U(0x7676767676767676)   # + this sets a byte's top bit when the byte (below 0x80) is above 9
_ONE, _THREE, _FOUR, _FIFTY_TWO = _U(1), _U(3), _U(4), _U(52)
#: The bytes a file of numbers may hold besides its separator (checked once, before any decoding).
_NUMBER_BYTES = b"0123456789.-+eE\n"

#: Text read per block (whole lines): the arrays stay in the processor's cache.
_BLOCK_BYTES = 1 << 20
#: Fields decoded at once (temporaries of half a megabyte: they stay in the 2 MB cache, and a
#: block takes few numpy calls, so two threads seldom wait for the interpreter lock).
_CHUNK = 1 << 16


def _masks() -> tuple[np.ndarray, ...]:
    """By a field's length (0..16 characters after its sign): the bytes of its two 8-byte words
    that are the field's (the field ends the second word)."""
    keep = [(1 << (8 * length)) - 1 << (8 * (16 - length)) for length in range(17)]
    return np.array([k & (2 ** 64 - 1) for k in keep], np.uint64), np.array([k >> 64 for k in keep], np.uint64)


_KEEP_LO, _KEEP_HI = _masks()


def _point_tables() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What turns a field's digits (the point read as a 0) into its value, by the exponent of
    the point's flag bit as a double (``>> 52``), plus 2048 for a minus sign: the point at flag
    bit p (8j + 4 for byte j of the second word, 8j for byte j of the first) leaves d decimals;
    the digits above it are ``floor(whole / 10**(d+1))``, taken out 9 * 10**d times (the 0
    was one place too many), and the integer is divided by +-10**d. No point: no flag bit
    (exponent 0): nothing taken out, divided by +-1."""
    scale, nine, power = np.full(4096, 1e17), np.zeros(4096), np.ones(4096)
    for bit in range(0, 64, 4):
        decimals = 7 - (bit - 4) // 8 if bit % 8 else 15 - bit // 8
        at = 1023 + bit
        scale[at], nine[at], power[at] = 10.0 ** (decimals + 1), 9 * 10.0 ** decimals, 10.0 ** decimals
    scale[2048:], nine[2048:], power[2048:] = scale[:2048], nine[:2048], -power[:2048]
    return scale, nine, power


_SCALE, _NINE, _POWER = _point_tables()


def _digits8(x: np.ndarray) -> np.ndarray:
    """The value of eight digits 0..9 in the bytes of each uint64 (the first in the lowest byte)."""
    x = (x * _U(2561)) >> _U(8)
    x = ((x & _U(0x00FF00FF00FF00FF)) * _U(6553601)) >> _U(16)
    return ((x & _U(0x0000FFFF0000FFFF)) * _U(42949672960001)) >> _U(32)


def _decode(b: np.ndarray, windows: np.ndarray, start: np.ndarray, end: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Values of the fields ``b[start:end]`` (each ending at byte 16 or later, made of
    :data:`_NUMBER_BYTES` only), and a mask of those this cannot decode exactly (more than 15
    characters after the sign, no digit, a second point or sign, an exponent)."""
    neg = b[start] == 45
    length = end - start - neg
    size = np.minimum(length, 16)
    # The 16 bytes that end with the field (one gather), as two little-endian words; the
    # bytes before it 0.
    both = windows[end - 16].view("<u8")
    keep_lo, keep_hi = _KEEP_LO.take(size), _KEEP_HI.take(size)
    lo = both[0::2] & keep_lo
    hi = both[1::2] & keep_hi
    # Bit 4 set on each byte with bit 5 set and bit 4 clear: the point (and '-', '+', 'e',
    # which are no digits below either way).
    dot_lo = (lo >> _ONE) & ~lo & _BIT4
    dot_hi = (hi >> _ONE) & ~hi & _BIT4
    lo += dot_lo >> _THREE               # '.' + 2 is '0'
    hi += dot_hi >> _THREE
    lo ^= keep_lo & _ZEROS               # digits become 0..9, the bytes before the field stay 0
    hi ^= keep_hi & _ZEROS
    flag = dot_hi | (dot_lo >> _FOUR)    # the point as one bit (two for two points)
    wrong = ((lo + _NINE_UP) | (hi + _NINE_UP)) & _HIGH | (flag & (flag - _ONE))
    odd = (wrong != 0) | ((length - 1).view(np.uint64) > 14) | (length <= (flag != 0))   # "." and "-" alone
    at = (flag.astype(np.float64).view(np.uint64) >> _FIFTY_TWO).astype(np.intp) + neg * 2048
    # All exact below 2**53: the integer of up to 15 digits, then one correctly rounded division.
    whole = (_digits8(lo) * _U(100_000_000) + _digits8(hi)).astype(np.float64)
    left = np.floor(whole / _SCALE.take(at))
    return (whole - left * _NINE.take(at)) / _POWER.take(at), odd


def delimited_columns(data: bytes | mmap.mmap, sep: bytes, columns: list[int], width: int,
                      start: int = 0, row_width: int | None = None) -> np.ndarray | None:
    """The ``columns`` of every line of ``data[start:]`` (text of ``width`` numbers a line
    separated by ``sep``, an optional trailing separator), as an (n lines, len(columns))
    array; None when the text is not that regular (the caller reads it another way).

    ``data`` may be a file mapped into memory; from ``start`` it must not hold a header
    (that is the caller's to skip); blank lines at its end are allowed. With ``row_width``
    each row has that many values, the columns' followed by NaN (room the caller lays its
    own arrays in: they are then views, not copies).
    """
    end = len(data)
    while end > start and data[end - 1] in b" \t\r\n":
        end -= 1
    if end <= start or len(sep) != 1 or not hasattr(np, "bitwise_count") or data[end:].strip(b"\n"):
        return None
    if sep in _NUMBER_BYTES:
        return None
    text = data if end < len(data) else bytes(data) + b"\n"   # every line ends with a newline
    b = np.frombuffer(text, np.uint8, count=end + 1)
    padded = text if len(text) >= 32 else bytes(text) + bytes(32)   # room for a first field's window
    # The 16 bytes from every offset (a view, not a copy).
    windows = np.ndarray((len(padded) - 15,), dtype="V16", buffer=padded, strides=(1,))
    cols = np.asarray(columns, dtype=np.intp)
    allowed = _NUMBER_BYTES + sep
    # Blocks of whole lines: every array made here stays small (no fresh pages to fault in).
    bounds = []
    lo = start
    while lo <= end:
        hi = text.find(b"\n", min(lo + _BLOCK_BYTES, end)) + 1
        bounds.append((lo, hi))
        lo = hi
    # The lines of each block first (a quick count), so that every block writes its rows
    # straight into one array: no second copy of the numbers, no fresh pages for it.
    counts = each(bounds, lambda span: int(np.count_nonzero(b[span[0]:span[1]] == 10)))
    if not counts:
        return None
    firsts = np.cumsum([0] + counts).tolist()
    values = np.empty((firsts[-1], max(row_width or 0, len(cols))))
    # The blocks share nothing: on threads when processors are idle.
    done = each(range(len(bounds)), lambda i: _block(b, windows, text, *bounds[i], sep[0], width, cols, allowed,
                                                     values[firsts[i]:firsts[i + 1]]))
    return None if done is None else values


def _block(b: np.ndarray, windows: np.ndarray, text: bytes | mmap.mmap, lo: int, hi: int, sep: int, width: int,
           cols: np.ndarray, allowed: bytes, values: np.ndarray) -> bool | None:
    """:func:`delimited_columns` for the whole lines in ``b[lo:hi]``, written into ``values``
    (one row a line); None when the lines are not regular."""
    # Only the bytes of numbers, the separator and newlines (one pass in C, a block at a time:
    # it holds the interpreter lock, and another block's decoding goes on meanwhile).
    if text[lo:hi].translate(None, allowed):
        return None
    part = b[lo:hi]
    # Offsets in the block until the used fields are picked (a pass less over all separators).
    cuts = np.flatnonzero(part == sep)
    n = len(values)
    per = len(cuts) // n if n else 0
    if per == 0 or len(cuts) != n * per:
        return None
    grid = cuts.reshape(n, per)
    if per == width:   # a separator ends every line: the newlines are right after the last ones
        lines = grid[:, -1] + 1
        if not (part[lines] == 10).all():
            return None
    else:
        lines = np.flatnonzero(part == 10)
    starts = np.empty(n, np.intp)
    starts[0], starts[1:] = 0, lines[:-1] + 1
    # Every line holds exactly ``per`` separators, all trailing or none.
    if not ((grid[:, 0] >= starts) & (grid[:, -1] < lines)).all():
        return None
    trailing = grid[:, -1] == lines - 1
    if (per if trailing[0] else per + 1) != width or not (trailing == trailing[0]).all():
        return None
    # Field c lies between separators c - 1 and c (the line's start before the first, its end after the last).
    s = grid[:, np.maximum(cols - 1, 0)] + (lo + 1)
    s[:, cols == 0] = starts[:, None] + lo
    e = grid[:, np.minimum(cols, per - 1)] + lo
    e[:, cols == per] = lines[:, None] + lo
    # The first bytes of the text have no 16-byte window before them: such fields go to float.
    first = e < 16 if lo < 16 else None
    # Columns of one character (tracking states) are read straight; the others are decoded.
    short = ((e - s) == 1).all(0)
    odd = np.zeros(s.shape, bool)
    if values.shape[1] > len(cols):
        values[:, len(cols):] = np.nan
    # Usually the one-character columns come first or last: slices then, not gathers.
    count = int(short.sum())
    split = len(cols) - count
    general: slice | np.ndarray
    single: slice | np.ndarray
    if short[split:].all():
        general, single = slice(0, split), slice(split, len(cols))
    elif short[:count].all():
        general, single = slice(count, len(cols)), slice(0, count)
    else:
        general, single = np.flatnonzero(~short), np.flatnonzero(short)
    if count:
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
            value[cut], bad[cut] = _decode(b, windows, start[cut], stop[cut])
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
            values[:, :len(cols)][odd] = [float(text[a:z]) for a, z in zip(firsts, lasts)]
        except ValueError:
            return None
    return True
