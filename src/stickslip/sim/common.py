"""Pieces shared by both compiled engines (:mod:`stickslip.sim.fast`, :mod:`stickslip.sim.rk`).

Event and mode names, the batch metric accumulators (one output point at a
time, in time order), the bit-speed peak filter (prominence threshold, shared
with the reference engine), the phase list of a run, the initial closed-loop
state and the numba thread-count context.
"""

from __future__ import annotations

import contextlib
import math

import numpy as np
from numba import njit

from stickslip.errors import fail
from stickslip.results import Phase

__all__ = ["EVENT_KINDS", "METRIC_NAMES", "MODE_NAMES", "threads"]

EV_SLIP, EV_STICK, EV_REVERSE = 0, 1, 2
EVENT_KINDS = ("slip", "stick", "reverse")
MODE_NAMES = {0: "stick", 1: "slip+", -1: "slip-"}

#: Metrics returned per run by the batch kernels (columns of their result, in order).
METRIC_NAMES = (
    "peak_bit_rad_s",
    "ssi",
    "stick_fraction",
    "n_stick_events",
    "settling_time_2pct_s",
    "peak_torque_top_Nm",
    "status",
)


#: Smallest prominence of a reported bit-speed peak [rad/s].  A located local maximum of ω_b is
#: reported when the bit speed rose by at least this much from the lowest value since the previous
#: reported peak, and falls by at least this much below it (before rising above it: of maxima closer
#: than this only the highest counts) within the run.  Far above round-off and integration noise
#: (≈1e-13 … 1e-9 rad/s on a settled bit), far below any physical oscillation of interest.
PEAK_PROMINENCE = 1e-6
#: Slots of the peak filter's state (4 floats at an offset of a run-state vector): looking for a
#: peak (1) or a trough (0), lowest bit speed since the last reported peak [rad/s], candidate time
#: [s] and value [rad/s].
PK_SEEK, PK_LO, PK_T, PK_W = 0, 1, 2, 3
N_PK_STATE = 4


@njit(cache=True, inline="always")
def _peak_start(ps, o, w0):
    """Start the peak filter (state ``ps[o : o + 4]``) at the initial bit speed ``w0`` [rad/s]."""
    ps[o + PK_SEEK] = 0.0
    ps[o + PK_LO] = w0
    ps[o + PK_T] = np.nan
    ps[o + PK_W] = -np.inf


@njit(cache=True, inline="always")
def _peak_max(ps, o, t, w):
    """A located local maximum ``w`` [rad/s] of the bit speed at ``t`` [s]: it may become the candidate."""
    if ps[o + PK_SEEK] > 0.5:
        if w > ps[o + PK_W]:
            ps[o + PK_T] = t
            ps[o + PK_W] = w
    elif w >= ps[o + PK_LO] + PEAK_PROMINENCE:
        ps[o + PK_SEEK] = 1.0
        ps[o + PK_T] = t
        ps[o + PK_W] = w


@njit(cache=True, inline="always")
def _peak_sample(ps, o, w):
    """A bit-speed sample ``w`` [rad/s] (in time order with the maxima); True when it confirms the
    candidate ``(ps[o + PK_T], ps[o + PK_W])``, which the caller then reports."""
    if ps[o + PK_SEEK] > 0.5:
        if w <= ps[o + PK_W] - PEAK_PROMINENCE:
            ps[o + PK_SEEK] = 0.0
            ps[o + PK_LO] = w
            return True
        return False
    if w < ps[o + PK_LO]:
        ps[o + PK_LO] = w
    return False


@njit(cache=True)
def _filter_peaks(pk_t, pk_w, t, w, keep):
    """``keep[k]`` True for the located maxima ``(pk_t, pk_w)`` that pass the prominence filter, with the
    bit speed ``w`` on the grid ``t`` as the samples in between (both sorted in time)."""
    ps = np.empty(N_PK_STATE)
    _peak_start(ps, 0, w[0] if w.shape[0] else 0.0)
    i = 0
    k = 0
    n = t.shape[0]
    npk = pk_t.shape[0]
    while i < n or k < npk:
        if k < npk and (i >= n or pk_t[k] <= t[i]):
            _peak_max(ps, 0, float(k), pk_w[k])  # the candidate's index in the time slot
            k += 1
        else:
            if _peak_sample(ps, 0, w[i]):
                keep[int(ps[PK_T])] = True
            i += 1


def prominent_peaks(peaks: list[tuple[float, float]], t: np.ndarray, omega_bit: np.ndarray):
    """The located bit-speed maxima ``[(t, ω_b)]`` that pass the prominence filter
    (:data:`PEAK_PROMINENCE`), with the bit speed on the output grid as the samples in between."""
    if not peaks:
        return []
    arr = np.asarray(peaks, dtype=float).reshape(-1, 2)
    keep = np.zeros(arr.shape[0], dtype=np.bool_)
    _filter_peaks(np.ascontiguousarray(arr[:, 0]), np.ascontiguousarray(arr[:, 1]),
                  np.ascontiguousarray(t, dtype=float), np.ascontiguousarray(omega_bit, dtype=float), keep)
    return [p for p, k in zip(peaks, keep) if k]


