"""The vectorised number reader gives exactly what ``float`` gives, or declines."""

import numpy as np
import pytest

from narrob_agent.gestures.textnum import delimited_columns

pytestmark = pytest.mark.skipif(not hasattr(np, "bitwise_count"), reason="needs numpy 2 (bitwise_count)")


def _numbers(rng, n):
    """Numbers written the ways files write them: %g, fixed decimals, integers, signs, exponents."""
    out = []
    for _ in range(n):
        kind = rng.integers(8)
        x = float(rng.normal() * 10.0 ** rng.integers(-6, 9))
        out.append({0: f"{x:g}", 1: f"{x:.6f}", 2: f"{x:.9g}", 3: str(int(x)), 4: repr(x),
                    5: f"{x:.15g}", 6: f"{x:e}", 7: f"{abs(x):.3f}"}[int(kind)])
    return out


def test_every_column_equals_float_of_its_text():
    rng = np.random.default_rng(3)
    rows = [_numbers(rng, 7) for _ in range(3000)]
    rows += [["0", "-0", "1.", ".5", "-.5", "123456789012345", "0.000000000000001"]]
    for trailing in ("", ","):
        text = "".join(",".join(r) + trailing + "\n" for r in rows).encode()
        got = delimited_columns(text, b",", list(range(7)), 7)
        want = np.array([[float(v) for v in r] for r in rows])
        assert got is not None and got.shape == want.shape
        assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))
    spaced = "".join(" ".join(r) + "\n" for r in rows).encode()
    assert np.array_equal(delimited_columns(spaced, b" ", [6, 0, 3], 7), want[:, [6, 0, 3]])


def test_irregular_text_is_declined():
    good = b"1,2.5,3\n4,-5,6\n"
    assert delimited_columns(good, b",", [0, 1, 2], 3).tolist() == [[1, 2.5, 3], [4, -5, 6]]
    assert delimited_columns(good + b"\n\n", b",", [1], 3).tolist() == [[2.5], [-5]]   # blank lines at the end
    for bad in (b"1,2,3\n4,5\n", b"1,2,3\n\n4,5,6\n", b"1,2,3\r\n4,5,6\r\n", b"1,x,3\n", b"1,,3\n", b"1,2-3,4\n",
                b"1,2.3.4,5\n", b"1,-,3\n", b"1,.,3\n", b"1,nan,3\n", b"1,2,3,\n4,5,6\n", b"1,2,3\n4,5,6,7\n",
                b"1,1e,3\n", b"1," + b"1" * 40 + b"x,3\n", b""):
        assert delimited_columns(bad, b",", [0, 1, 2], 3) is None, bad
    assert delimited_columns(good, b",", [0, 1, 2], 4) is None          # not the width asked for
    long = b"1," + b"1" * 30 + b",3\n"                                   # more than 15 digits: float reads it
    assert delimited_columns(long, b",", [1], 3).tolist() == [[float("1" * 30)]]


def test_real_kinect_v2_recordings_read_as_the_line_by_line_reader_reads_them(shared_dir):
    from narrob_agent.gestures import open_source
    from narrob_agent.gestures.skeleton import stack_frames
    from narrob_agent.gestures.sources import KINECT2_INDEX, _regular_rows

    files = sorted((shared_dir / "data" / "kinect2-labanotation").glob("*.csv"))
    assert files
    for path in files:
        assert _regular_rows(path.read_bytes(), 0, ",", 25, KINECT2_INDEX) is not None   # the quick path took it
        fast = open_source(f"kinect2:{path}", keep_untracked=True).arrays()
        slow = stack_frames(open_source(f"kinect2:{path}", keep_untracked=True))
        assert len(fast[0]) > 100 and all(np.array_equal(a, b) for a, b in zip(fast, slow)), path.name


def test_many_blocks_read_on_threads_give_the_same_values(monkeypatch):
    from narrob_agent.gestures import parallel, textnum

    monkeypatch.setattr(textnum, "_BLOCK_BYTES", 256)   # some hundred blocks, shared by the threads
    monkeypatch.setattr(parallel, "idle_processors", lambda: 3)
    rng = np.random.default_rng(5)
    rows = [_numbers(rng, 5) for _ in range(4000)]
    text = "".join(",".join(r) + ",\n" for r in rows).encode()
    want = np.array([[float(r[c]) for c in (4, 0, 2)] for r in rows])
    got = delimited_columns(text, b",", [4, 0, 2], 5)
    assert got is not None and np.array_equal(got, want)
    monkeypatch.setattr(textnum, "_BLOCK_BYTES", 1 << 20)
    monkeypatch.setattr(textnum, "_CHUNK", 100)           # a block's fields decoded in many chunks
    assert np.array_equal(delimited_columns(text, b",", [4, 0, 2], 5), want)
    lines = text.splitlines(keepends=True)
    for at in (1, len(lines) // 2, len(lines) - 1):   # one bad line anywhere: the whole text is declined
        assert delimited_columns(b"".join(lines[:at] + [b"1,2,3-,4,5,\n"] + lines[at + 1:]), b",", [2], 5) is None


def test_rows_can_leave_room_after_the_columns():
    text = b"2,10.5,1,-3.25\n0,11.5,2,4\n"
    got = delimited_columns(text, b",", [0, 2, 1, 3], 4, row_width=6)      # one-character columns first
    assert got.shape == (2, 6) and got[:, :4].tolist() == [[2, 1, 10.5, -3.25], [0, 2, 11.5, 4]]
    assert np.isnan(got[:, 4:]).all()
    assert delimited_columns(text, b",", [1, 0, 3, 2], 4).tolist() == [[10.5, 2, -3.25, 1], [11.5, 0, 4, 2]]
