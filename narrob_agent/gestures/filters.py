"""Smoothing and limits between the mapping and the robot.

:class:`LineOfBestFit` is the paper's smoother: per signal, the least-squares line through
the last ``k`` samples, read at the newest time (the tangent the signal would have without
its Gaussian noise). Before a sample enters the window it is checked against the line's
prediction: a jump larger than ``spike_threshold`` is a Kinect "spike" (a joint guessed wrong)
and is replaced by the last good sample, up to ``max_rejections`` frames in a row; a jump
that lasts longer is a real fast movement and the window restarts from it.

:class:`Limiter` enforces Pepper's joint limits and velocity limits, and holds the last
value for anything not finite, so nothing out of range or NaN is ever sent.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from narrob_agent.errors import NarrobError
from narrob_agent.robot.joints import JOINT_LIMITS, REST_POSE, VELOCITY_LIMITS


def _line_at(times: np.ndarray, values: np.ndarray, t: float) -> np.ndarray:
    """Least-squares line through (times, values[:, j]) for every column j, read at ``t``."""
    n = len(times)
    if n == 1:
        return values[0].copy()
    tm = times.mean()
    dt = times - tm
    var = float(dt @ dt)
    mean = values.mean(0)
    if var <= 1e-18:
        return mean
    slope = (dt @ (values - mean)) / var
    return mean + slope * (t - tm)


def _window_lines(times: np.ndarray, vals: np.ndarray, rows: np.ndarray, lo: np.ndarray,
                  hi: np.ndarray) -> np.ndarray:
    """:func:`_line_at` for many windows at once: for each row r, the line through samples
    ``[lo[r], hi[r])`` (at least one) read at ``times[rows[r]]``; (len(rows), m).

    The line's value is a weighted sum of the window's samples with weights from the times
    alone, ``1/c + (t_j - tm)(t - tm) / var``; times are taken relative to the reading time,
    so long recordings lose no precision (running sums of t^2 would).
    """
    cnt = hi - lo
    width = int(cnt.max()) if len(cnt) else 0
    out = np.zeros((len(rows), vals.shape[1]))
    if width == 0:
        return out
    # Rows whose windows are full and consecutive (all but the first few) work on slices:
    # one (rows,) array per place in the window, no gathers and no reductions along rows.
    full = np.flatnonzero(cnt == width)
    if len(full) and full[-1] - full[0] == len(full) - 1 and hi[full[-1]] - hi[full[0]] == len(full) - 1 \
            and rows[full[-1]] - rows[full[0]] == len(full) - 1:
        a, b = int(full[0]), int(full[-1]) + 1
        first, m, at = int(hi[a]) - width, b - a, int(rows[a])
        here = times[at:at + m]
        d = [times[first + j:first + j + m] - here for j in range(width)]
        tsum = d[0]
        for j in range(1, width):
            tsum = tsum + d[j]
        tm = tsum / width
        dc = [dj - tm for dj in d]
        var = dc[0] * dc[0]
        for j in range(1, width):
            var = var + dc[j] * dc[j]
        big = var > 1e-18
        part = out[a:b]
        term = np.empty_like(part)   # one buffer for the products (the first is written in place)
        with np.errstate(invalid="ignore", divide="ignore"):
            for j in range(width):
                weight = 1.0 / width + np.where(big, dc[j] * (0.0 - tm) / var, 0.0)
                np.multiply(weight[:, None], vals[first + j:first + j + m], out=part if j == 0 else term)
                if j:
                    part += term
        rest = np.r_[0:a, b:len(rows)]
        if len(rest):
            out[rest] = _window_lines_gathered(times, vals, rows[rest], lo[rest], hi[rest])
        return out
    return _window_lines_gathered(times, vals, rows, lo, hi)


def _window_lines_gathered(times: np.ndarray, vals: np.ndarray, rows: np.ndarray, lo: np.ndarray,
                           hi: np.ndarray) -> np.ndarray:
    """:func:`_window_lines` for any windows, by gathering their samples."""
    cnt = hi - lo
    width = int(cnt.max()) if len(cnt) else 0
    out = np.zeros((len(rows), vals.shape[1]))
    if width == 0:
        return out
    offsets = np.arange(width)
    cols = np.minimum(lo[:, None] + offsets, hi[:, None] - 1)      # the window's indices, padded
    used = offsets[None, :] < cnt[:, None]
    d = np.where(used, times[cols] - times[rows][:, None], 0.0)
    tm = d.sum(1) / cnt
    dc = np.where(used, d - tm[:, None], 0.0)
    var = (dc * dc).sum(1)
    with np.errstate(invalid="ignore", divide="ignore"):
        slope_w = np.where(var[:, None] > 1e-18, dc * (0.0 - tm)[:, None] / var[:, None], 0.0)
    weights = np.where(used, 1.0 / cnt[:, None] + slope_w, 0.0)
    for j in range(width):
        out += weights[:, j, None] * vals[cols[:, j]]
    return out


def _check_windows(wt: np.ndarray, wy: np.ndarray, count: np.ndarray, rejected: np.ndarray, t: np.ndarray,
                   y: np.ndarray, threshold: float, max_rejections: int, group: int):
    """One spike check of :class:`LineOfBestFit` for S windows at once (streaming is S = 1).

    ``wt`` (S, K) and ``wy`` (S, K, m) hold each window's samples right-aligned, zeros before
    them (``count`` samples, at least 2); ``t`` (S,) and ``y`` (S, m) are the new samples.
    Returns the cleaned samples, the new rejection counts, the spikes per row, the
    accepted jumps (S, m) and the windows with those signals restarted from the new level.
    Sums run in sample order, the same for any S, so the batch path equals streaming exactly.
    """
    size = wt.shape[1]
    used = np.arange(size) >= (size - count)[:, None]
    tsum = wt[:, 0]
    for j in range(1, size):
        tsum = tsum + wt[:, j]
    tm = tsum / count
    dt = np.where(used, wt - tm[:, None], 0.0)
    var = dt[:, 0] * dt[:, 0]
    ysum = wy[:, 0]
    for j in range(1, size):
        var = var + dt[:, j] * dt[:, j]
        ysum = ysum + wy[:, j]
    mean = ysum / count[:, None]
    cov = dt[:, 0, None] * (wy[:, 0] - mean)
    for j in range(1, size):
        cov = cov + dt[:, j, None] * (wy[:, j] - mean)
    with np.errstate(invalid="ignore", divide="ignore"):
        line = np.where((var > 1e-18)[:, None], mean + cov / var[:, None] * (t - tm)[:, None], mean)
    dev = np.abs(y - line)
    if group > 1:
        parts = dev.reshape(len(dev), -1, group)
        square = parts[..., 0] * parts[..., 0]
        for j in range(1, group):
            square = square + parts[..., j] * parts[..., j]
        dev = np.repeat(np.sqrt(square), group, axis=1)
    jump = dev > threshold
    spike = jump & (rejected < max_rejections)
    accepted = jump & ~spike
    # Hold the last good sample (an extrapolated line can wander during a spike).
    cleaned = np.where(spike, wy[:, -1], y)
    if accepted.any():
        # A jump that persisted: restart those signals' windows from the new level.
        wy = np.where(accepted[:, None, :] & used[:, :, None], cleaned[:, None, :], wy)
    return cleaned, np.where(spike, rejected + 1, 0), spike.sum(1), accepted, wy


#: The longest line-of-best-fit window (10 s at 30 frames/s); the paper's k is a handful.
MAX_K = 300


class LineOfBestFit:
    """The paper's line-of-best-fit smoother with spike rejection, streaming or batch.

    Parameters
    ----------
    k : samples in the window (the paper's k); 1 switches smoothing off.
    spike_threshold : a sample further than this from the window's prediction is a spike
        (None: no spike rejection). The unit is the signals' (radians for angles, metres
        when the pipeline cleans joint positions).
    max_rejections : after this many spikes in a row the new level is accepted.
    group_size : signals are checked for spikes in consecutive groups of this size, by the
        length of the group's deviation (3 for x, y, z of each joint).
    """

    def __init__(self, k: int = 5, spike_threshold: float | None = None, max_rejections: int = 2,
                 group_size: int = 1):
        if not 1 <= int(k) <= MAX_K:
            raise NarrobError(f"line of best fit: k must be 1 to {MAX_K} samples, not {k}")
        self.k = int(k)
        self.spike_threshold = spike_threshold
        self.max_rejections = max_rejections
        self.group_size = int(group_size)
        self.reset()

    def reset(self) -> LineOfBestFit:
        self._t: list[float] = []
        self._y: np.ndarray | None = None
        self._rejected: np.ndarray | None = None
        self._touched = False
        self.spikes_ = 0
        self.stretches_ = (np.zeros(0, int), np.zeros(0, int))
        return self

    def clean(self, t_s: float, values: Sequence[float] | np.ndarray) -> np.ndarray:
        """Spike-check one sample of every signal against the window's line, add it, return it cleaned."""
        y = np.array(values, dtype=float).reshape(-1)
        if self._y is None:
            self._y = np.empty((0, y.size))
            self._rejected = np.zeros(y.size, dtype=int)
        if len(self._t) >= 2 and self.spike_threshold is not None and self._rejected is not None:
            cleaned, rejected, spikes, accepted, window = _check_windows(
                np.array([self._t]), self._y[None], np.array([len(self._t)]), self._rejected[None],
                np.array([float(t_s)]), y[None], self.spike_threshold, self.max_rejections, self.group_size)
            y, self._rejected, self._y = cleaned[0], rejected[0], window[0]
            self.spikes_ += int(spikes[0])
            self._touched = bool(spikes[0] or accepted.any())
        self._t.append(float(t_s))
        self._y = np.vstack([self._y, y])[-self.k:]
        self._t = self._t[-self.k:]
        return y

    def update(self, t_s: float, values: Sequence[float] | np.ndarray) -> np.ndarray:
        """Add one sample of every signal; return the smoothed values at ``t_s``."""
        y = self.clean(t_s, values)
        return _line_at(np.array(self._t), self._y if self._y is not None else y[None], t_s)

    def clean_batch(self, times_s: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Batch :meth:`clean` over a sequence (n,) x (n, m), from a reset state.

        Vectorised check first: where no sample strays from the line through the raw samples
        before it, streaming would replace nothing and the raw values are the answer; from
        each sample that does, the samples are cleaned one by one, exactly as streaming does,
        until the window is raw again. ``stretches_`` then holds where those runs began and
        ended (first and one-past-last sample): outside them the window is raw.
        """
        times = np.asarray(times_s, dtype=float)
        vals = np.asarray(values, dtype=float).reshape(len(times), -1)
        self.reset()
        n = len(times)
        if self.spike_threshold is None or n < 3:
            return vals.copy()
        starts = np.flatnonzero(self._jump_flags(times, vals))
        out = vals.copy()
        spikes, stretches = self._clean_stretches(times, vals, starts, out) if len(starts) else (0, self.stretches_)
        self.reset()
        self.spikes_ = spikes
        self.stretches_ = stretches
        return out

    def _clean_stretches(self, times: np.ndarray, vals: np.ndarray, starts: np.ndarray,
                         out: np.ndarray) -> tuple[int, tuple[np.ndarray, np.ndarray]]:
        """Streaming's cleaning from each flagged sample on, all stretches in step; the spikes,
        and the real stretches' first and one-past-last samples (outside them the window
        holds raw samples and nothing is being rejected).

        Streaming from a flagged sample i (its window holds the k raw samples before it) goes
        on until k samples in a row pass untouched; from there the raw check is exact again and
        the next stretch starts at the next flagged sample. Every flagged sample is run as a
        start at once (one step of all of them per sample), then the real starts are picked
        in order and only their stretches written: the others lay inside a real one.
        """
        k, m = self.k, vals.shape[1]
        threshold = float(self.spike_threshold) if self.spike_threshold is not None else np.inf
        back = starts[:, None] + np.arange(-k, 0)
        inside = back >= 0
        wt = np.where(inside, times[np.maximum(back, 0)], 0.0)
        wy = np.where(inside[..., None], vals[np.maximum(back, 0)], 0.0)
        count = inside.sum(1)
        rejected = np.zeros((len(starts), m), dtype=int)
        quiet = np.zeros(len(starts), dtype=int)
        ids, at = np.arange(len(starts)), starts.copy()
        steps: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []
        n = len(times)
        while len(ids):
            cleaned, rejected, spikes, accepted, wy = _check_windows(
                wt, wy, count, rejected, times[at], vals[at], threshold, self.max_rejections, self.group_size)
            steps.append((ids, at, cleaned, spikes))
            touched = (spikes > 0) | accepted.any(1) | rejected.any(1)
            quiet = np.where(touched, 0, quiet + 1)
            # The new sample joins the window; the oldest leaves once it holds k.
            wt = np.concatenate([wt[:, 1:], times[at][:, None]], 1)
            wy = np.concatenate([wy[:, 1:], cleaned[:, None]], 1)
            count = np.minimum(count + 1, k)
            at = at + 1
            go = (quiet < k) & (at < n)
            ids, at, wt, wy, count, rejected, quiet = (a[go] for a in (ids, at, wt, wy, count, rejected, quiet))
        ends = np.empty(len(starts), dtype=int)
        for step_ids, step_at, _, _ in steps:
            ends[step_ids] = step_at + 1
        real = np.zeros(len(starts), bool)
        j = 0
        while j < len(starts):
            real[j] = True
            j = int(np.searchsorted(starts, ends[j]))
        spikes_total = 0
        for step_ids, step_at, cleaned, spikes in steps:
            keep = real[step_ids]
            out[step_at[keep]] = cleaned[keep]
            spikes_total += int(spikes[keep].sum())
        return spikes_total, (starts[real], ends[real])

    def _jump_flags(self, times: np.ndarray, vals: np.ndarray) -> np.ndarray:
        """(n,) True where a sample strays from the line through the raw samples before it."""
        n = len(times)
        flags = np.zeros(n, dtype=bool)
        if n < 3:
            return flags
        i = np.arange(2, n)  # sample i is checked against samples [i - k, i)
        dev = np.abs(vals[2:] - _window_lines(times, vals, i, np.maximum(i - self.k, 0), i))
        if self.group_size > 1:
            square = dev * dev
            total = square[:, 0::self.group_size]
            for j in range(1, self.group_size):   # column slices: no reduction machinery
                total = total + square[:, j::self.group_size]
            dev = np.sqrt(total)
        # A margin keeps rounding differences between the two paths from mattering.
        flags[2:] = (dev > float(self.spike_threshold or 0.0) * 0.999).any(-1)
        return flags

    def smooth(self, times_s: np.ndarray, values: np.ndarray) -> np.ndarray:
        """Batch path over a whole sequence (n,) x (n, m); same result as streaming from a reset state."""
        times = np.asarray(times_s, dtype=float)
        vals = np.asarray(values, dtype=float)
        self.reset()
        if self.spike_threshold is None:
            return self._smooth_windows(times, vals)
        return np.stack([self.update(t, v) for t, v in zip(times, vals)]) if len(times) else vals.copy()

    def _smooth_windows(self, times: np.ndarray, vals: np.ndarray) -> np.ndarray:
        """Vectorised sliding-window fits (no spike rejection): the line through samples
        [i - k + 1, i] read at t_i, for every i."""
        n = len(times)
        if n == 0:
            return vals.copy()
        i = np.arange(n)
        out = _window_lines(times, vals.reshape(n, -1), i, np.maximum(i - self.k + 1, 0), i + 1)
        self.reset()
        return out.reshape(vals.shape)


class Limiter:
    """Pepper's joint and velocity limits for a fixed list of joints (radians, rad/s).

    ``initial`` is where the joints are before the first command (a robot's measured
    angles; None lets the first command through, clamped). A non-finite target holds the
    joint where it was (at rest if it never had a value).
    """

    def __init__(self, names: Sequence[str], initial: Sequence[float] | np.ndarray | None = None,
                 speed_factor: float = 1.0):
        self.names = tuple(names)
        unknown = [n for n in self.names if n not in JOINT_LIMITS]
        if unknown:
            raise NarrobError(f"limiter: unknown joints {unknown}")
        self.lower = np.array([JOINT_LIMITS[n][0] for n in self.names])
        self.upper = np.array([JOINT_LIMITS[n][1] for n in self.names])
        self.max_speed = np.array([VELOCITY_LIMITS[n] for n in self.names]) * speed_factor
        self.rest = np.clip(np.array([REST_POSE[n] for n in self.names]), self.lower, self.upper)
        self._last = None if initial is None else np.clip(np.asarray(initial, dtype=float), self.lower, self.upper)
        self._t: float | None = None
        self.clipped_ = 0

    def step(self, t_s: float, target: Sequence[float] | np.ndarray) -> np.ndarray:
        """The command to send at ``t_s`` for ``target``: finite, within limits, within speed."""
        want = np.array(target, dtype=float)
        hold = self.rest if self._last is None else self._last
        want = np.where(np.isfinite(want), want, hold)
        cmd = np.clip(want, self.lower, self.upper)
        t_s = float(t_s)
        if not np.isfinite(t_s):  # no usable time: no time has passed, the joints stay
            t_s = self._t if self._t is not None else 0.0
        if self._last is not None:
            dt = 1.0 / 30.0 if self._t is None else max(t_s - self._t, 0.0)
            reach = self.max_speed * dt
            limited = np.clip(cmd, self._last - reach, self._last + reach)
            self.clipped_ += int(np.count_nonzero(limited != cmd))
            cmd = limited
        self._last, self._t = cmd, t_s
        return cmd.copy()

    def run(self, times_s: np.ndarray, targets: np.ndarray) -> np.ndarray:
        """Batch path: :meth:`step` over a sequence (n,) x (n, m), continuing from the current state.

        The same result as :meth:`step` frame by frame, vectorised: each joint's command is
        ``clip(target, previous - reach, previous + reach)``, a recurrence on the previous
        command only. Starting from the unlimited commands, every frame is recomputed from its
        predecessor, then only the frames whose predecessor changed, until nothing changes:
        then every frame is what streaming gives (after k rounds the first k frames are), and
        a round costs only the frames still moving, so long limited stretches stay linear.
        """
        times = np.asarray(times_s, dtype=float).reshape(-1)
        if not np.isfinite(times).all():  # as step(): a frame without a usable time takes the last one
            ok = np.isfinite(times)
            idx = np.maximum.accumulate(np.where(ok, np.arange(len(times)), -1))
            before = self._t if self._t is not None else 0.0
            times = np.where(idx >= 0, times[np.maximum(idx, 0)], before)
        want = np.asarray(targets, dtype=float).reshape(len(times), len(self.names))
        n = len(times)
        if n == 0:
            return np.zeros((0, len(self.names)))
        finite = np.isfinite(want)
        target = np.clip(want, self.lower, self.upper)
        # The unlimited commands: a non-finite target holds the joint (at rest before any value).
        hold = self.rest if self._last is None else self._last
        every = bool(finite.all())
        if every:
            cmd = target.copy()
        else:
            idx = np.maximum.accumulate(np.where(finite, np.arange(n)[:, None], -1), axis=0)
            cmd = np.where(idx >= 0, target[np.maximum(idx, 0), np.arange(target.shape[1])], hold)
        dt = np.empty(n)
        dt[1:] = np.maximum(np.diff(times), 0.0)
        if self._last is None:
            dt[0] = 0.0  # not used: the first command is not speed-limited
        else:
            dt[0] = 1.0 / 30.0 if self._t is None else max(float(times[0]) - self._t, 0.0)
        reach = self.max_speed * dt[:, None]
        # Frame 0 without a previous command is sent as it is (clamped to the joint limits).
        first = 1 if self._last is None else 0
        # The first round over every frame at once, on slices (the rounds after it are few rows).
        last = self._last
        prev = cmd[:-1] if last is None else np.concatenate([last[None], cmd[:-1]])
        r = reach[first:]
        new = np.clip(target[first:], prev - r, prev + r)
        if not every:
            new = np.where(finite[first:], new, prev)
        rows = np.flatnonzero((new != cmd[first:]).any(-1)) + first + 1
        cmd[first:] = new
        rows = rows[rows < n]
        while len(rows):
            prev = cmd[rows - 1] if first else np.where((rows == 0)[:, None], self._last, cmd[rows - 1])
            r = reach[rows]
            new = np.where(finite[rows], np.clip(target[rows], prev - r, prev + r), prev)
            moved = (new != cmd[rows]).any(-1)
            cmd[rows] = new
            rows = rows[moved] + 1
            rows = rows[rows < n]
        self.clipped_ += int(np.count_nonzero(finite[first:] & (cmd[first:] != target[first:])))
        self._last, self._t = cmd[-1].copy(), float(times[-1])
        return cmd