@njit(cache=True)
def _metric_point(t, om, u, r, T_end, settle_end, has_ref, acc):
    """Accumulate the batch metrics at one output point (points arrive in time order).

    acc: [hi (2nd half), lo (2nd half), sum (2nd half), count, settle time, last point outside,
          any point in the settling window, peak bit speed, peak |top torque|, previous point outside]
    """
    if om > acc[7]:
        acc[7] = om
    if abs(u) > acc[8]:
        acc[8] = abs(u)
    if t >= 0.5 * T_end:
        if om > acc[0]:
            acc[0] = om
        if om < acc[1]:
            acc[1] = om
        acc[2] += om
        acc[3] += 1.0
    if has_ref and t < settle_end:
        outside = abs(om - r) > 0.02 * abs(r)
        if acc[9] > 0.5:
            acc[4] = t  # first point back inside after the last excursion
            acc[9] = 0.0
        if outside:
            acc[9] = 1.0
            acc[5] = 1.0
        else:
            acc[5] = 0.0
        acc[6] = 1.0


@njit(cache=True, inline="always")
def _first_at_or_after(o_first, dt, cnt, t_lim):
    """Index of the first of ``cnt`` grid points ``t_i = (o_first + i) dt`` with ``t_i >= t_lim``
    (``cnt`` when none), with the times computed as the per-point loop computes them."""
    if o_first * dt >= t_lim:
        return 0
    if (o_first + cnt - 1) * dt < t_lim:
        return cnt
    i = 0
    while i < cnt and (o_first + i) * dt < t_lim:
        i += 1
    return i


@njit(cache=True, inline="always")
def _fold_torque(uu, cnt, acc):
    """The peak |top torque| of :func:`_metric_point` over ``cnt`` grid points ``uu`` [N·m] at once."""
    tq = acc[8]
    for i in range(cnt):
        a = abs(uu[i])
        tq = a if a > tq else tq
    acc[8] = tq


@njit(cache=True)
def _metric_block(o_first, dt, om, cnt, slip, r, T_end, settle_end, has_ref, acc):
    """The bit-speed part of :func:`_metric_point` at ``cnt`` consecutive grid points
    ``t_i = (o_first + i) dt`` at once (the top torque's: :func:`_fold_torque`).

    ``om[i]``: bit speed [rad/s] (read only when ``slip``; 0 otherwise).
    The same accumulator as point by point (maxima and minima order-free, the second-half sum in time
    order, the settling state from the last point outside the band), with branch-free loops over the
    block instead of one call per point.
    """
    h = _first_at_or_after(o_first, dt, cnt, 0.5 * T_end)
    if slip:
        pk = acc[7]
        for i in range(cnt):
            v = om[i]
            pk = v if v > pk else pk
        acc[7] = pk
        hi, lo, sm = acc[0], acc[1], acc[2]
        for i in range(h, cnt):
            v = om[i]
            hi = v if v > hi else hi
            lo = v if v < lo else lo
        for i in range(h, cnt):
            sm += om[i]
        acc[0], acc[1], acc[2] = hi, lo, sm
    elif cnt > 0:
        if 0.0 > acc[7]:
            acc[7] = 0.0
        if h < cnt:
            if 0.0 > acc[0]:
                acc[0] = 0.0
            if 0.0 < acc[1]:
                acc[1] = 0.0
    acc[3] += float(cnt - h)
    if has_ref:
        e = _first_at_or_after(o_first, dt, cnt, settle_end)
        if e > 0:
            band = 0.02 * abs(r)
            k = -1
            for i in range(e - 1, -1, -1):
                v = om[i] if slip else 0.0
                if abs(v - r) > band:
                    k = i
                    break
            _settle_fold(o_first, dt, k, e, acc)


@njit(cache=True, inline="always")
def _settle_fold(o_first, dt, k, e, acc):
    """The settling state after ``e > 0`` points of a block inside the settling window whose last point
    outside the band is ``k`` (-1: none)."""
    if k < 0:
        if acc[9] > 0.5:
            acc[4] = o_first * dt  # the block's first point is back inside
            acc[9] = 0.0
        acc[5] = 0.0
    elif k < e - 1:
        acc[4] = (o_first + k + 1) * dt  # first point back inside after the last excursion
        acc[9] = 0.0
        acc[5] = 0.0
    else:
        acc[9] = 1.0
        acc[5] = 1.0
    acc[6] = 1.0


@njit(cache=True)
def _metric_inside(o_first, dt, cnt, h, sum_after, outside, settle_end, has_ref, acc):
    """The bit-speed part of :func:`_metric_block` for a block of slip points proven to raise no maximum
    and lower no minimum (:mod:`stickslip.sim.modal.metric_bounds`): only the second-half sum
    ``sum_after`` of its points ``h … cnt − 1`` [rad/s], their count and the settling state, with the
    block's points all inside the settling band (``outside`` -1) or all outside it (``cnt − 1``)."""
    acc[2] += sum_after
    acc[3] += float(cnt - h)
    if has_ref:
        e = _first_at_or_after(o_first, dt, cnt, settle_end)
        if e > 0:
            _settle_fold(o_first, dt, min(outside, e - 1), e, acc)


