"""The run loop of the modal engine: step choice on the ladder, acceptance, targets, output.

One pass of :func:`_pass` is one step attempt::

    target  ← next schedule jump, the end, or a located event      (_target)
    step    ← aligned ladder step of level j, or a step to the target (_choose_step)
    try it  ← stick: exact T1;  slip: collocation + defect           (step._stick_try / _slip_try)
    reject  → finer level / shorter step                            (_reject)
    event   → it becomes the target, reached exactly               (_new_target)
    accept  → end state, peaks, interior output points               (_accept)
    advance the clock; at the target: transition or schedule jump   (events._transition / _breakpoint)
    output on the grid                                              (_grid_output)

The level is chosen a priori so that ``τ |∂T_b/∂ω| / J_b <= KAPPA_MAX`` and
raised after a rejection; it is lowered again when the defect is 64× below
``tol``.  Steps are aligned to their own length (ticks of the finest step), so
the output points are step boundaries or interior points of a long step.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from stickslip.sim.common import (
    PK_T, PK_W, _finish_metrics, _first_at_or_after, _fold_torque, _metric_block, _metric_inside, _metric_point,
    _peak_max, _peak_sample, _peak_start, grown_buffers,
)
from stickslip.sim.modal.algebra import _floor_log2, _from_phys, _rowval, _trailing_zeros, _write_eta
from stickslip.sim.modal.constants import (
    ACC_HI, ACC_LO, ACC_PEAK, FAR, F_ERR, F_ERR_SUM, F_IRR_CAP, F_R, F_STICK_ACC, F_STICK_T, F_T, F_T_FAIL,
    F_T_H, F_T_PEND, F_T_PREV, F_TAU, F_TAU_PREV, F_W, I_HAVE_PREV, I_IB, I_IS_END, I_JDES, I_KIND, I_LEVEL,
    I_MODE, I_N_EV, I_N_IRR, I_N_PK, I_N_PTS, I_N_REC, I_N_REJ, I_N_STEPS, I_N_STICK, I_ON_GRID, I_PENDING,
    I_STATUS, I_TICK, I_TICK_H, I_TICK_PEND, I_TO_TICK, I_ZERO, INFO_ERROR_BOUND, INFO_EVENTS, INFO_IRREGULAR,
    INFO_MODE0, INFO_MODE_END, INFO_PEAKS, INFO_POINTS, INFO_RECORDS, INFO_REJECTED, INFO_STATUS, INFO_STEPS,
    INFO_T_FAIL, MAX_EVENTS_PER_STEP, N_ACC, N_EVAL, N_INFO_F, N_INFO_I, N_SF, N_SI, NU, REC_LEVEL, REC_MODE, REC_OUT,
    SLIP_BACK, SLIP_FWD, ST_ACCURACY, ST_CHATTER, ST_LOOP, ST_OK, ST_PEAKS_FULL, STEP_FREE, STEP_REGULAR,
    STEP_TO_TARGET, STEP_TO_TICK, STICK, TAB_SLIP, TAB_STICK, TN, Batch, Record, Run, StepTable, Tables, Work,
)
from stickslip.sim.modal.constants import F_PK, GROW_MARGIN, MAX_EVENTS, MAX_INTERIOR, ST_GROW
from stickslip.sim.modal.metric_bounds import block_bound, suffix_sum
from stickslip.sim.modal.events import _bisect, _breakpoint, _poly, _static, _transition
from stickslip.sim.modal.step import _end_update, _friction_level, _slip_try, _stick_try
from stickslip.sim.modal.tables import _fill_table, _mode_data


@njit(cache=True)
def _table_of(mode):
    """Mode table index of a mode."""
    return TAB_STICK if mode == STICK else TAB_SLIP


@njit(cache=True, inline="always")
def _finest(tb):
    """Finest step ``H0 / 2^J`` [s] (one tick)."""
    return tb.H0 / 2.0**tb.J


@njit(cache=True, inline="always")
def _q_out(tb):
    """Ticks per output interval."""
    return np.int64(1) << np.int64(tb.J - tb.a)


@njit(cache=True, inline="always")
def _fail(si, sf, status):
    si[I_STATUS] = status
    sf[F_T_FAIL] = sf[F_T]


@njit(cache=True)
def _work(N, irr):
    """Fresh scratch of one run (:class:`Work`) around the irregular step tables ``irr``."""
    acc = np.zeros(N_ACC)
    acc[ACC_HI] = -FAR
    acc[ACC_LO] = FAR
    acc[ACC_PEAK] = -FAR
    n1 = NU - 1
    return Work(np.zeros(N, dtype=np.complex128), np.zeros(N, dtype=np.complex128), np.zeros(N, dtype=np.complex128),
                np.zeros(N), np.zeros(N), np.zeros(NU), np.zeros(NU), np.zeros(NU), np.zeros(NU), np.zeros(NU),
                np.zeros(N_EVAL - n1), np.zeros((N_EVAL, 2)), np.zeros((n1, n1)), np.zeros(n1), np.zeros(2 * NU),
                np.zeros(NU + 1, dtype=np.complex128), np.zeros(N, dtype=np.complex128),
                np.zeros(N, dtype=np.complex128), np.zeros((NU, N), dtype=np.complex128), irr,
                np.full(MAX_EVENTS_PER_STEP, -FAR), acc, np.zeros(NU), np.zeros(NU), np.zeros(MAX_INTERIOR),
                np.zeros(MAX_INTERIOR))


@njit(cache=True, inline="always")
def _emit(tb, run, out, wk, xi, t, oi, mode, r):
    """Output point ``oi`` at time ``t`` [s]: its modal row (single run) or the batch metrics."""
    s = _table_of(mode)
    nr = tb.nr[s]
    if out.record:
        _write_eta(xi, nr, tb.im_idx[s], out.out_eta[oi])
        out.out_mode[oi] = mode
    else:
        om = 0.0 if mode == STICK else _rowval(tb.chat_w[s], xi, nr)
        uu = _rowval(tb.chat_u[s], xi, nr) + tb.u_r * r
        _metric_point(t, om, uu, r, run.T_end, run.settle_end, run.has_ref, wk.acc)


@njit(cache=True)
def _start(tb, run, out, wk, si, sf):
    """Initial mode (as the reference engine's ``choose_mode``), modal start state and loop state."""
    z = wk.z
    N = z.shape[0]
    for q in range(N):
        z[q] = run.z0[q]
    r = run.r_vals[0]
    w = run.w_vals[0]
    Ts = _static(run, w)
    if z[tb.bit] > 0.0:
        mode = SLIP_FWD
    elif z[tb.bit] < 0.0:
        mode = SLIP_BACK
    else:
        T1 = 0.0
        for q in range(N):
            T1 += tb.t1row[q] * z[q]
        if abs(T1) <= Ts:
            mode = STICK
        elif T1 > 0.0:
            mode = SLIP_FWD
        else:
            mode = SLIP_BACK
    s = _table_of(mode)
    _from_phys(z, tb.nr[s], tb.im_idx[s], tb.Winv[s], wk.eta, wk.xi)
    _peak_start(sf, F_PK, 0.0 if mode == STICK else z[tb.bit])
    out.info_i[INFO_MODE0] = mode
    si[I_MODE] = mode
    si[I_ON_GRID] = 1
    si[I_TICK_PEND] = -1
    sf[F_IRR_CAP] = FAR
    sf[F_TAU_PREV] = 1.0
    sf[F_R] = r
    sf[F_W] = w


@njit(cache=True, inline="always")
def _target(run, si, sf):
    """The time (and tick, -1 when off the tick grid) the run heads for: schedule jump, end or event."""
    ib = si[I_IB]
    if ib < run.bp_t.shape[0]:
        sf[F_T_H] = run.bp_t[ib]
        si[I_TICK_H] = run.bp_tick[ib]
        si[I_IS_END] = 0
    else:
        sf[F_T_H] = run.T_end
        si[I_TICK_H] = run.T_end_tick
        si[I_IS_END] = 1
    if si[I_PENDING]:
        # the located event is the target (reached through aligned steps: no output point is skipped)
        sf[F_T_H] = sf[F_T_PEND]
        si[I_TICK_H] = si[I_TICK_PEND]


@njit(cache=True, inline="always")
def _on_grid_step(tb, run, wk, si, sf):
    """``(kind, level, τ)`` from a tick: the coarsest aligned level that neither passes the target nor is
    coarser than the desired or the friction's level; a step to the target when it is less than a tick."""
    J = tb.J
    t = sf[F_T]
    tick = si[I_TICK]
    tick_h = si[I_TICK_H]
    if tick_h >= 0:
        rem = tick_h - tick
    else:
        rem = np.int64(math.floor((sf[F_T_H] - t) / _finest(tb)))
        if rem < 0:
            rem = np.int64(0)
    if rem < 1:
        tau = sf[F_T_H] - t
        if tau > sf[F_IRR_CAP]:
            return STEP_FREE, 0, sf[F_IRR_CAP]
        return STEP_TO_TARGET, 0, tau
    j_al = J - _trailing_zeros(tick, J)
    j_t = J - _floor_log2(rem)
    j = max(max(j_al, j_t), max(si[I_JDES], 0))
    if si[I_MODE] != STICK:
        j = max(j, _friction_level(tb, run, wk, si, sf))
    if j > J:
        j = J
    if j < 0:
        j = 0
    return STEP_REGULAR, j, tb.H0 / 2.0**j


@njit(cache=True, inline="always")
def _off_grid_step(tb, run, wk, si, sf):
    """``(kind, τ, tick)`` between ticks: to the next boundary of the desired level (never past an output
    point), or to the target when that comes first."""
    HJ = _finest(tb)
    t = sf[F_T]
    t_h = sf[F_T_H]
    jd = si[I_JDES]
    if si[I_MODE] != STICK:
        jd = max(jd, _friction_level(tb, run, wk, si, sf))
    if jd < tb.a:
        jd = tb.a
    lt = np.int64(1) << np.int64(tb.J - jd)
    tk = np.int64(math.floor(t / HJ))
    nbt = (tk // lt + 1) * lt
    t_nb = nbt * HJ
    if t_nb - t <= 1e-12 * max(1.0, abs(t)):
        nbt += lt
        t_nb = nbt * HJ
    kind = STEP_TO_TICK
    tau = t_nb - t
    if t_nb >= t_h - 1e-12 * max(1.0, abs(t_h)):
        tau = t_h - t
        kind = STEP_TO_TARGET
    if tau > sf[F_IRR_CAP]:
        tau = sf[F_IRR_CAP]
        kind = STEP_FREE
    return kind, tau, nbt


@njit(cache=True, inline="always")
def _choose_step(tb, run, wk, si, sf):
    """Kind, level and length of the next step (into ``si``/``sf``); False when the run stalls (chatter)."""
    j = 0
    to_tick = np.int64(-1)
    if si[I_ON_GRID]:
        kind, j, tau = _on_grid_step(tb, run, wk, si, sf)
    else:
        kind, tau, to_tick = _off_grid_step(tb, run, wk, si, sf)
    if tau <= 1e-13 * max(1.0, abs(sf[F_T])):
        tau = 0.0
        si[I_ZERO] += 1
        if si[I_ZERO] > 50:
            _fail(si, sf, ST_CHATTER)
            return False
    else:
        si[I_ZERO] = 0
    si[I_KIND] = kind
    si[I_LEVEL] = j
    si[I_TO_TICK] = to_tick
    sf[F_TAU] = tau
    return True


@njit(cache=True, inline="always")
def _step_table(tb, wk, si, sf):
    """The table of the chosen step: a level's, or an irregular one built now into the scratch."""
    s = _table_of(si[I_MODE])
    if si[I_KIND] == STEP_REGULAR:
        j = si[I_LEVEL]
        return StepTable(tb.Rt[s, j], tb.rhot[s, j], tb.Wgt[s, j], tb.Eend[s, j], tb.Prend[s, j], tb.Pdend[s, j])
    irr = wk.irr
    st = StepTable(irr.R[s], irr.rho[s], irr.Wg[s], irr.E[s], irr.Pr[s], irr.Pd[s])
    if sf[F_TAU] > 0.0:
        _fill_table(_mode_data(tb, s), sf[F_TAU], s == TAB_SLIP, st, (wk.phib, wk.Et, wk.Prt, wk.Pdt))
        si[I_N_IRR] += 1
    return st


@njit(cache=True, inline="always")
def _attempt(tb, run, wk, st, si, sf):
    """Try the chosen step: ``(event u or 2.0, accepted, has_coef)``; the defect goes to ``sf[F_ERR]``."""
    tau = sf[F_TAU]
    sf[F_ERR] = 0.0
    if tau <= 0.0:
        return 2.0, True, False
    si[I_N_STEPS] += 1
    if si[I_MODE] == STICK:
        eu, accepted = _stick_try(tb, run, wk, st, sf, tau)
        return eu, accepted, False
    eu, accepted, err, has_coef = _slip_try(tb, run, wk, st, si, sf, tau)
    sf[F_ERR] = err
    return eu, accepted, has_coef


@njit(cache=True, inline="always")
def _reject(tb, si, sf):
    """A rejected step: a finer level or half the irregular step; True when even the finest fails."""
    si[I_N_REJ] += 1
    if si[I_KIND] == STEP_REGULAR:
        if si[I_LEVEL] >= tb.J:
            _fail(si, sf, ST_ACCURACY)
            return True
        si[I_JDES] = si[I_LEVEL] + 1
        return False
    if sf[F_TAU] < 1e-10:
        _fail(si, sf, ST_ACCURACY)
        return True
    sf[F_IRR_CAP] = 0.5 * sf[F_TAU]
    if si[I_JDES] < tb.J:
        si[I_JDES] += 1
    return False


@njit(cache=True, inline="always")
def _new_target(tb, si, sf, event_u):
    """An event inside the step becomes the target (on a tick when it is one); False when there is none
    or the step already ends at it."""
    if event_u > 1.0:
        return False
    kind = si[I_KIND]
    tick_h = si[I_TICK_H]
    tau = sf[F_TAU]
    t = sf[F_T]
    ends_at_target = kind == STEP_TO_TARGET or (
        tick_h >= 0 and ((kind == STEP_REGULAR and si[I_TICK] + (np.int64(1) << np.int64(tb.J - si[I_LEVEL])) == tick_h)
                         or (kind == STEP_TO_TICK and si[I_TO_TICK] == tick_h))
    )
    if si[I_PENDING] and ends_at_target and (1.0 - event_u) * tau <= 1e-12 * max(1.0, abs(t)):
        return False
    HJ = _finest(tb)
    si[I_PENDING] = 1
    t_pend = t + event_u * tau
    tick_pend = np.int64(-1)
    tk = np.int64(round(t_pend / HJ))
    if abs(tk * HJ - t_pend) <= 1e-12 * max(1.0, abs(t_pend)):
        tick_pend = tk
        t_pend = tk * HJ
    sf[F_T_PEND] = t_pend
    si[I_TICK_PEND] = tick_pend
    return True


@njit(cache=True, inline="always")
def _peaks(run, wk, si, sf):
    """Batch: local maxima of the forward bit speed inside the accepted step (located on its
    interpolant) into the metrics (only their largest values count: no filter needed)."""
    ydv, coef = wk.ydv, wk.coef
    t = sf[F_T]
    tau = sf[F_TAU]
    for m in range(1, NU):
        if ydv[m - 1] > 0.0 and ydv[m] <= 0.0:
            tp = _bisect(coef, TN[m - 1], TN[m], True)
            tpk = t + 0.5 * (tp + 1.0) * tau
            wpk = _poly(coef, tp)
            if wpk > wk.acc[ACC_PEAK]:
                wk.acc[ACC_PEAK] = wpk
            if tpk >= 0.5 * run.T_end and wpk > wk.acc[ACC_HI]:
                wk.acc[ACC_HI] = wpk
            si[I_N_PK] += 1


@njit(cache=True, inline="always")
def _report_peak(out, si, sf):
    """Store the peak the filter just confirmed; False (PEAKS_FULL) when there is no room."""
    n_pk = si[I_N_PK]
    if n_pk >= out.pk_t.shape[0]:
        _fail(si, sf, ST_PEAKS_FULL)
        return False
    out.pk_t[n_pk] = sf[F_PK + PK_T]
    out.pk_w[n_pk] = sf[F_PK + PK_W]
    si[I_N_PK] = n_pk + 1
    return True


@njit(cache=True, inline="always")
def _peaks_recorded(out, wk, si, sf, has_coef):
    """Single run: the accepted step's bit speed at its nodes as samples of the peak filter
    (:func:`stickslip.sim.common._peak_sample`), with the local maxima of the forward bit speed located
    on its interpolant between them; False when the peak buffer is full."""
    mode = si[I_MODE]
    if mode == STICK:
        return not _peak_sample(sf, F_PK, 0.0) or _report_peak(out, si, sf)
    ydv, coef, yv = wk.ydv, wk.coef, wk.yv
    t = sf[F_T]
    tau = sf[F_TAU]
    fwd = mode == SLIP_FWD and has_coef
    for m in range(NU):
        if fwd and m >= 1 and ydv[m - 1] > 0.0 and ydv[m] <= 0.0:
            tp = _bisect(coef, TN[m - 1], TN[m], True)
            _peak_max(sf, F_PK, t + 0.5 * (tp + 1.0) * tau, _poly(coef, tp))
        if _peak_sample(sf, F_PK, yv[m]) and not _report_peak(out, si, sf):
            return False
    return True


@njit(cache=True, inline="always")
def _record_step(tb, out, wk, si, sf, grp):
    """Interior output points by the caller: record the step (start state, input, friction polynomial) in
    the region of its (mode, level); each region is evaluated with one matrix product."""
    N = wk.xi.shape[0]
    mode = si[I_MODE]
    s = _table_of(mode)
    n_r = out.gstart[grp] + out.gcount[grp]
    out.gcount[grp] += 1
    _write_eta(wk.xi, tb.nr[s], tb.im_idx[s], out.rec[n_r])
    out.rec[n_r, N] = sf[F_R]
    for q in range(NU):
        out.rec[n_r, N + 1 + q] = wk.g[q] if mode != STICK else 0.0
    out.rec_i[n_r, REC_MODE] = mode
    out.rec_i[n_r, REC_LEVEL] = si[I_LEVEL]
    out.rec_i[n_r, REC_OUT] = si[I_TICK] // _q_out(tb)
    si[I_N_REC] += 1


@njit(cache=True, inline="always")
def _channel_sum(C, c, nr, N, im_idx, xi, r, base, i0, cnt, out):
    """``out[i] = base + Σ_k (C[k] Re ξ_k + C[N + k] Im ξ_k) + C[2N] r (+ Σ_q C[2N+1+q] g_q)`` of channel
    ``c`` at the step's interior points ``i0 … i0 + cnt − 1`` (the point index innermost: contiguous,
    vectorised); the imaginary rows of real modes (zero) are skipped."""
    cr = C[2 * N, c, i0 : i0 + cnt]
    for i in range(cnt):
        out[i] = base + cr[i] * r
    for k in range(nr):
        a = xi[k].real
        ca = C[k, c, i0 : i0 + cnt]
        if im_idx[k] >= 0:
            b = xi[k].imag
            cb = C[N + k, c, i0 : i0 + cnt]
            for i in range(cnt):
                out[i] += ca[i] * a + cb[i] * b
        else:
            for i in range(cnt):
                out[i] += ca[i] * a


@njit(cache=True, inline="always")
def _channel_forcing(C, c, N, g, i0, cnt, out):
    """The friction node values' part ``Σ_q C[2N+1+q] g_q`` of channel ``c`` added to ``out``."""
    for q in range(NU):
        gq = g[q]
        cg = C[2 * N + 1 + q, c, i0 : i0 + cnt]
        for i in range(cnt):
            out[i] += cg[i] * gq


@njit(cache=True)
def _torque_points(tb, wk, si, sf, C, i0, cnt):
    """The top torque at the step's interior points into the peak |torque|, unless the block's bound
    (:func:`~stickslip.sim.modal.metric_bounds.block_bound`) proves none of them exceeds it."""
    N = wk.xi.shape[0]
    s = _table_of(si[I_MODE])
    r = sf[F_R]
    slip = si[I_MODE] != STICK
    base = tb.u_r * r
    if tb.eq_ok[s, 1] != 0:
        v, b = block_bound(tb, s, 1, si[I_LEVEL], i0, wk.xi, r, wk.g, slip)
        if abs(v + base) + b <= wk.acc[8]:
            return
    uu = wk.uub
    si[I_N_PTS] += cnt
    _channel_sum(C, 1, tb.nr[s], N, tb.im_idx[s], wk.xi, r, base, i0, cnt, uu)
    if slip:
        _channel_forcing(C, 1, N, wk.g, i0, cnt, uu)
    _fold_torque(uu, cnt, wk.acc)


@njit(cache=True)
def _speed_inside(tb, run, wk, si, sf, i0, o_first, dt, cnt):
    """True (and the block folded into the metrics) when the bound of the bit speed at the slip step's
    interior points proves that none of them raises its peak or the second half's maximum or lowers the
    minimum, and that they lie all inside or all outside the settling band."""
    s = TAB_SLIP
    if tb.eq_ok[s, 0] == 0:
        return False
    acc = wk.acc
    r = sf[F_R]
    v, b = block_bound(tb, s, 0, si[I_LEVEL], i0, wk.xi, r, wk.g, True)
    if v + b > acc[ACC_PEAK]:
        return False
    h = _first_at_or_after(o_first, dt, cnt, 0.5 * run.T_end)
    if h < cnt and (v + b > acc[ACC_HI] or v - b < acc[ACC_LO]):
        return False
    outside = -1  # the block's last point outside the settling band: none (-1) or its last (cnt - 1)
    if run.has_ref and o_first * dt < run.settle_end:
        band = 0.02 * abs(r)
        if abs(v - r) - b > band:
            outside = cnt - 1
        elif abs(v - r) + b > band:
            return False
    sum_after = suffix_sum(tb, s, i0 + h, wk.xi, r, wk.g, True) if h < cnt else 0.0
    _metric_inside(o_first, dt, cnt, h, sum_after, outside, run.settle_end, run.has_ref, acc)
    return True


@njit(cache=True, inline="always")
def _interior_metrics(tb, run, wk, si, sf):
    """Interior output points of a long aligned step, for the metrics: the bit speed and the top torque
    straight from the step's start state through their real channel tables (``tb.Cint[s, k, c, i]``, see
    ``prepare._metric_table``), O(N) per point, summed term by term over all points at once
    (:func:`_channel_sum`), then folded into the metrics as one block
    (:func:`~stickslip.sim.common._metric_block`) — or not computed at all where the block's bound shows
    they cannot change the metrics (:mod:`~stickslip.sim.modal.metric_bounds`)."""
    N = wk.xi.shape[0]
    mode = si[I_MODE]
    s = _table_of(mode)
    j = si[I_LEVEL]
    r = sf[F_R]
    q_out = _q_out(tb)
    dt = q_out * _finest(tb)
    o_first = si[I_TICK] // q_out + 1
    cnt = (1 << (tb.a - j)) - 1
    i0 = tb.int_start[j]
    slip = mode != STICK
    C = tb.Cint[s]
    _torque_points(tb, wk, si, sf, C, i0, cnt)
    if slip and _speed_inside(tb, run, wk, si, sf, i0, o_first, dt, cnt):
        return
    om = wk.omb
    if slip:
        si[I_N_PTS] += cnt
        _channel_sum(C, 0, tb.nr[s], N, tb.im_idx[s], wk.xi, r, 0.0, i0, cnt, om)
        _channel_forcing(C, 0, N, wk.g, i0, cnt, om)
    _metric_block(o_first, dt, om, cnt, slip, r, run.T_end, run.settle_end, run.has_ref, wk.acc)


@njit(cache=True, inline="always")
def _interior_rows(tb, run, out, wk, si, sf):
    """Interior output points of a long aligned step: the step's own exact propagation, as modal rows."""
    mode = si[I_MODE]
    s = _table_of(mode)
    nr = tb.nr[s]
    j = si[I_LEVEL]
    r = sf[F_R]
    xi, xit, g = wk.xi, wk.xit, wk.g
    q_out = _q_out(tb)
    HJ = _finest(tb)
    cnt = (1 << (tb.a - j)) - 1
    o0 = si[I_TICK] // q_out
    for i in range(cnt):
        ii = tb.int_start[j] + i
        for k in range(nr):
            xit[k] = tb.Eint[s, ii, k] * xi[k] + tb.Print[s, ii, k] * r
        if mode != STICK:
            for q in range(NU):
                gq = g[q]
                for k in range(nr):
                    xit[k] += tb.Pdint[s, ii, q, k] * gq
        oi = o0 + 1 + i
        _emit(tb, run, out, wk, xit, oi * (q_out * HJ), oi, mode, r)


@njit(cache=True, inline="always")
def _interior(tb, run, out, wk, si, sf):
    """The output points inside an accepted aligned step of level j < a."""
    if out.use_rec:
        grp = _table_of(si[I_MODE]) * tb.a + si[I_LEVEL]
        if out.gcount[grp] < out.gcap[grp]:
            _record_step(tb, out, wk, si, sf, grp)
            return
    if not out.record:
        _interior_metrics(tb, run, wk, si, sf)
    else:
        _interior_rows(tb, run, out, wk, si, sf)


@njit(cache=True, inline="always")
def _accept(tb, run, out, wk, st, si, sf, has_coef):
    """Take the step: end state, error bound, friction polynomial for the next predictor, peaks, interior
    output points.  False when the peak buffer is full."""
    mode = si[I_MODE]
    tau = sf[F_TAU]
    xi, xin, g = wk.xi, wk.xin, wk.g
    _end_update(xi, tb.nr[_table_of(mode)], sf[F_R], st.E, st.Pr, st.Pd, g, mode != STICK, xin)
    if mode != STICK:
        sf[F_ERR_SUM] += sf[F_ERR] * tau
        for i in range(NU):
            wk.g_prev[i] = g[i]
        sf[F_T_PREV] = sf[F_T]
        sf[F_TAU_PREV] = tau
        si[I_HAVE_PREV] = 1
    if out.record:
        if not _peaks_recorded(out, wk, si, sf, has_coef):
            return False
    elif mode == SLIP_FWD and has_coef:
        _peaks(run, wk, si, sf)
    if si[I_KIND] == STEP_REGULAR and si[I_LEVEL] < tb.a:
        _interior(tb, run, out, wk, si, sf)
    for k in range(xi.shape[0]):
        xi[k] = xin[k]
    return True


@njit(cache=True, inline="always")
def _advance(tb, run, si, sf):
    """Advance the clock by the step (back onto the tick grid when the step ends on a tick)."""
    kind = si[I_KIND]
    HJ = _finest(tb)
    if kind == STEP_REGULAR:
        si[I_TICK] += np.int64(1) << np.int64(tb.J - si[I_LEVEL])
        sf[F_T] = si[I_TICK] * HJ
        sf[F_IRR_CAP] = FAR
        if si[I_MODE] != STICK and sf[F_ERR] < run.tol / 64.0 and si[I_JDES] > 0:
            si[I_JDES] -= 1
        return
    if kind == STEP_TO_TICK:
        si[I_TICK] = si[I_TO_TICK]
        sf[F_T] = si[I_TICK] * HJ
        si[I_ON_GRID] = 1
    else:
        t = sf[F_T_H] if kind == STEP_TO_TARGET else sf[F_T] + sf[F_TAU]
        if kind == STEP_TO_TARGET and si[I_TICK_H] >= 0:
            si[I_TICK] = si[I_TICK_H]
            t = si[I_TICK] * HJ
            si[I_ON_GRID] = 1
        else:
            tk = np.int64(round(t / HJ))
            if abs(tk * HJ - t) <= 1e-12 * max(1.0, abs(t)):
                si[I_TICK] = tk
                t = tk * HJ
                si[I_ON_GRID] = 1
            else:
                si[I_ON_GRID] = 0
        sf[F_T] = t
    if si[I_ON_GRID]:
        sf[F_IRR_CAP] = FAR


@njit(cache=True, inline="always")
def _grid_output(tb, run, out, wk, si, sf):
    """The output point at the current tick, if it is one."""
    q_out = _q_out(tb)
    if si[I_ON_GRID] and si[I_TICK] % q_out == 0:
        oi = si[I_TICK] // q_out
        if oi < run.n_out:
            _emit(tb, run, out, wk, wk.xi, sf[F_T], oi, si[I_MODE], sf[F_R])


@njit(cache=True, inline="always")
def _buffers_low(out, si):
    """Fewer than GROW_MARGIN free slots in the peak buffer or (below MAX_EVENTS) the event buffer."""
    cap_e = out.ev_t.shape[0]
    return si[I_N_PK] + GROW_MARGIN > out.pk_t.shape[0] or (
        si[I_N_EV] + GROW_MARGIN > cap_e and cap_e <= MAX_EVENTS)


@njit(cache=True)
def _grown(out, si):
    """``out`` with doubled event and/or peak buffers (contents copied) after a GROW pause; the event
    buffer stops growing just above MAX_EVENTS (the run then fails as chattering)."""
    ev_t, ev_kind, ev_mode, pk_t, pk_w = grown_buffers(si[I_N_EV], si[I_N_PK], GROW_MARGIN, MAX_EVENTS, out.ev_t,
                                                       out.ev_kind, out.ev_mode, out.pk_t, out.pk_w)
    return Record(out.record, out.out_eta, out.out_mode, ev_t, ev_kind, ev_mode, pk_t, pk_w, out.info_i,
                  out.info_f, out.metrics, out.use_rec, out.rec, out.rec_i, out.gstart, out.gcap, out.gcount)


@njit(cache=True, inline="always")
def _pass(tb, run, out, wk, si, sf):
    """One pass of the step loop (see the module docstring); False when the run is over (end or failure)
    or pauses for its buffers to grow."""
    if out.record and _buffers_low(out, si):
        si[I_STATUS] = ST_GROW
        return False
    _target(run, si, sf)
    if not _choose_step(tb, run, wk, si, sf):
        return False
    st = _step_table(tb, wk, si, sf)
    event_u, accepted, has_coef = _attempt(tb, run, wk, st, si, sf)
    if not accepted:
        return not _reject(tb, si, sf)
    if _new_target(tb, si, sf, event_u):
        return True
    if sf[F_TAU] > 0.0 and not _accept(tb, run, out, wk, st, si, sf, has_coef):
        return False
    _advance(tb, run, si, sf)
    kind = si[I_KIND]
    arrived = kind == STEP_TO_TARGET or (
        (kind == STEP_REGULAR or kind == STEP_TO_TICK) and si[I_TICK_H] >= 0 and si[I_TICK] == si[I_TICK_H])
    if arrived and si[I_PENDING]:
        arrived = False
        si[I_PENDING] = 0
        if not _transition(tb, run, out, wk, si, sf):
            return False
    if arrived:
        if si[I_IS_END]:
            _emit(tb, run, out, wk, wk.xi, sf[F_T], run.n_out - 1, si[I_MODE], sf[F_R])
            return False
        if not _breakpoint(tb, run, out, wk, si, sf):
            return False
    _grid_output(tb, run, out, wk, si, sf)
    return True


@njit(cache=True)
def _finish(run, out, wk, si, sf):
    """Counters, status and (batch) the metrics of the finished run."""
    if not out.record:
        if si[I_MODE] == STICK:
            lo_ = max(sf[F_STICK_T], 0.5 * run.T_end)
            if run.T_end > lo_:
                sf[F_STICK_ACC] += run.T_end - lo_
        _finish_metrics(wk.acc, sf[F_STICK_ACC], si[I_N_STICK], run.T_end, run.has_ref, si[I_STATUS], out.metrics)
    info_i, info_f = out.info_i, out.info_f
    info_i[INFO_STATUS] = si[I_STATUS]
    info_i[INFO_EVENTS] = si[I_N_EV]
    info_i[INFO_PEAKS] = si[I_N_PK]
    info_i[INFO_STEPS] = si[I_N_STEPS]
    info_i[INFO_REJECTED] = si[I_N_REJ]
    info_i[INFO_IRREGULAR] = si[I_N_IRR]
    info_i[INFO_MODE_END] = si[I_MODE]
    info_i[INFO_POINTS] = si[I_N_PTS]
    info_i[INFO_RECORDS] = si[I_N_REC]
    info_f[INFO_T_FAIL] = sf[F_T_FAIL]
    info_f[INFO_ERROR_BOUND] = sf[F_ERR_SUM]


# The step loop is compiled without numba's reference counting (``_nrt=False``): every function it
# inlines receives the packs (named tuples of up to 27 arrays), and each inlined call, attribute read and
# table view would otherwise cost an atomic increment and decrement of every array it touches (with
# reference counting the loop had 957 NRT_incref and 3213 NRT_decref call sites among its 4320 calls;
# now none among 129; in a batch the counts of the shared tables are also contended between threads).
# The loop allocates nothing; its arrays are owned by :func:`_run`, which outlives it.
@njit(cache=True, _nrt=False)
def _steps(tb, run, out, wk, si, sf, max_loops):
    """The step loop of one run: passes until the end, a failure, a GROW pause or ``max_loops`` passes;
    returns the number of passes."""
    loops = np.int64(0)
    while True:
        loops += 1
        if loops > max_loops:
            _fail(si, sf, ST_LOOP)
            break
        if not _pass(tb, run, out, wk, si, sf):
            break
    return loops


@njit(cache=True)
def _run(tb, run, out, irr):
    """Integrate one run of the closed loop ``tb`` (:class:`Tables`) with the parameters ``run``
    (:class:`Run`) into ``out`` (:class:`Record`); ``irr`` holds the irregular step tables per mode.

    ``out.record`` True: modal states on the output grid (``out_eta``, ``out_mode``), step records,
    events and peaks; False: only the batch metrics (``out.metrics``).  Status and counters go to
    ``out.info_i`` / ``out.info_f`` (slots ``INFO_*``).  Returns the event and peak buffers
    ``(ev_t, ev_kind, ev_mode, pk_t, pk_w)``: ``out``'s, or larger ones grown on the way (the step loop
    pauses when they run low and continues where it stopped: a run is never repeated).
    """
    wk = _work(tb.lam.shape[1], irr)
    si = np.zeros(N_SI, dtype=np.int64)
    sf = np.zeros(N_SF)
    _start(tb, run, out, wk, si, sf)
    if run.T_end_tick >= 0:
        n_big = run.T_end_tick // (np.int64(1) << np.int64(tb.J)) + 1
    else:
        n_big = np.int64(run.T_end / tb.H0) + 2
    max_loops = np.int64(400) * n_big * (tb.J + 2) + 100000
    _emit(tb, run, out, wk, wk.xi, 0.0, 0, si[I_MODE], sf[F_R])
    max_loops -= _steps(tb, run, out, wk, si, sf, max_loops)
    while si[I_STATUS] == ST_GROW:
        si[I_STATUS] = ST_OK
        out = _grown(out, si)
        max_loops -= _steps(tb, run, out, wk, si, sf, max_loops) - 1
    _finish(run, out, wk, si, sf)
    return out.ev_t, out.ev_kind, out.ev_mode, out.pk_t, out.pk_w


@njit(cache=True)
def _run_single(tb, run, out, irr):
    """:func:`_run` from Python: the packs arrive as plain tuples (numba types those quickly; named
    tuples take ~0.2 ms per call to type) and are named here; returns :func:`_run`'s buffers."""
    return _run(Tables(*tb), Run(*run), Record(*out), StepTable(*irr))


@njit(cache=True)
def _batch_one(i, tb, batch, metrics, info):
    """Run ``i`` of a batch (:class:`Batch`): its own scratch, metrics into ``metrics[i]``, counters into
    ``info[i]`` (columns ``BATCH_INFO``)."""
    N = tb.lam.shape[1]
    P = N_EVAL
    irr = StepTable(np.zeros((2, P, 2, N), dtype=np.complex128), np.zeros((2, P, 2)), np.zeros((2, P, 2, NU)),
                    np.zeros((2, N), dtype=np.complex128), np.zeros((2, N), dtype=np.complex128),
                    np.zeros((2, NU, N), dtype=np.complex128))
    nb = batch.n_bp[i]
    no = nb < 0  # a run-time False (a literal would make numba compile another _run)
    gz = np.zeros(max(2 * tb.a, 1), dtype=np.int64)
    out = Record(no, np.zeros((1, N)), np.zeros(1, dtype=np.int8), np.zeros(0), np.zeros(0, dtype=np.int8),
                 np.zeros(0, dtype=np.int8), np.zeros(0), np.zeros(0), np.zeros(N_INFO_I, dtype=np.int64),
                 np.zeros(N_INFO_F), np.zeros(metrics.shape[1]), no, np.zeros((1, N + 1 + NU)),
                 np.zeros((1, 3), dtype=np.int64), gz, gz, gz.copy())
    # contiguous per-run copies: the same argument types as a single run
    run = Run(batch.law_ids[i], batch.pars[i].copy(), batch.bp_t[i, :nb].copy(), batch.bp_tick[i, :nb].copy(),
              batch.r_vals[i, : nb + 1].copy(), batch.w_vals[i, : nb + 1].copy(), batch.T_ends[i],
              batch.T_end_ticks[i], batch.z0s[i].copy(), batch.n_outs[i], batch.tol, batch.kappa_max,
              batch.has_ref, batch.settle_ends[i])
    _run(tb, run, out, irr)
    for q in range(metrics.shape[1]):
        metrics[i, q] = out.metrics[q]
    info[i, 0] = out.info_i[INFO_EVENTS]
    info[i, 1] = out.info_i[INFO_STEPS]
    info[i, 2] = out.info_i[INFO_REJECTED]
    info[i, 3] = out.info_f[INFO_T_FAIL]
    info[i, 4] = out.info_f[INFO_ERROR_BOUND]
    info[i, 5] = out.info_i[INFO_POINTS]


@njit(cache=True, parallel=True)
def _batch_parallel(tb, batch, metrics, info):
    """Metrics of many runs sharing one model, spread over the cores (prange); ``tb`` and ``batch`` are
    the plain tuples of :class:`Tables` and :class:`Batch`."""
    tables = Tables(*tb)
    runs = Batch(*batch)
    for i in prange(runs.pars.shape[0]):
        _batch_one(i, tables, runs, metrics, info)
