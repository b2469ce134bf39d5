"""Runs of the modal engine: one run to a :class:`~stickslip.results.Result` (:func:`simulate_fast`) and
batches of runs to metrics (:func:`batch_metrics`, :func:`batch_runs`).

Batches need only the metrics: their kernel evaluates two channels (bit
speed, top torque) at the interior points from per-point channel tables, O(N)
per point, and returns one status code per run (a failed run is a row, never
an aborted batch).
"""

from __future__ import annotations

import bisect
import math
import threading

import numpy as np

from stickslip.bitrock import BitRockLaw
from stickslip.cache import cached, make_cache
from stickslip.control.contract import LoopForm
from stickslip.errors import StickslipInputError, fail
from stickslip.model.statespace import Plant
from stickslip.results import BASE_COLUMNS, Event, Result
from stickslip.schedule import Schedule
from stickslip.sim.common import EVENT_KINDS, METRIC_NAMES, _initial, _phases, run_grid, threads
from stickslip.sim.hybrid import _output_grid
from stickslip.sim.inputs import TopDrive
from stickslip.sim.laws_kernel import law_parameters
from stickslip.sim.modal.constants import (
    BATCH_INFO, DEFAULT_TOL, FIRST_CAPACITY, INFO_EVENTS, INFO_IRREGULAR, INFO_MODE0, INFO_PEAKS, INFO_REJECTED, INFO_STATUS,
    INFO_STEPS, INFO_T_FAIL, INFO_ERROR_BOUND, KAPPA_MAX, MAX_EVENTS, MAX_EVENTS_PER_STEP, N_EVAL, N_INFO_F,
    N_INFO_I, NU, ST_ACCURACY, ST_CHATTER, ST_EVENTS_FULL, ST_LOOP, ST_OK, UNWRITTEN, Batch, Record,
    Run, StepTable,
)
from stickslip.sim.modal.kernel import _batch_parallel, _run_single
from stickslip.sim.modal.output import _channel_set, _channels, _full_states, _modal_to_states, _mode_runs
from stickslip.sim.modal.prepare import FastModel, _known_model, _loop_of, _prepare, _refusal, _remember
from stickslip.sim.status import raise_for

_SCHEDULES = make_cache("fast.schedules", 64)
_GRIDS = make_cache("fast.grids", 16)
_TLS = threading.local()


# --------------------------------------------------------------------------- run parameters


def _value(sched: Schedule, t: float) -> float:
    """``sched(t)`` (right-continuous) without numpy overhead."""
    return sched.values[max(bisect.bisect_right(sched.times, t) - 1, 0)]


def _schedule_arrays(model: FastModel, wob: Schedule, reference: Schedule, duration: float):
    """Breakpoints, their ticks, reference and WOB values per piece, end tick (cached: schedules are frozen)."""
    key = (id(model), id(wob), id(reference), duration)
    hit = _SCHEDULES.get(key)
    if hit is not None and hit[0] is model and hit[1] is wob and hit[2] is reference:
        return hit[3]
    out = _build_schedule_arrays(model, wob, reference, duration)
    for arr in out[:4]:
        arr.flags.writeable = False
    return _SCHEDULES.put(key, (model, wob, reference, out))[3]  # holds the objects: their ids are not reused


def _build_schedule_arrays(model: FastModel, wob: Schedule, reference: Schedule, duration: float):
    """What :func:`_schedule_arrays` caches: breakpoints on the finest-step ticks and the values per piece."""
    bps = sorted({*wob.breakpoints(0.0, duration), *reference.breakpoints(0.0, duration)})
    bp_t = np.array(bps, dtype=float)
    HJ = model.finest
    bp_tick = np.full(bp_t.size, -1, dtype=np.int64)
    for i, b in enumerate(bp_t):
        tk = int(round(b / HJ))
        if abs(tk * HJ - b) <= 1e-12 * max(1.0, b):
            bp_tick[i] = tk
    starts = [0.0, *bps]
    r_vals = np.array([_value(reference, tt) for tt in starts], dtype=float)
    w_vals = np.array([_value(wob, tt) for tt in starts], dtype=float)
    if not np.all(np.isfinite(w_vals)) or np.any(w_vals < 0):
        raise fail("bit_rock.wob", "weight on bit must be finite and >= 0 [N]", w_vals.tolist())
    tk = int(round(duration / HJ))
    T_end_tick = tk if abs(tk * HJ - duration) <= 1e-12 * max(1.0, duration) else -1
    return bp_t, bp_tick, r_vals, w_vals, T_end_tick