@njit(cache=True)
def _finish_metrics(acc, stick_acc, n_stick, T_end, has_ref, status, metrics):
    """The batch metrics (columns of METRIC_NAMES) from the grid accumulators of :func:`_metric_point`."""
    metrics[0] = acc[7]
    mean = acc[2] / acc[3] if acc[3] > 0 else np.nan
    if mean != 0.0 and mean == mean:
        metrics[1] = (acc[0] - acc[1]) / (2.0 * mean)
    else:
        metrics[1] = np.nan
    metrics[2] = stick_acc / (0.5 * T_end)
    metrics[3] = n_stick
    if has_ref and acc[6] > 0.5:
        metrics[4] = np.nan if acc[5] > 0.5 else acc[4]
    else:
        metrics[4] = np.nan
    metrics[5] = acc[8]
    metrics[6] = status


@njit(cache=True)
def grown_buffers(n_ev, n_pk, margin, max_events, ev_t, ev_kind, ev_mode, pk_t, pk_w):
    """The event and peak buffers of a compiled run, doubled where fewer than ``margin`` slots are left.

    Both compiled engines pause when a buffer runs low and carry on with these (the first ``n_ev``
    events and ``n_pk`` peaks copied) instead of rerunning; the event buffer stops growing just above
    ``max_events`` (the run then fails as chattering).

    Returns
    -------
    tuple
        ``(ev_t, ev_kind, ev_mode, pk_t, pk_w)``, new arrays or the ones given.
    """
    cap_e = ev_t.shape[0]
    cap_p = pk_t.shape[0]
    if n_ev + margin > cap_e:
        cap_e = min(2 * cap_e, max_events + margin + 1)
    if n_pk + margin > cap_p:
        cap_p = 2 * cap_p
    new_t = np.empty(cap_e)
    new_kind = np.empty(cap_e, dtype=np.int8)
    new_mode = np.empty(cap_e, dtype=np.int8)
    new_t[:n_ev] = ev_t[:n_ev]
    new_kind[:n_ev] = ev_kind[:n_ev]
    new_mode[:n_ev] = ev_mode[:n_ev]
    new_pt = np.empty(cap_p)
    new_pw = np.empty(cap_p)
    new_pt[:n_pk] = pk_t[:n_pk]
    new_pw[:n_pk] = pk_w[:n_pk]
    return new_t, new_kind, new_mode, new_pt, new_pw


def _phases(ev_t: np.ndarray, ev_mode: np.ndarray, mode0: int, t_end: float) -> list[Phase]:
    """Mode intervals covering ``[0, t_end]`` from the events' new modes (as the reference engine's)."""
    phases = []
    t0, mode = 0.0, int(mode0)
    for tt, nm in zip(ev_t, ev_mode):
        nm = int(nm)
        if nm != mode:
            phases.append(Phase(t0, float(tt), MODE_NAMES[mode]))
            t0, mode = float(tt), nm
    if not phases or t0 < t_end:
        phases.append(Phase(t0, float(t_end), MODE_NAMES[mode]))
    return phases


def _initial(model, top, x0) -> np.ndarray:
    """Closed-loop start state ``[x, x_k]`` of a prepared model (``m`` plant, ``k`` controller, ``N`` states)."""
    m = model.m
    x = np.zeros(m) if x0 is None else np.asarray(x0, dtype=float).ravel()
    if x.size == model.N:
        return x.copy()
    if x.size != m:
        raise fail("x0", f"needs m = {m} plant states", x.size)
    xk = np.zeros(model.k) if top is None else np.asarray(top.initial_state(), dtype=float)
    return np.concatenate([x, xk])


def run_grid(duration, dt_out) -> tuple[float, float]:
    """``(duration, dt_out)`` [s] of one compiled run as floats, refused unless ``0 < dt_out <= duration``."""
    duration = float(duration)
    dt_out = float(dt_out)
    if not (math.isfinite(duration) and duration > 0):
        raise fail("duration", "must be > 0", duration)
    if not 0 < dt_out <= duration:
        raise fail("dt_out", f"must be > 0 and <= duration ({duration} s)", dt_out)
    return duration, dt_out


@contextlib.contextmanager
def threads(n: int | None):
    """Run numba's parallel kernels on ``n`` threads inside the block (None: leave as is).

    One thread is for callers that parallelise themselves (a process pool, dask workers); the
    threaded build on one thread is faster than a serial build (1.37 vs 1.84 ms per paper run).
    """
    import numba

    if n is None:
        yield
        return
    previous = numba.get_num_threads()
    numba.set_num_threads(max(1, min(int(n), previous)))
    try:
        yield
    finally:
        numba.set_num_threads(previous)
