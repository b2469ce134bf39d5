"""One 100-s run: the fast engine vs the reference engine vs a plain scipy event-driven solver.

Usage: python benchmarks/bench_single.py [--reps 30] [--scenario paper-closed-loop]
Writes JSON to stdout and benchmarks/results/single.json.

All three in the same process, on the same scenario, against a tight-tolerance solution
(reference engine, rtol = atol = 1e-11):

* ``fast``: :func:`stickslip.sim.fast.simulate_fast`, after a warm-up call (JIT compiled, the
  closed-loop model prepared and cached), best of ``--reps``; also ``fast_cold_model`` with the
  model cache cleared before every call (diagonalisation and step tables included), and ``api``:
  ``stickslip.simulate(scenario, engine="fast")`` as a user calls it (the Result's columns
  built, its full state arrays left to first access).
* ``reference``: :func:`stickslip.sim.hybrid.simulate_hybrid` at its default tolerances.
* ``plain_scipy``: written out below with plain numpy right-hand sides, ``solve_ivp`` (DOP853)
  events for the stick/slip switching and dense output on the grid; only the model matrices
  come from stickslip (plant and the controller's linear form), none of its engine code.  Run
  at several tolerances; "comparable accuracy" is the loosest one whose bit-speed error is
  within the 1e-3 rad/s accuracy target, "matched accuracy" the loosest one at least as
  accurate as the fast engine.
* ``numbalsoda_dop853`` (open loop only, when ``numbalsoda`` is installed: an optional peer whose
  build needs a Fortran compiler): NumbaLSODA's compiled DOP853 with event location by the driver in
  ``peer_numbalsoda.py``, at several tolerances, and its ratio at matched accuracy; also the time spent
  inside its DOP853 calls at that tolerance (the rest is the Python event driver).
* ``lower_bound``: the run's arithmetic (flops) and output bytes over this machine's GEMM flop rate and
  array-fill rate, measured in the same run (:func:`lower_bound`), and the API's ratio to it.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np
from scipy.integrate import solve_ivp

import stickslip
from common import ROOT, best_of, host, write_result
import stickslip.sim.fast as fast_engine
from stickslip.sim.fast import simulate_fast
from stickslip.sim.hybrid import simulate_hybrid
from stickslip.sim.inputs import TorqueSchedule

TARGET_RATIO = 50.0
TARGET_ERROR = 1e-3
PLAIN_TOLERANCES = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10)
NUMBALSODA_TOLERANCES = (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12)


# --------------------------------------------------------------------------- plain scipy solver


def closed_loop_matrices(plant, top):
    """ż = A z + b_r r + b_d T_b for slip and stick, built by hand from the model matrices."""
    m, b = plant.m, plant.bit
    A_stick_plant = plant.A.copy()
    A_stick_plant[b, :] = 0.0
    A_stick_plant[:, b] = 0.0
    if isinstance(top, TorqueSchedule):
        return {"A_slip": plant.A.copy(), "A_stick": A_stick_plant, "b_r": plant.B.copy(), "b_d": plant.B1.copy(),
                "sched": top.schedule, "N": m}
    lf = top.linear_form()
    Ak, Bk, Ck, Dk = (np.atleast_2d(np.asarray(v, dtype=float)) for v in (lf.A, lf.B, lf.C, lf.D))
    k = Ak.shape[0]
    N = m + k
    out = {}
    for name, Ap in (("A_slip", plant.A), ("A_stick", A_stick_plant)):
        M = np.zeros((N, N))
        M[:m, :m] = Ap + Dk[0, 0] * np.outer(plant.B, plant.C)
        M[:m, m:] = np.outer(plant.B, Ck[0])
        M[m:, :m] = np.outer(Bk[:, 0], plant.C)
        M[m:, m:] = Ak
        out[name] = M
    out["b_r"] = np.concatenate([plant.B * Dk[0, 1], Bk[:, 1]])
    out["b_d"] = np.concatenate([plant.B1, np.zeros(k)])
    out["sched"] = top.reference
    out["N"] = N
    return out


def plain_scipy(plant, law, wob, top, duration, dt_out, rtol, atol, mats=None):
    """Event-driven stick/slip with solve_ivp; returns the states on the output grid."""
    mats = mats or closed_loop_matrices(plant, top)
    A_slip, A_stick, b_r, b_d, N = mats["A_slip"], mats["A_stick"], mats["b_r"], mats["b_d"], mats["N"]
    sched = mats["sched"]
    bit = plant.bit
    t1row = np.concatenate([plant.T1_row, np.zeros(N - plant.m)])
    steps = int(round(duration / dt_out))
    grid = np.arange(steps + 1) * dt_out
    grid[-1] = duration
    breaks = sorted({0.0, duration, *wob.breakpoints(0.0, duration), *sched.breakpoints(0.0, duration)})
    z = np.zeros(N)
    t = 0.0
    mode = 0  # 0 stick, +1 / -1 slip
    segments = []
    for t_end in breaks[1:]:
        W, r = wob(t), sched(t)
        Ts = law.static_torque(W)
        if mode == 0 and abs(t1row @ z) > Ts:
            mode = 1 if t1row @ z > 0 else -1
        while t < t_end:
            if mode == 0:
                c = b_r * r

                def f(tt, zz, c=c):
                    return A_stick @ zz + c

                def up(tt, zz, Ts=Ts):
                    return t1row @ zz - Ts

                def down(tt, zz, Ts=Ts):
                    return t1row @ zz + Ts

                up.terminal = down.terminal = True
                up.direction, down.direction = 1, -1
                events = [up, down]
            else:
                d = float(mode)
                c = b_r * r

                def f(tt, zz, d=d, W=W, c=c):
                    return A_slip @ zz + c + b_d * law.slip_torque(zz[bit], W, d)

                def stop(tt, zz, d=d):
                    return d * zz[bit]

                stop.terminal, stop.direction = True, -1
                events = [stop]
            sol = solve_ivp(f, (t, t_end), z, method="DOP853", rtol=rtol, atol=atol, events=events,
                            dense_output=True)
            segments.append((t, sol.t[-1], sol.sol, mode))
            z = sol.y[:, -1].copy()
            t = float(sol.t[-1])
            if sol.status == 1:
                z[bit] = 0.0
                t1 = t1row @ z
                if mode == 0:
                    mode = 1 if t1 > 0 else -1
                else:
                    mode = 0 if abs(t1) <= Ts else (1 if t1 > 0 else -1)
            if t_end - t <= 1e-12 * max(1.0, t_end):
                t = t_end
    out = np.empty((grid.size, N))
    starts = np.array([s[0] for s in segments])
    idx = np.clip(np.searchsorted(starts, grid, side="right") - 1, 0, len(segments) - 1)
    for i, (a, b_, sol, mo) in enumerate(segments):
        sel = idx == i
        if np.any(sel):
            out[sel] = sol(np.clip(grid[sel], a, b_)).T
            if mo == 0:
                out[sel, bit] = 0.0
    return grid, out


# --------------------------------------------------------------------------- lower bound


def machine_peaks(n_out: int, n_cols: int, reps: int = 30) -> dict:
    """This machine's rates for the bound, measured now on one thread: a numpy GEMM's flop rate
    (256 × 256, L2-resident like the engine's tables) and the rate of allocating and filling an array of
    the run's output size (``n_cols × n_out`` float64, as a Result's columns are produced)."""
    from threadpoolctl import threadpool_limits

    rng = np.random.default_rng(0)
    a, b = rng.random((256, 256)), rng.random((256, 256))
    with threadpool_limits(1):
        a @ b
        t_gemm, _ = best_of(lambda: a @ b, reps)

    def fill():
        out = np.empty((n_cols, n_out))
        out.fill(1.0)
        return out

    t_fill, _ = best_of(fill, reps)
    return {"gemm_flop_per_s": 2 * 256**3 / t_gemm, "fill_bytes_per_s": n_cols * n_out * 8 / t_fill}


def lower_bound(res, model, n_channels: int, peaks: dict) -> dict:
    """Arithmetic and memory lower bound of one run (the fast engine's method, counted generously low).

    Flops: at every output point each linear output channel is a dot product with the real modal row and
    the step's inputs ``[η (N), r, g (NU)]`` (2 flops per term) plus the bit torque from the law (≈ 10);
    per accepted step the end update ``2N(2 + NU)``, the free response at the N_EVAL evaluation points
    ``4 N_EVAL N`` and one Newton solve of the ``NU − 1`` collocation unknowns ``2 (NU − 1)^3``.
    Bytes: the columns written (the shared time grid excluded).  Time: ``max(flops / GEMM rate, bytes /
    fill rate)`` — either alone would take at least that long.
    """
    from stickslip.sim.modal.constants import N_EVAL, NU

    N = model.N
    n_out = res.t.size
    per_point = 2 * (N + 1 + NU) * n_channels + 10
    per_step = 2 * N * (2 + NU) + 4 * N_EVAL * N + 2 * (NU - 1) ** 3
    flops = n_out * per_point + res.meta["n_steps"] * per_step
    n_bytes = 8 * n_out * (len(res.columns) - 1)
    t_flops = flops / peaks["gemm_flop_per_s"]
    t_bytes = n_bytes / peaks["fill_bytes_per_s"]
    return {"flops": flops, "bytes": n_bytes, "flops_time_s": t_flops, "bytes_time_s": t_bytes,
            "bound_s": max(t_flops, t_bytes), **peaks}


def fast_lower_bound(p, top, res, dt: float) -> dict | None:
    """:func:`lower_bound` of a modal-engine run (None for a run of the Runge–Kutta engine)."""
    from stickslip.sim.modal.output import _channel_set
    from stickslip.sim.modal.prepare import prepare_fast

    if res.meta.get("method") == "rk":
        return None
    model = prepare_fast(p, top, dt_out=dt)
    chan = _channel_set(model, top)
    n_channels = model.m + model.k if chan is None else int(chan[1].shape[2])
    return lower_bound(res, model, n_channels, machine_peaks(res.t.size, len(res.columns) - 1))


# --------------------------------------------------------------------------- optional peer


def numbalsoda_peer(p, law, wob, top, T, dt, truth, err_fast, t_fast, reps) -> dict | None:
    """NumbaLSODA's DOP853 on an open loop (``peer_numbalsoda.py``) at several tolerances, and the ratio
    at matched accuracy (the loosest tolerance at least as accurate as the fast engine); None when
    NumbaLSODA is not installed or the run is not an open loop with constant pieces."""
    import peer_numbalsoda

    if not (peer_numbalsoda.available() and isinstance(top, TorqueSchedule)):
        return None
    if wob.breakpoints(0.0, T) or top.schedule.breakpoints(0.0, T):
        return None
    peer = peer_numbalsoda.NumbaLsodaOpenLoop(p, law, wob, top.schedule, T, dt)
    peer.run(1e-6, 1e-6)  # compiled
    runs = []
    for tol in NUMBALSODA_TOLERANCES:
        t_peer, z = best_of(lambda tol=tol: peer.run(tol, tol), max(3, reps // 5))
        runs.append({"rtol": tol, "atol": tol, "time_s": t_peer,
                     "max_bit_speed_error_rad_s": float(np.max(np.abs(z[:, p.bit] - truth)))})
    matched = next((c for c in runs if c["max_bit_speed_error_rad_s"] <= err_fast), None)
    out = {"runs": runs, "matched": matched, "matched_over_fast": None if matched is None else matched["time_s"] / t_fast}
    if matched is not None:
        # the time inside the DOP853 calls (the rest is the Python event driver), best of the same reps
        calls = []
        for _ in range(max(3, reps // 5)):
            peer.run(matched["rtol"], matched["atol"])
            calls.append(peer.in_calls_s)
        out["in_dop853_calls_s"] = min(calls)
        out["in_dop853_calls_over_fast"] = min(calls) / t_fast
    return out


# --------------------------------------------------------------------------- measurement


def measure(name: str, reps: int) -> dict:
    sc = stickslip.load_scenario(ROOT / "scenarios" / f"{name}.toml")
    p, law, wob, top, x0 = sc.plant(), sc.law, sc.wob, sc.top_drive(), sc.initial_state()
    T, dt = sc.duration, sc.dt_out
    args = (p, law, wob, top, T)

    t0 = time.perf_counter()
    tight = simulate_hybrid(*args, dt_out=dt, x0=x0, rtol=1e-11, atol=1e-11)
    t_tight = time.perf_counter() - t0
    truth = tight.omega_bit

    # fast engine: warm-up (JIT from the disk cache, model cached), then best of reps
    t0 = time.perf_counter()
    simulate_fast(*args, dt_out=dt, x0=x0)
    t_first = time.perf_counter() - t0
    t_fast, res_fast = best_of(lambda: simulate_fast(*args, dt_out=dt, x0=x0), reps)

    def cold_model():
        fast_engine.clear_caches()
        return simulate_fast(*args, dt_out=dt, x0=x0)

    t_fast_cold, _ = best_of(cold_model, max(3, reps // 3))

    # the public API (scenario -> Result), as a user calls it
    stickslip.simulate(sc, engine="fast")
    t_api, res_api = best_of(lambda: stickslip.simulate(sc, engine="fast"), reps)
    err_api = float(np.max(np.abs(res_api.omega_bit - truth)))
    err_fast = float(np.max(np.abs(res_fast.omega_bit - truth)))

    bound = fast_lower_bound(p, top, res_api, dt)

    t_ref, res_ref = best_of(lambda: simulate_hybrid(*args, dt_out=dt, x0=x0), max(3, reps // 5))
    err_ref = float(np.max(np.abs(res_ref.omega_bit - truth)))

    mats = closed_loop_matrices(p, top)
    plain = []
    for tol in PLAIN_TOLERANCES:
        t_plain, (grid, z) = best_of(lambda tol=tol: plain_scipy(p, law, wob, top, T, dt, tol, tol, mats),
                                     max(3, reps // 5))
        assert np.allclose(grid, tight.t)
        plain.append({"rtol": tol, "atol": tol, "time_s": t_plain,
                      "max_bit_speed_error_rad_s": float(np.max(np.abs(z[:, p.bit] - truth)))})
    peer = numbalsoda_peer(p, law, wob, top, T, dt, truth, err_fast, t_fast, reps)
    comparable = next((c for c in plain if c["max_bit_speed_error_rad_s"] <= TARGET_ERROR), None)
    matched = next((c for c in plain if c["max_bit_speed_error_rad_s"] <= err_fast), None)

    def ratio(c, t):
        return None if c is None else c["time_s"] / t

    return {
        "scenario": name,
        "duration_s": T,
        "dt_out_s": dt,
        "closed_loop_states": int(res_fast.states.shape[1] + res_fast.controller_states.shape[1]),
        "n_events": len(tight.events),
        "tight_reference": {"rtol": 1e-11, "atol": 1e-11, "time_s": t_tight},
        "fast": {
            "time_s": t_fast,
            "first_call_in_process_s": t_first,
            "cold_model_time_s": t_fast_cold,
            "api_time_s": t_api,
            "api_max_bit_speed_error_rad_s": err_api,
            "max_bit_speed_error_rad_s": err_fast,
            "max_event_time_error_s": float(max((abs(a.t - b.t) for a, b in zip(res_fast.events, tight.events)),
                                                default=0.0)),
            "same_events": [e.kind for e in res_fast.events] == [e.kind for e in tight.events],
            "steps": res_fast.meta["n_steps"],
            "irregular_steps": res_fast.meta["n_irregular"],
            "events": len(res_fast.events),
            "time_per_step_s": t_fast / res_fast.meta["n_steps"],
            "rejected_steps": res_fast.meta["n_rejected"],
            "largest_step_s": res_fast.meta["h_s"],
            "error_bound_rad_s": res_fast.meta["error_bound_rad_s"],
        },
        "lower_bound": bound,
        "api_over_lower_bound": None if bound is None else t_api / bound["bound_s"],
        "fast_over_lower_bound": None if bound is None else t_fast / bound["bound_s"],
        "reference": {"rtol": 1e-8, "atol": 1e-8, "time_s": t_ref, "max_bit_speed_error_rad_s": err_ref},
        "plain_scipy": plain,
        "numbalsoda_dop853": peer,
        "plain_scipy_comparable": comparable,
        "plain_scipy_matched": matched,
        "ratios": {
            "plain_comparable_over_fast": ratio(comparable, t_fast),
            "plain_matched_over_fast": ratio(matched, t_fast),
            "plain_comparable_over_fast_cold_model": ratio(comparable, t_fast_cold),
            "plain_comparable_over_api": ratio(comparable, t_api),
            "plain_matched_over_api": ratio(matched, t_api),
            "reference_over_fast": t_ref / t_fast,
        },
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=30)
    ap.add_argument("--scenario", action="append", help="scenario name(s) (default: paper-closed-loop, paper-open-loop)")
    args = ap.parse_args()
    names = args.scenario or ["paper-closed-loop", "paper-open-loop"]
    cases = [measure(n, args.reps) for n in names]
    head = cases[0]
    out = {
        "benchmark": "single",
        "host": host(),
        "load_average": os.getloadavg(),
        "targets": {"plain_over_fast": TARGET_RATIO, "max_bit_speed_error_rad_s": TARGET_ERROR},
        "headline": {
            "scenario": head["scenario"],
            "fast_s": head["fast"]["time_s"],
            "api_s": head["fast"]["api_time_s"],
            "fast_error_rad_s": head["fast"]["max_bit_speed_error_rad_s"],
            "lower_bound_s": head["lower_bound"]["bound_s"] if head["lower_bound"] else None,
            "api_over_lower_bound": head["api_over_lower_bound"],
            "meets_lower_bound_target": (head["api_over_lower_bound"] or math.inf) <= 3.0,
            "reference_s": head["reference"]["time_s"],
            "reference_over_fast": head["ratios"]["reference_over_fast"],
            # reading 1: plain scipy loosened until it just meets the 1e-3 rad/s target
            "plain_scipy_s": head["plain_scipy_comparable"]["time_s"] if head["plain_scipy_comparable"] else None,
            "plain_over_fast": head["ratios"]["plain_comparable_over_fast"],
            "plain_over_api": head["ratios"]["plain_comparable_over_api"],
            "meets_ratio_target": (head["ratios"]["plain_comparable_over_api"] or 0.0) >= TARGET_RATIO,
            # reading 2: plain scipy at least as accurate as the fast engine
            "plain_scipy_matched_s": head["plain_scipy_matched"]["time_s"] if head["plain_scipy_matched"] else None,
            "plain_matched_over_api": head["ratios"]["plain_matched_over_api"],
            "meets_ratio_target_matched_accuracy": (head["ratios"]["plain_matched_over_api"] or 0.0) >= TARGET_RATIO,
            "meets_error_target": head["fast"]["max_bit_speed_error_rad_s"] <= TARGET_ERROR,
        },
        "cases": cases,
    }
    by_name = {c["scenario"]: c for c in cases}
    if {"paper-closed-loop", "paper-open-loop"} <= set(by_name):
        # open loop (stick-slip: events) against closed loop, engine time per step
        ol = by_name["paper-open-loop"]
        out["open_loop_numbalsoda_matched_over_fast"] = (ol["numbalsoda_dop853"] or {}).get("matched_over_fast")
        out["open_over_closed_per_step"] = (by_name["paper-open-loop"]["fast"]["time_per_step_s"]
                                            / by_name["paper-closed-loop"]["fast"]["time_per_step_s"])
    write_result("single", out)


if __name__ == "__main__":
    main()