def _grid(duration: float, dt_out: float) -> np.ndarray:
    """The output grid (as the reference engine's), cached read-only: results share it."""
    key = (duration, dt_out)
    grid = _GRIDS.get(key)
    if grid is None:
        grid = _output_grid(duration, dt_out)
        grid.flags.writeable = False
        grid = _GRIDS.put(key, grid)
    return grid


@cached("fast.regions", 64)
def _regions(a: int, n_out: int, use_rec: bool) -> tuple[np.ndarray, np.ndarray, int]:
    """Capacity and start of each (mode, level) region of the step records (read-only), and the total."""
    if use_rec:
        # a level-j step covers 2^(a-j) output intervals
        gcap = np.tile(n_out // (1 << (a - np.arange(a))) + 2, 2).astype(np.int64)
    else:
        gcap = np.zeros(max(2 * a, 1), dtype=np.int64)
    gstart = np.zeros_like(gcap)
    gstart[1:] = np.cumsum(gcap)[:-1]
    gcap.flags.writeable = False
    gstart.flags.writeable = False
    return gcap, gstart, max(int(gcap.sum()), 1)


# --------------------------------------------------------------------------- per-thread buffers


def _scratch(N: int) -> tuple:
    """The kernel's irregular step tables per mode, a plain :class:`StepTable` tuple (reused per thread;
    the kernel overwrites them)."""
    cache = _TLS.__dict__.setdefault("scratch", {})
    hit = cache.get(N)
    if hit is None:
        P = N_EVAL
        hit = cache[N] = tuple(StepTable(np.zeros((2, P, 2, N), complex), np.zeros((2, P, 2)),
                                         np.zeros((2, P, 2, NU)), np.zeros((2, N), complex),
                                         np.zeros((2, N), complex), np.zeros((2, NU, N), complex)))
    return hit


def _run_buffers(N: int, n_out: int, n_rec: int, cap: int) -> tuple:
    """Reusable per-thread outputs of a recorded kernel run: modal rows, step records, events, peaks."""
    bufs = _TLS.__dict__.setdefault("run_buffers", {})
    key = (N, n_out, n_rec, cap)
    hit = bufs.get(key)
    if hit is None:
        hit = bufs[key] = (np.empty((n_out, N)), np.empty((n_rec, N + 1 + NU)), np.empty((n_rec, 3), np.int64),
                           np.empty(cap), np.empty(cap, np.int8), np.empty(cap, np.int8), np.empty(cap),
                           np.empty(cap))
        while len(bufs) > 4:
            bufs.pop(next(iter(bufs)))
    return hit


# --------------------------------------------------------------------------- single run


def _takes_rk(form: LoopForm) -> bool:
    """True for loops with a second nonlinearity (``sat``, a realistic actuator): the RK engine takes them."""
    return form.sat_gain != 0.0 or form.wrapped


def _raise_status(status: int, t: float, model: FastModel) -> None:
    """Raise :class:`~stickslip.errors.SimulationError` for a failed single run (the batch keeps the code)."""
    detail = {
        ST_ACCURACY: f"finest step {model.finest:.3g} s, tolerance per step as asked",
        ST_CHATTER: f"more than {MAX_EVENTS_PER_STEP} transitions within the largest step {model.h:.3g} s, "
        "which the fast engine does not resolve; use engine='reference'",
        ST_EVENTS_FULL: f"more than {MAX_EVENTS} events; use engine='reference'",
        ST_LOOP: "fast engine; use engine='reference'",
    }.get(int(status), "fast engine")
    raise_for(status, t, detail)


def _record_run(model: FastModel, run: Run, n_out: int, lazy: bool, states):
    """Run the kernel with full output (its event and peak buffers grow as it goes, without a rerun).

    Returns the kernel's :class:`Record`; ``out_eta`` is ``states`` (small models, states wanted), a fresh
    array (large models: every grid row is a modal row, kept by the lazy state source) or a work buffer.
    """
    N = model.N
    use_rec = bool(model.arrays["big_fits"])
    gcap, gstart, n_rec_max = _regions(model.a, n_out, use_rec)
    out_eta, rec, rec_i, ev_t, ev_kind, ev_mode, pk_t, pk_w = _run_buffers(N, n_out, n_rec_max, FIRST_CAPACITY)
    if not use_rec:
        out_eta = np.empty((n_out, N)) if lazy else states
    elif not lazy:
        out_eta = states
    out = Record(True, out_eta, np.full(n_out, UNWRITTEN, dtype=np.int8), ev_t, ev_kind, ev_mode, pk_t, pk_w,
                 np.zeros(N_INFO_I, dtype=np.int64), np.zeros(N_INFO_F), np.zeros(len(METRIC_NAMES) + 1),
                 use_rec, rec, rec_i, gstart.copy(), gcap.copy(), np.zeros_like(gcap))  # writeable: see simulate_fast
    ev_t, ev_kind, ev_mode, pk_t, pk_w = _run_single(model.arrays["pack"], tuple(run), tuple(out),
                                                     _scratch(N))
    return out._replace(ev_t=ev_t, ev_kind=ev_kind, ev_mode=ev_mode, pk_t=pk_t, pk_w=pk_w)


def _model_for(plant: Plant, top: TopDrive, dt_out: float, h: float | None) -> FastModel | None:
    """The prepared model of this plant and top drive, or None when the RK engine takes the top drive."""
    model = _known_model(plant, top, dt_out, h)
    if model is None:
        form = _loop_of(plant, top)
        if _takes_rk(form):
            return None
        model = _remember(plant, top, dt_out, h, _prepare(plant, form, dt_out, h))
    return model


def simulate_fast(
    plant: Plant,
    law: BitRockLaw,
    wob: Schedule,
    top: TopDrive,
    duration: float,
    dt_out: float = 0.01,
    x0: np.ndarray | None = None,
    h: float | None = None,
    tol: float = DEFAULT_TOL,
) -> Result:
    """Simulate the drillstring with exact stick/slip switching on the compiled engine.

    Same contract as :func:`~stickslip.sim.hybrid.simulate_hybrid` (columns,
    events, phases, peaks on the same output grid); ``meta["engine"] = "fast"``.
    This is the exact modal method for linear closed loops; a top drive whose
    loop form has a ``sat`` element or a realistic actuator (sliding-mode
    control, ``RealTopDrive``) is refused here — the orchestration layer
    (:func:`stickslip.runs.engines.simulate_compiled`, behind
    ``stickslip.simulate(..., engine="fast")``) hands it to the compiled
    Runge–Kutta engine :func:`stickslip.sim.rk.simulate_rk` instead.

    Parameters
    ----------
    plant, law, wob, top, duration, dt_out, x0
        As for :func:`~stickslip.sim.hybrid.simulate_hybrid`.
    h : float, optional
        Largest step [s] (default 1.28 s, rounded down to ``dt_out · 2^a``).
        The engine halves it where the friction or an event needs it.
    tol : float
        Bound on the bit-acceleration defect of the friction polynomial
        [rad/s²] per step (default 1e-6).

    Raises
    ------
    StickslipInputError
        Unsupported law or top drive, or a closed loop that cannot be
        diagonalised accurately.
    SimulationError
        A run whose accuracy the engine cannot guarantee (chattering, friction
        too stiff for the finest step, no progress); the message is the
        status's (:data:`stickslip.sim.status.MESSAGES`) with the finest step.
    """
    duration, dt_out = run_grid(duration, dt_out)
    if not (math.isfinite(tol) and tol > 0):
        raise fail("tol", "must be a finite number > 0 [rad/s^2]", tol)
    model = _model_for(plant, top, dt_out, h)
    if model is None:
        raise StickslipInputError(
            f"engine: {_refusal(_loop_of(plant, top))}; stickslip.simulate(..., engine='fast') hands such a top "
            "drive to the compiled Runge-Kutta engine (stickslip.runs.engines.simulate_compiled)"
        )
    law_id, par = law_parameters(law)
    grid = _grid(duration, dt_out)
    z0 = _initial(model, top, x0)
    bp_t, bp_tick, r_vals, w_vals, T_end_tick = _schedule_arrays(model, wob, model.schedule, duration)
    n_out = grid.size
    # writeable copies of the cached (read-only) schedule arrays: the kernel then has the argument types of
    # a batch run and is compiled once for both (read-only arrays are a separate numba type)
    run = Run(law_id, par, bp_t.copy(), bp_tick.copy(), r_vals.copy(), w_vals.copy(), duration, T_end_tick, z0,
              n_out, float(tol), KAPPA_MAX, model.kind == "linear", duration + 1.0)
    # every row is written, directly as a modal row or through a step record.  With step records (small
    # models) the few direct rows are written into the returned state array and converted in place;
    # otherwise every row is a modal row, converted with BLAS
    chan = _channel_set(model, top)
    lazy = chan is not None
    states = None if lazy else np.empty((n_out, model.N))
    out = _record_run(model, run, n_out, lazy, states)
    info_i, info_f = out.info_i, out.info_f
    if info_i[INFO_STATUS] != ST_OK:
        _raise_status(int(info_i[INFO_STATUS]), float(info_f[INFO_T_FAIL]), model)
    n_ev, n_pk = int(info_i[INFO_EVENTS]), int(info_i[INFO_PEAKS])
    events = (out.ev_t[:n_ev].copy(), out.ev_kind[:n_ev].copy(), out.ev_mode[:n_ev].copy(), int(info_i[INFO_MODE0]),
              out.pk_t[:n_pk].copy(), out.pk_w[:n_pk].copy())
    runs = (law_id, par, grid, bp_t, r_vals, w_vals)
    rows = (out.out_eta, out.out_mode)
    recs = (out.rec, out.rec_i, out.gstart, out.gcount)
    if lazy:
        columns, source = _channels(model, chan, rows, recs, runs)
        return _assemble_fast(model, grid, columns, None, events, out, tol, source)
    cols = np.empty((6, n_out))
    direct_done = not out.use_rec
    if direct_done:
        _modal_to_states(model, out.out_eta, _mode_runs(out.out_mode), states)
    _full_states(model, rows, recs, runs, states, cols, direct_done)
    m = model.m
    columns = dict(zip(BASE_COLUMNS, (grid, cols[0], cols[1], cols[2], cols[3], cols[4])))
    columns.update(top.columns(grid, states[:, m:], states[:, :m]))
    return _assemble_fast(model, grid, columns, states, events, out, tol, None)


def _assemble_fast(model, grid, columns, states, events, out, tol, source) -> Result:
    """The :class:`Result` of a run: columns, events, phases, peaks and the engine's counters."""
    info_i, info_f = out.info_i, out.info_f
    ev_t, ev_kind, ev_mode, mode0, pk_t, pk_w = events
    m = model.m
    evs = [Event(float(tt), EVENT_KINDS[int(kd)]) for tt, kd in zip(ev_t, ev_kind)]
    phases = _phases(ev_t, ev_mode, mode0, float(grid[-1]))
    peaks = [(float(tt), float(ww)) for tt, ww in zip(pk_t, pk_w)]
    meta = {
        "engine": "fast",
        "dt_out_s": float(model.dt_out),
        "duration_s": float(grid[-1]),
        "h_s": model.h,
        "finest_step_s": model.finest,
        "tol_rad_s2": float(tol),
        "n_steps": int(info_i[INFO_STEPS]),
        "n_rejected": int(info_i[INFO_REJECTED]),
        "n_irregular": int(info_i[INFO_IRREGULAR]),
        "error_bound_rad_s": float(info_f[INFO_ERROR_BOUND]),
        **model.modal_info,
    }
    x = None if states is None else states[:, :m]
    xk = None if states is None else states[:, m:]
    return Result(t=grid, columns=columns, states=x, controller_states=xk, events=evs, phases=phases,
                  peaks=peaks, meta=meta, state_source=source)


# --------------------------------------------------------------------------- batch


def batch_metrics(
    model: FastModel,
    law_ids: np.ndarray,
    law_params: np.ndarray,
    bp_times: np.ndarray,
    r_values: np.ndarray,
    w_values: np.ndarray,
    durations: np.ndarray | float,
    z0: np.ndarray | None = None,
    tol: float = DEFAULT_TOL,
    return_info: bool = False,
    parallel: bool = True,
):
    """Metrics of many runs of one model, without building Result objects (parallel over runs).

    Parameters
    ----------
    model : FastModel
        From :func:`prepare_fast` (its ``dt_out`` is the sampling of the metrics).
    law_ids : int array (R,)
        0 Karnopp, 1 Stribeck (see :func:`law_parameters`).
    law_params : array (R, 6)
        Law parameters per run (:func:`law_parameters`).
    bp_times : array (R, B)
        Schedule jump times [s] per run (WOB and reference together, sorted),
        padded with ``inf``; ``B`` may be 0.
    r_values, w_values : arrays (R, B + 1)
        Reference (speed [rad/s], or top torque [N·m] for an open-loop model)
        and weight on bit [N] from each jump on (column 0: from t = 0).
    durations : float or array (R,)
        Run lengths [s].
    z0 : array (R, N) or (R, m), optional
        Initial closed-loop (or plant) states; default zero.
    tol : float
        Defect tolerance [rad/s²] (as :func:`simulate_fast`).
    return_info : bool
        Also return an (R, 6) array (columns ``BATCH_INFO``): events, steps,
        rejected steps, failure time, error bound [rad/s], and the interior
        points of the two metric channels computed (the others were proven
        unable to change a metric: :mod:`~stickslip.sim.modal.metric_bounds`).
    parallel : bool
        Spread the runs over all numba threads (``prange``; its first
        compilation takes ~15 s, cached on disk) or use one thread (for a
        process pool or dask worker that parallelises itself).

    Returns
    -------
    ndarray (R, 7)
        Columns :data:`METRIC_NAMES`: peak bit speed [rad/s] (grid and
        located peaks), SSI over the second half [-], stick fraction over the
        second half [-], number of stick events, 2 % settling time of the bit
        speed to the reference before the first schedule jump [s] (NaN for an
        open-loop model or when not settled), peak |top torque| on the grid
        [N·m], kernel status (:class:`~stickslip.sim.status.Status`, 0 ok; a failed
        run's metrics are not valid; the other runs are unaffected).
    """
    law_ids = np.ascontiguousarray(np.asarray(law_ids, dtype=np.int64).ravel())
    R = law_ids.size
    law_params = np.ascontiguousarray(np.asarray(law_params, dtype=float).reshape(R, 6))
    bp_times = np.asarray(bp_times, dtype=float).reshape(R, -1)
    B = bp_times.shape[1]
    r_values = np.asarray(r_values, dtype=float).reshape(R, B + 1)
    w_values = np.asarray(w_values, dtype=float).reshape(R, B + 1)
    durations = np.broadcast_to(np.asarray(durations, dtype=float), (R,)).copy()
    if np.any(~np.isfinite(durations)) or np.any(durations <= 0):
        raise fail("durations", "must be finite and > 0 [s]", durations.tolist()[:5])
    batch = _batch_rows(model, law_ids, law_params, (bp_times, r_values, w_values), durations,
                        _batch_initial(model, z0, R), float(tol))
    out = np.zeros((R, len(METRIC_NAMES)))
    info = np.zeros((R, len(BATCH_INFO)))
    with threads(None if parallel else 1):
        _batch_parallel(model.arrays["pack"], tuple(batch), out, info)
    return (out, info) if return_info else out


def _batch_initial(model: FastModel, z0, R: int) -> np.ndarray:
    """Closed-loop initial states (R, N) of a batch from plant (R, m) or closed-loop (R, N) states."""
    if z0 is None:
        return np.zeros((R, model.N))
    z0 = np.asarray(z0, dtype=float).reshape(R, -1)
    if z0.shape[1] == model.m:
        return np.ascontiguousarray(np.concatenate([z0, np.zeros((R, model.N - model.m))], axis=1))
    if z0.shape[1] == model.N:
        return np.ascontiguousarray(z0.copy())
    raise fail("z0", f"needs m = {model.m} or N = {model.N} states per run", z0.shape[1])


def _on_tick(t: float, HJ: float) -> int:
    """The finest-step tick of time ``t`` [s], or -1 when ``t`` is not on one."""
    tk = int(round(t / HJ))
    return tk if abs(tk * HJ - t) <= 1e-12 * max(1.0, t) else -1


def _batch_rows(model: FastModel, law_ids, law_params, schedules, durations, z0s, tol: float) -> Batch:
    """The kernel's :class:`Batch`: per run its jumps inside ``(0, T)``, their ticks, values from each jump
    on, end tick, grid size and settling window (up to the first jump)."""
    bp_times, r_values, w_values = schedules
    R, B = bp_times.shape
    HJ = model.finest
    n_bp = np.zeros(R, np.int64)
    bp_t = np.full((R, max(B, 1)), np.inf)
    bp_tick = np.full((R, max(B, 1)), -1, np.int64)
    r_v = np.zeros((R, max(B, 1) + 1))
    w_v = np.zeros((R, max(B, 1) + 1))
    T_ticks = np.full(R, -1, np.int64)
    n_outs = np.zeros(R, np.int64)
    settle = np.zeros(R)
    for i in range(R):
        T = durations[i]
        sel = np.flatnonzero((bp_times[i] > 0) & (bp_times[i] < T))
        nb = sel.size
        n_bp[i] = nb
        bp_t[i, :nb] = bp_times[i, sel]
        r_v[i, 0] = r_values[i, 0]
        w_v[i, 0] = w_values[i, 0]
        r_v[i, 1 : nb + 1] = r_values[i, sel + 1]
        w_v[i, 1 : nb + 1] = w_values[i, sel + 1]
        for q in range(nb):
            bp_tick[i, q] = _on_tick(bp_t[i, q], HJ)
        T_ticks[i] = _on_tick(T, HJ)
        n_outs[i] = _output_grid(T, model.dt_out).size
        settle[i] = bp_t[i, 0] if nb else T + 1.0
    return Batch(law_ids, law_params, bp_t, bp_tick, r_v, w_v, n_bp, durations, T_ticks, z0s, n_outs, tol,
                 KAPPA_MAX, model.kind == "linear", settle)


def batch_runs(
    model: FastModel,
    laws,
    wobs,
    references=None,
    duration: float | np.ndarray = 100.0,
    z0: np.ndarray | None = None,
    tol: float = DEFAULT_TOL,
    parallel: bool = True,
    return_info: bool = False,
):
    """:func:`batch_metrics` from Python objects.

    ``laws``, ``wobs`` (Schedule or number [N]) and ``references`` (Schedule or
    number; default the model's own schedule) are single values or sequences
    of one per run (R = the longest); ``return_info`` as :func:`batch_metrics`.
    """
    def as_list(v):
        return list(v) if isinstance(v, (list, tuple)) else [v]

    laws_l, wobs_l = as_list(laws), as_list(wobs)
    refs_l = as_list(model.schedule if references is None else references)
    dur = np.atleast_1d(np.asarray(duration, dtype=float))
    R = max(len(laws_l), len(wobs_l), len(refs_l), dur.size)

    def pick(lst, i):
        return lst[i] if len(lst) > 1 else lst[0]

    ids, pars, rows = [], [], []
    for i in range(R):
        lid, par = law_parameters(pick(laws_l, i))
        wb = pick(wobs_l, i)
        wb = wb if isinstance(wb, Schedule) else Schedule.constant(float(wb))
        rf = pick(refs_l, i)
        rf = rf if isinstance(rf, Schedule) else Schedule.constant(float(rf))
        T = float(dur[i] if dur.size > 1 else dur[0])
        bps = sorted({*wb.breakpoints(0.0, T), *rf.breakpoints(0.0, T)})
        starts = [0.0, *bps]
        ids.append(lid)
        pars.append(par)
        rows.append((bps, [rf(s) for s in starts], [wb(s) for s in starts], T))
    B = max(len(rw[0]) for rw in rows)
    bp = np.full((R, B), np.inf)
    rv = np.zeros((R, B + 1))
    wv = np.zeros((R, B + 1))
    for i, (bps, rr, ww, _) in enumerate(rows):
        bp[i, : len(bps)] = bps
        rv[i, : len(rr)] = rr
        wv[i, : len(ww)] = ww
    durs = np.array([rw[3] for rw in rows])
    return batch_metrics(model, np.array(ids), np.array(pars), bp, rv, wv, durs, z0=z0, tol=tol,
                         return_info=return_info, parallel=parallel)
