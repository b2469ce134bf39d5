"""Accurate event-driven engine for the hybrid stick/slip drillstring.

Modes
-----
``stick``
    The bit speed is held at exactly 0 and the rock supplies ``T_b = T1``
    (eq. 3); the bit twist keeps following the collar.  The bit breaks away
    when ``|T1|`` reaches the static torque ``T_s``.
``slip`` (direction ``s = ±1``)
    ``T_b`` follows the law's slip torque.  When the bit speed returns to 0,
    the bit sticks if ``|T1| <= T_s`` there, otherwise it reverses.

Transitions are located by the root finding of :func:`scipy.integrate.solve_ivp`
on these conditions; schedule discontinuities (weight on bit, torque steps,
reference steps) are integration breakpoints.  Local maxima of the bit speed
are located the same way (root of the bit acceleration).
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from stickslip.bitrock import BitRockLaw
from stickslip.errors import SimulationError
from stickslip.model.statespace import Plant
from stickslip.results import BASE_COLUMNS, Event, Phase, Result
from stickslip.schedule import Schedule
from stickslip.sim.inputs import TopDrive

#: Default integrator tolerances: bit speed within 1e-4 rad/s of a run with
#: tolerances 100× tighter (checked in tests/sim/test_hybrid.py).
DEFAULT_RTOL = 1e-8
DEFAULT_ATOL = 1e-8
MAX_EVENTS = 100_000
#: A state beyond this magnitude means the loop diverged.
DIVERGED = 1e9
#: Longest projected wall time of one reference run [s]; a run projected beyond it (after
#: :data:`WARMUP_S` of work) stops with a :class:`SimulationError` naming the fast engine.
MAX_WALL_S = 1800.0
#: Wall time [s] measured before the projection is trusted.
WARMUP_S = 5.0
#: Largest projected memory of a reference run's dense output [bytes]: every step's interpolant is kept
#: until the output grid is sampled (DOP853: 8 state vectors per step, about 15 right-hand-side calls),
#: so a long stiff run fills the memory before its time budget is reached (a 430-element string:
#: 15.7 GB after 10 min).  A run projected beyond it stops with a :class:`SimulationError` naming the
#: fast engine.
MAX_DENSE_BYTES = 4 * 2**30
#: Bytes of dense output counted per right-hand-side call and state (an upper bound over the methods) [-].
DENSE_BYTES_PER_CALL_STATE = 8.0
#: Right-hand-side calls before the memory projection is trusted [-].
MEMORY_WARMUP_CALLS = 4096
#: Called with the simulated time [s] while a reference run progresses (set by :func:`reporting`).
_PROGRESS: contextvars.ContextVar = contextvars.ContextVar("stickslip_hybrid_progress", default=None)


@contextlib.contextmanager
def reporting(callback):
    """Call ``callback(t)`` with the simulated time [s] while reference runs in this context progress."""
    token = _PROGRESS.set(callback)
    try:
        yield
    finally:
        _PROGRESS.reset(token)


@contextlib.contextmanager
def show_progress(duration: float, enabled: bool = True):
    """A rich progress bar on stderr over the simulated time of reference runs (no-op when disabled)."""
    if not enabled:
        yield
        return
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeRemainingColumn

    columns = [TextColumn("reference engine"), BarColumn(), TextColumn("{task.completed:.0f}/{task.total:.0f} s"),
               TimeRemainingColumn()]
    with Progress(*columns, console=Console(stderr=True), transient=True) as bar:
        task = bar.add_task("run", total=duration)
        with reporting(lambda t: bar.update(task, completed=min(t, duration))):
            yield


class _Watch:
    """Counts right-hand-side calls: reports progress and stops runs projected beyond :data:`MAX_WALL_S` or
    :data:`MAX_DENSE_BYTES` (``n_states`` states each)."""

    def __init__(self, duration: float, n_states: int = 0) -> None:
        self.duration = duration
        self.n_states = n_states
        self.calls = 0
        self.tic = time.perf_counter()
        self.progress = _PROGRESS.get()

    def wrap(self, fun):
        def watched(t, zz):
            self.calls += 1
            if not self.calls & 255:
                self.tick(t)
            return fun(t, zz)

        return watched

    def tick(self, t: float) -> None:
        elapsed = time.perf_counter() - self.tic
        if self.progress is not None:
            self.progress(t)
        if self.calls >= MEMORY_WARMUP_CALLS and t > 0:
            memory = self.calls * DENSE_BYTES_PER_CALL_STATE * self.n_states * max(1.0, self.duration / t)
            if memory > MAX_DENSE_BYTES:
                raise SimulationError(
                    f"the reference engine would need about {_size(memory)} of memory for this run "
                    f"({t:.4g} of {self.duration:g} s simulated in {self.calls} evaluations of "
                    f"{self.n_states} states; limit "
                    f"{_size(MAX_DENSE_BYTES)}): use engine = 'fast' or a shorter duration"
                )
        if elapsed > WARMUP_S and t > 0:
            projected = elapsed * self.duration / t
            if projected > MAX_WALL_S:
                raise SimulationError(
                    f"the reference engine would need about {_span(projected)} for this run "
                    f"({t:.4g} of {self.duration:g} s simulated in {elapsed:.1f} s, {self.calls} evaluations; "
                    f"limit {_span(MAX_WALL_S)}): use engine = 'fast' or a shorter duration"
                )


def _size(n_bytes: float) -> str:
    """A memory size for messages: KiB, MiB or GiB."""
    for unit, size in (("GiB", 2**30), ("MiB", 2**20)):
        if n_bytes >= size:
            return f"{n_bytes / size:.0f} {unit}"
    return f"{n_bytes / 2**10:.0f} KiB"


def _span(seconds: float) -> str:
    """A wall time for messages: seconds below 2 min, minutes above."""
    return f"{seconds:.0f} s" if seconds < 120 else f"{seconds / 60:.0f} min"


@dataclass
class _Segment:
    t0: float
    t1: float
    sol: object
    mode: str  # "stick", "slip+", "slip-"


def _output_grid(duration: float, dt_out: float) -> np.ndarray:
    steps = int(round(duration / dt_out))
    if abs(steps * dt_out - duration) > 1e-9 * max(1.0, duration):
        steps = int(math.ceil(duration / dt_out - 1e-9))
    grid = np.arange(steps + 1) * dt_out
    grid[-1] = duration
    return grid


def _mode_dynamics(plant: Plant, law: BitRockLaw, wob: Schedule, top: TopDrive, k: int):
    """The right-hand sides, switching events and mode choice of :func:`simulate_hybrid`.

    ``k`` is the number of controller states appended to the plant state.
    Returns ``(rhs_stick, make_slip, stick_events, choose_mode)``: the stuck-bit
    dynamics (``A_stick``, Eq. (5) with ω_b held at zero), a factory of the
    slipping dynamics for a direction and a WOB with its events (the bit speed
    reaching zero, a torque peak), the breakaway events ``T1 = ±T_s`` and the
    mode at a restart.
    """
    m = plant.m
    bit = plant.bit
    A = np.ascontiguousarray(plant.A)
    A_stick = np.ascontiguousarray(plant.stick_matrix())
    B = plant.B
    B1 = plant.B1
    T1_row = plant.T1_row
    torque = top.torque
    ctrl_derivative = top.derivative

    def rhs_stick(t, zz):
        x = zz[:m]
        u = torque(t, zz[m:], x)
        dx = A_stick @ x + B * u
        if k:
            return np.concatenate([dx, ctrl_derivative(t, zz[m:], x, u)])
        return dx

    def make_slip(direction: float, w: float):
        def rhs_slip(t, zz):
            x = zz[:m]
            u = torque(t, zz[m:], x)
            dx = A @ x + B * u + B1 * law.slip_torque(x[bit], w, direction)
            if k:
                return np.concatenate([dx, ctrl_derivative(t, zz[m:], x, u)])
            return dx

        def stops(t, zz):
            return direction * zz[bit]

        stops.terminal = True
        stops.direction = -1

        def peak(t, zz):
            x = zz[:m]
            return direction * (T1_row @ x - law.slip_torque(x[bit], w, direction))

        peak.terminal = False
        peak.direction = -1
        return rhs_slip, [stops, peak]

    def stick_events(ts: float):
        def forward(t, zz):
            return T1_row @ zz[:m] - ts

        def backward(t, zz):
            return T1_row @ zz[:m] + ts

        forward.terminal = backward.terminal = True
        forward.direction = 1
        backward.direction = -1
        return [forward, backward]

    def choose_mode(zz: np.ndarray, t: float) -> str:
        """Mode at a restart point with the bit at rest or moving."""
        if zz[bit] > 0:
            return "slip+"
        if zz[bit] < 0:
            return "slip-"
        t1 = float(T1_row @ zz[:m])
        ts = law.static_torque(wob(t))
        if abs(t1) <= ts:
            return "stick"
        return "slip+" if t1 > 0 else "slip-"

    return rhs_stick, make_slip, stick_events, choose_mode


def _solve_segment(fun, t: float, t_end: float, z: np.ndarray, evs, method: str, rtol: float, atol: float,
                   max_step: float):
    """Integrate one mode from ``t`` to ``t_end`` [s] (or its first terminal event); fail on divergence."""
    sol = solve_ivp(
        fun, (t, t_end), z, method=method, rtol=rtol, atol=atol,
        events=evs, dense_output=True, max_step=max_step,
    )
    if sol.status < 0:
        raise SimulationError(f"integration failed at t = {sol.t[-1]:.6g} s: {sol.message}")
    if not np.all(np.isfinite(sol.y[:, -1])) or np.max(np.abs(sol.y[:, -1])) > DIVERGED:
        raise SimulationError(
            f"the simulation diverged at t = {sol.t[-1]:.6g} s (a state exceeded {DIVERGED:g}): "
            "the closed loop is unstable as configured"
        )
    return sol


def simulate_hybrid(
    plant: Plant,
    law: BitRockLaw,
    wob: Schedule,
    top: TopDrive,
    duration: float,
    dt_out: float = 0.01,
    x0: np.ndarray | None = None,
    rtol: float = DEFAULT_RTOL,
    atol: float = DEFAULT_ATOL,
    method: str = "DOP853",
    max_step: float = np.inf,
) -> Result:
    """Simulate the drillstring with exact stick/slip switching.

    Parameters
    ----------
    plant : Plant
        State-space model (5).
    law : BitRockLaw
        Bit–rock interaction.
    wob : Schedule
        Weight on bit [N] over time [s].
    top : TopDrive
        Top-drive torque source (constant, schedule or controller).
    duration : float
        End time [s].
    dt_out : float
        Output grid step [s].
    x0 : ndarray, optional
        Initial plant state (default zero: at rest, springs relaxed, bit stuck).
    rtol, atol : float
        Integrator tolerances.
    method : str
        :func:`scipy.integrate.solve_ivp` method.
    max_step : float
        Largest integrator step [s].

    Returns
    -------
    Result
    """
    m = plant.m
    bit = plant.bit
    T1_row = plant.T1_row
    J_b = float(plant.string.J[-1])
    x0 = np.zeros(m) if x0 is None else np.asarray(x0, dtype=float).copy()
    z = np.concatenate([x0, np.asarray(top.initial_state(), dtype=float)])
    rhs_stick, make_slip, stick_events, choose_mode = _mode_dynamics(plant, law, wob, top, z.size - m)

    breaks = sorted({0.0, duration, *wob.breakpoints(0.0, duration), *top.breakpoints(0.0, duration)})
    # Sampled-data inputs update their discrete states at every breakpoint (and at t = 0).
    update = getattr(top, "update", None)
    if update is not None:
        z[m:] = update(0.0, z[m:], z[:m])
    segments: list[_Segment] = []
    events: list[Event] = []
    peaks: list[tuple[float, float]] = []
    watch = _Watch(duration, z.size)
    t = 0.0
    mode = choose_mode(z, t)
    n_events = 0
    for t_end in breaks[1:]:
        if t > 0.0 and update is not None:
            z[m:] = update(t, z[m:], z[:m])
        if t > 0.0:
            # Schedules may have changed T_s or the drive: re-check a stuck bit.
            if mode == "stick":
                new = choose_mode(z, t)
                if new != "stick":
                    events.append(Event(t, "slip"))
                    mode = new
        while t < t_end:
            w = wob(t)
            if mode == "stick":
                fun, evs = rhs_stick, stick_events(law.static_torque(w))
            else:
                fun, evs = make_slip(1.0 if mode == "slip+" else -1.0, w)
            sol = _solve_segment(watch.wrap(fun), t, t_end, z, evs, method, rtol, atol, max_step)
            if mode != "stick":
                for tp, zp in zip(sol.t_events[1], sol.y_events[1]):
                    if mode == "slip+":
                        peaks.append((float(tp), float(zp[bit])))
            segments.append(_Segment(t, float(sol.t[-1]), sol.sol, mode))
            z = sol.y[:, -1].copy()
            t_new = float(sol.t[-1])
            if sol.status == 1:  # a terminal event
                n_events += 1
                if n_events > MAX_EVENTS:
                    raise SimulationError(f"more than {MAX_EVENTS} stick/slip events: chattering at t = {t_new:.6g} s")
                z[bit] = 0.0
                if mode == "stick":
                    t1 = float(T1_row @ z[:m])
                    mode = "slip+" if t1 > 0 else "slip-"
                    events.append(Event(t_new, "slip"))
                else:
                    new = choose_mode(z, t_new)
                    if new == "stick":
                        events.append(Event(t_new, "stick"))
                    elif new != mode:
                        events.append(Event(t_new, "reverse"))
                    mode = new
            t = t_new
            if t_end - t <= 1e-12 * max(1.0, t_end):
                t = t_end

    return _assemble(plant, law, wob, top, duration, dt_out, segments, events, peaks, m, J_b)


def _assemble(plant, law, wob, top, duration, dt_out, segments, events, peaks, m, J_b) -> Result:
    grid = _output_grid(duration, dt_out)
    bit = plant.bit
    z = np.empty((grid.size, m + top.n_states))
    modes = np.empty(grid.size, dtype=object)
    starts = np.array([s.t0 for s in segments])
    idx = np.clip(np.searchsorted(starts, grid, side="right") - 1, 0, len(segments) - 1)
    # grid and segments are both sorted: each segment owns a contiguous slice of the grid
    bounds = np.searchsorted(idx, np.arange(len(segments) + 1), side="left")
    for i, seg in enumerate(segments):
        a, b = bounds[i], bounds[i + 1]
        if b > a:
            z[a:b] = seg.sol(np.clip(grid[a:b], seg.t0, seg.t1)).T
            modes[a:b] = seg.mode
    x = z[:, :m]
    xk = z[:, m:]
    stick = modes == "stick"
    x[stick, bit] = 0.0
    from stickslip.sim.common import prominent_peaks  # numba only when a run is assembled

    peaks = prominent_peaks(peaks, grid, x[:, bit])  # the compiled engines' peak definition
    wob_t = wob.at(grid)
    u = np.array([top.torque(tt, xk[i], x[i]) for i, tt in enumerate(grid)])
    t1 = x @ plant.T1_row
    tb = np.where(
        stick,
        t1,
        [law.slip_torque(x[i, bit], wob_t[i], 1.0 if modes[i] == "slip+" else -1.0) for i in range(grid.size)],
    )
    columns = dict(
        zip(
            BASE_COLUMNS,
            (grid, x[:, 0], x[:, bit], u, tb.astype(float), wob_t.astype(float)),
        )
    )
    columns.update(top.columns(grid, xk, x))
    phases = []
    for seg in segments:
        if phases and phases[-1].mode == seg.mode and abs(phases[-1].t1 - seg.t0) < 1e-12:
            phases[-1] = Phase(phases[-1].t0, seg.t1, seg.mode)
        else:
            phases.append(Phase(seg.t0, seg.t1, seg.mode))
    return Result(
        t=grid,
        columns=columns,
        states=x,
        controller_states=xk,
        events=events,
        phases=phases,
        peaks=peaks,
        meta={"engine": "reference", "dt_out_s": dt_out, "duration_s": duration},
    )
