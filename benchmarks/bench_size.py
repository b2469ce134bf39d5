"""Cost of the fast engine vs model size: n = 4, 16, 64, 256 degrees of freedom, 100 s closed loop.

Usage: python benchmarks/bench_size.py [--sizes 4 16 64 256] [--reps 3] [--check-upto 64]
       [--big-sizes 128 256 512 1024] [--threads 1 2] [--dense-upto 256] [--previous-prepare-upto 512]
       [--only-big]
Writes JSON to stdout and benchmarks/results/size.json.

Each size is ``preset("paper", n_pipe=n - 3)`` under the paper's observer-based tracking
controller, designed for that n: LQR gains (:func:`stickslip.control.design_lqr`, diagonal Q =
1 on every state, 10 on the bit speed, 1000 on the internal model, R = 1e-3) and a Kalman
observer (:func:`stickslip.control.kalman_observer`, torque noise 1e6, measurement noise
1e-4) — pole placement is ill-conditioned at high order.  When the library's
stabilisability/detectability check breaks down numerically (its Krylov test overflows for
large n) the same gains are computed directly with python-control and the run records it.
The §4.3 test: reference 12 rad/s, WOB 97 347 → 110 000 N at 50 s, from rest.

Design: ``design_s`` = LQR + Kalman (``lqr_s``, ``kalman_s``), including the plant's modal
decomposition (cache cleared).  From 128 states on both Riccati equations are solved by Kleinman's
iteration in the plant's modal coordinates (:mod:`stickslip.control.modal_riccati`; each row
records its steps and residual); up to --dense-upto the dense route (:func:`control.lqr` /
:func:`control.lqe`, scipy's generalised Schur method) and up to --sign-upto the previous
long-string route (matrix sign function, :mod:`stickslip.control.riccati`) are timed in the same
process for the ratios and the agreement of the gains.

Big strings (``big``): every --big-sizes n is designed (LQR + Kalman) and prepared (modal
preparation, model cache cleared) once per BLAS thread count in --threads (``threadpoolctl``
limits and ``STICKSLIP_BLAS_THREADS``; above --threads-max-n only the first count), to choose the
threads deliberately.  Each row records the
Riccati route taken (sign function, Newton refinement steps, dense fallback).  Up to
--previous-prepare-upto the previous preparation (eigenvector matrix inverted in complex
arithmetic) is timed in the same process for the ratio.  The previous Kalman route at n = 1 024
(the sign solution refused on its residual, then the dense generalised-Schur method: 893 s) is
not rerun.  The machine's load average is recorded before and after.

Timings: ``prepare`` (diagonalisation + step tables, model cache cleared), ``simulate`` (model
cached, best of --reps), ``total`` = prepare + one simulate: what a first run of a new model
costs.  The growth exponent is the least-squares slope of log(time per simulated second) vs
log(n).  Sizes up to --check-upto are also run on the reference engine (rtol = atol = 1e-10)
for the bit-speed error.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings

import numpy as np
from threadpoolctl import threadpool_limits

import stickslip.sim.fast as fast_engine
from common import host, write_result
import stickslip.control.modal_riccati as modal_riccati
import stickslip.control.riccati as riccati
import stickslip.sim.modal.prepare as modal_prepare
from stickslip.bitrock import Karnopp
from stickslip.control import (
    InternalModel,
    Observer,
    ObserverTrackingController,
    TrackingGains,
    augmented_plant,
    design_lqr,
    kalman_observer,
)
from stickslip.model import plant, preset
from stickslip.schedule import Schedule
from stickslip.sim.fast import prepare_fast, simulate_fast
from stickslip.sim.hybrid import simulate_hybrid

DURATION = 100.0
TARGET_N, TARGET_S = 256, 2.0
PROCESS_NOISE, MEASUREMENT_NOISE, R_LQR = (1e6, 1e6), 1e-4, 1e-3


def _gains(p, im, Q, notes):
    try:
        gains = design_lqr(p, im, Q, R_LQR)
        notes["gains"] = "design_lqr"
    except Exception as exc:  # numerical failure of the library's stabilisability test
        import control

        A_bar, B_bar, _ = augmented_plant(p, im)
        K, _, _ = control.lqr(A_bar, B_bar[:, None], np.diag(Q), np.array([[R_LQR]]))
        K = np.asarray(K).ravel()
        gains = TrackingGains.explicit(K[:p.m], -K[p.m:], plant=p, internal_model=im)
        notes["gains"] = f"control.lqr directly (design_lqr raised {type(exc).__name__})"
    return gains


def _observer(p, notes):
    try:
        obs = kalman_observer(p, list(PROCESS_NOISE), MEASUREMENT_NOISE)
        notes["observer"] = "kalman_observer"
    except Exception as exc:
        import control

        G = np.column_stack([p.B, p.B1])
        L, _, _ = control.lqe(p.A, G, p.C[None, :], np.diag(PROCESS_NOISE), np.array([[MEASUREMENT_NOISE]]))
        row = np.zeros(p.m)
        row[p.bit] = 1.0
        obs = Observer(kind="kalman", A_o=p.A.copy(), B_o=p.B.copy(), C_o=p.C.copy(),
                       L=np.asarray(L, dtype=float).ravel(), n_states=p.m, bit_speed_row=row)
        notes["observer"] = f"control.lqe directly (kalman_observer raised {type(exc).__name__})"
    return obs


def weights(p) -> np.ndarray:
    """Diagonal Q: 1 on every state, 10 on the bit speed, 1000 on the internal model."""
    Q = np.ones(p.m + 1)
    Q[p.bit] = 10.0
    Q[-1] = 1000.0
    return Q


def design(n: int):
    """Plant and controller for n degrees of freedom; notes on how (and how fast) the design was obtained."""
    p = plant(preset("paper", n_pipe=n - 3))
    im = InternalModel.step()
    notes = {}
    modal_riccati._CACHE.clear()  # the plant's decomposition is part of the design's cost
    with warnings.catch_warnings(), _ModalCount() as modal:
        warnings.simplefilter("ignore", RuntimeWarning)
        t0, c0 = time.perf_counter(), time.process_time()
        gains = _gains(p, im, weights(p), notes)
        t1, c1 = time.perf_counter(), time.process_time()
        obs = _observer(p, notes)
        t2, c2 = time.perf_counter(), time.process_time()
    notes.update(lqr_s=t1 - t0, kalman_s=t2 - t1, lqr_cpu_s=c1 - c0, kalman_cpu_s=c2 - c1,
                 modal_route=modal.routes)
    top = ObserverTrackingController(p, gains, obs, im, Schedule.constant(12.0))
    return p, top, notes


def dense_design(n: int) -> dict:
    """The previous route (python-control's dense CARE) for the same design: times and the gains' agreement."""
    import control

    p = plant(preset("paper", n_pipe=n - 3))
    A_bar, B_bar, _ = augmented_plant(p, InternalModel.step())
    t0 = time.perf_counter()
    K, _, _ = control.lqr(A_bar, B_bar[:, None], np.diag(weights(p)), np.array([[R_LQR]]))
    t1 = time.perf_counter()
    G = np.column_stack([p.B, p.B1])
    L, _, _ = control.lqe(p.A, G, p.C[None, :], np.diag(PROCESS_NOISE), np.array([[MEASUREMENT_NOISE]]))
    t2 = time.perf_counter()
    _, top, notes = design(n)
    K_new, L_new = top.gains.K_bar, top.observer.L
    K, L = np.ravel(K), np.ravel(L)
    return {"n": n, "dense_lqr_s": t1 - t0, "dense_kalman_s": t2 - t1, "dense_design_s": t2 - t0,
            "design_s": notes["lqr_s"] + notes["kalman_s"],
            "speed_up": (t2 - t0) / (notes["lqr_s"] + notes["kalman_s"]),
            "K_max_rel_diff": float(np.max(np.abs(K_new - K)) / np.max(np.abs(K))),
            "L_max_rel_diff": float(np.max(np.abs(L_new - L)) / np.max(np.abs(L)))}


def _previous_modal(M: np.ndarray, what: str, observed: int = 0):
    """The previous diagonalisation (commit 1ac7b9f): one ``eig`` of each whole loop (``observed`` unused)
    and ``V⁻¹`` by a complex inverse — what small loops still use."""
    return modal_prepare._modal_complex(M, what)


def _timed_prepare(p, top, previous: bool = False) -> tuple[float, float, object]:
    """Wall and CPU time [s] of one modal preparation (caches cleared); ``previous``: with the previous
    diagonalisation (one ``eig`` of each whole loop, complex inverse)."""
    fast_engine.clear_caches()
    own = modal_prepare._modal
    if previous:
        modal_prepare._modal = _previous_modal
    try:
        t0, c0 = time.perf_counter(), time.process_time()
        model = prepare_fast(p, top, 0.01)
        return time.perf_counter() - t0, time.process_time() - c0, model
    finally:
        modal_prepare._modal = own
        fast_engine.clear_caches()


class _ModalCount:
    """Records each modal Kleinman solution (:func:`modal_riccati.care_gain`): states, steps, residual."""

    def __init__(self):
        self.routes, self.own = [], modal_riccati.care_gain

    def __enter__(self):
        def counted(A, *args, **kwargs):
            sol = self.own(A, *args, **kwargs)
            self.routes.append({"states": int(A.shape[0]), "kleinman_steps": sol.steps, "residual": sol.residual})
            return sol
        modal_riccati.care_gain = counted
        return self

    def __exit__(self, *exc):
        modal_riccati.care_gain = self.own


def sign_route(n: int, p, top) -> dict:
    """The previous long-string route (matrix sign function, :func:`riccati.solve_care`) on the same two
    Riccati equations, in the same process: times and the agreement of the gains with the modal route."""
    A_bar, B_bar, _ = augmented_plant(p, InternalModel.step())
    t0, c0 = time.perf_counter(), time.process_time()
    X = riccati.solve_care_threads(A_bar, B_bar[:, None], np.diag(weights(p)), np.array([[R_LQR]]))
    t1, c1 = time.perf_counter(), time.process_time()
    G = np.column_stack([p.B, p.B1])
    P = riccati.solve_care_threads(p.A.T, p.C[:, None], G @ np.diag(PROCESS_NOISE) @ G.T,
                                   np.array([[MEASUREMENT_NOISE]]))
    t2, c2 = time.perf_counter(), time.process_time()
    K, L = (B_bar @ X) / R_LQR, (P @ p.C) / MEASUREMENT_NOISE
    K_new, L_new = top.gains.K_bar, top.observer.L
    return {"sign_lqr_s": t1 - t0, "sign_kalman_s": t2 - t1, "sign_design_s": t2 - t0,
            "sign_design_cpu_s": (c1 - c0) + (c2 - c1),
            "K_max_rel_diff_vs_sign": float(np.max(np.abs(K_new - K)) / np.max(np.abs(K))),
            "L_max_rel_diff_vs_sign": float(np.max(np.abs(L_new - L)) / np.max(np.abs(L)))}


class _NewtonCount:
    """Counts the Newton refinements of the sign-function CARE solutions (the route taken)."""

    def __init__(self):
        self.calls, self.own = 0, riccati.newton_refine

    def __enter__(self):
        def counted(*args, **kwargs):
            self.calls += 1
            return self.own(*args, **kwargs)
        riccati.newton_refine = counted
        return self

    def __exit__(self, *exc):
        riccati.newton_refine = self.own


def big_string(n: int, threads: list[int], previous_upto: int, sign_upto: int = 0) -> dict:
    """Design (LQR + Kalman) and modal preparation of n elements once per BLAS thread count."""
    out = {"n": n, "plant_states": 2 * n - 1, "by_threads": {}}
    for t in threads:
        os.environ[riccati.THREADS_ENV] = str(t)
        with threadpool_limits(limits=t, user_api="blas"), _NewtonCount() as newton:
            p, top, notes = design(n)
            row = {"design_s": notes["lqr_s"] + notes["kalman_s"],
                   "design_cpu_s": notes["lqr_cpu_s"] + notes["kalman_cpu_s"], **notes,
                   "newton_refinements": newton.calls}
            if n <= sign_upto:
                row.update(sign_route(n, p, top))
                row["speed_up_vs_sign"] = row["sign_design_s"] / row["design_s"]
            t_prep, c_prep, model = _timed_prepare(p, top)
            row.update(prepare_s=t_prep, prepare_cpu_s=c_prep, closed_loop_states=model.N,
                       eigvec_cond=model.modal_info["eigvec_cond"], modal_residual=model.modal_info["modal_residual"])
            del model
            if n <= previous_upto:
                t_prev, c_prev, _ = _timed_prepare(p, top, previous=True)
                row.update(previous_prepare_s=t_prev, previous_prepare_cpu_s=c_prev, prepare_speed_up=t_prev / t_prep,
                           prepare_cpu_speed_up=c_prev / c_prep)
        out["by_threads"][str(t)] = row
        print(f"n = {n}, {t} thread(s): design {row['design_s']:.1f} s, prepare {row['prepare_s']:.1f} s",
              flush=True, file=sys.stderr)
    os.environ.pop(riccati.THREADS_ENV, None)
    return out


def measure(n: int, reps: int, check: bool) -> dict:
    t0 = time.perf_counter()
    p, top, notes = design(n)
    t_design = time.perf_counter() - t0
    law = Karnopp()
    wob = Schedule.steps([0.0, 50.0], [97347.0, 110000.0])
    args = (p, law, wob, top, DURATION)

    fast_engine.clear_caches()
    t0 = time.perf_counter()
    model = prepare_fast(p, top, 0.01)
    t_prepare = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = simulate_fast(*args)
    t_first = time.perf_counter() - t0
    t_sim = t_first
    for _ in range(reps):
        t0 = time.perf_counter()
        res = simulate_fast(*args)
        t_sim = min(t_sim, time.perf_counter() - t0)
    out = {
        "n": n,
        "closed_loop_states": model.N,
        "design_s": t_design,
        "lqr_kalman_s": notes["lqr_s"] + notes["kalman_s"],
        "design": notes,
        "prepare_s": t_prepare,
        "first_simulate_s": t_first,
        "simulate_s": t_sim,
        "total_s": t_prepare + t_first,
        "total_per_simulated_s": (t_prepare + t_first) / DURATION,
        "simulate_per_simulated_s": t_sim / DURATION,
        "steps": res.meta["n_steps"],
        "events": [e.kind for e in res.events],
        "peak_bit_rad_s": float(max(res.omega_bit.max(), *(w for _, w in res.peaks))) if res.peaks else float(res.omega_bit.max()),
        "max_abs_eigenvalue_1_s": res.meta["max_abs_eigenvalue_1_s"],
        "eigvec_cond": res.meta["eigvec_cond"],
        "error_bound_rad_s": res.meta["error_bound_rad_s"],
    }
    if check:
        t0 = time.perf_counter()
        ref = simulate_hybrid(*args, rtol=1e-10, atol=1e-10)
        out["reference_s"] = time.perf_counter() - t0
        out["max_bit_speed_error_rad_s"] = float(np.max(np.abs(ref.omega_bit - res.omega_bit)))
        out["same_events"] = [e.kind for e in ref.events] == [e.kind for e in res.events]
    return out


def _big_targets(bigs: list[dict]) -> dict:
    """Best times over the thread counts at n = 1 024 against the targets (design ≤ 60 s, preparation ≤ 10 s)."""
    rows = [r for b in bigs if b["n"] == 1024 for r in b["by_threads"].values()]
    design_s = min((r["design_s"] for r in rows), default=None)
    prepare_s = min((r["prepare_s"] for r in rows), default=None)
    return {"n": 1024, "design_max_s": 60.0, "design_best_s": design_s,
            "design_met": design_s is not None and design_s <= 60.0,
            "prepare_max_s": 10.0, "prepare_best_s": prepare_s,
            "prepare_met": prepare_s is not None and prepare_s <= 10.0}


def slope(ns, ts) -> float:
    x, y = np.log(np.asarray(ns, float)), np.log(np.asarray(ts, float))
    return float(np.polyfit(x, y, 1)[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[4, 16, 64, 256])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--check-upto", type=int, default=64, help="compare with the reference engine up to this n")
    ap.add_argument("--big-sizes", type=int, nargs="*", default=[128, 256, 512, 1024],
                    help="design (LQR + Kalman) and modal preparation only, once per --threads")
    ap.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="BLAS thread counts for --big-sizes")
    ap.add_argument("--threads-max-n", type=int, default=512,
                    help="thread counts after the first only up to this n (2 threads on a loaded machine: n = 512 "
                         "design 119 s and preparation 231 s vs 19.5 s and 25.3 s with 1)")
    ap.add_argument("--dense-upto", type=int, default=256, help="time the previous dense design up to this n")
    ap.add_argument("--previous-prepare-upto", type=int, default=512,
                    help="time the previous modal preparation up to this n")
    ap.add_argument("--only-big", action="store_true", help="only the big-string rows (no simulations)")
    ap.add_argument("--sign-upto", type=int, default=1024,
                    help="time the previous long-string design (matrix sign function) up to this n")
    args = ap.parse_args()
    if args.only_big:
        args.sizes = []
    load_before = os.getloadavg()
    # warm-up: JIT (from the disk cache) of both output paths: channel tables (small models) and
    # modal rows converted by BLAS (large models)
    for n in (4, 16):
        p_w, top_w, _ = design(n)
        simulate_fast(p_w, Karnopp(), Schedule.constant(97347.0), top_w, 1.0).states
    rows = [measure(n, args.reps, n <= args.check_upto) for n in args.sizes]
    dense = [dense_design(n) for n in sorted(set(args.sizes) | set(args.big_sizes)) if 64 <= n <= args.dense_upto]
    bigs = []
    for n in args.big_sizes:
        bigs.append(big_string(n, args.threads if n <= args.threads_max_n else args.threads[:1],
                               args.previous_prepare_upto, args.sign_upto))
        print(json.dumps(bigs[-1]), flush=True, file=sys.stderr)  # partial results survive an interrupted run
    ns = [r["n"] for r in rows]
    big = next((r for r in rows if r["n"] == TARGET_N), None)
    out = {
        "benchmark": "size",
        "host": host(),
        "scenario": "paper closed loop (tracking + Kalman observer, LQR gains), 100 s, dt_out 0.01 s",
        "growth_exponent": {
            "total_per_simulated_s": slope(ns, [r["total_per_simulated_s"] for r in rows]) if len(rows) > 1 else None,
            "simulate_per_simulated_s": slope(ns, [r["simulate_per_simulated_s"] for r in rows]) if len(rows) > 1 else None,
            "prepare": slope(ns, [r["prepare_s"] for r in rows]) if len(rows) > 1 else None,
        },
        "target": {"n": TARGET_N, "max_total_s": TARGET_S,
                   "total_s": big["total_s"] if big else None,
                   "met": (big["total_s"] <= TARGET_S) if big else None},
        "sizes": rows,
        "design_vs_dense_route": dense,
        "big_strings": bigs,
        "big_string_targets": _big_targets(bigs),
        "previous_kalman_route_n1024": "not rerun: sign solution refused on its residual (2e-6), then the dense "
                                       "generalised-Schur method, 893 s (benchmarks/results/size.json of commit 1ac7b9f)",
        "load_average_before": list(load_before),
        "load_average_after": list(os.getloadavg()),
    }
    if args.only_big:
        out = _merged_with_previous(out)
    write_result("size", out)


def _merged_with_previous(big_run: dict) -> dict:
    """The previous ``size.json`` with this run's big-string rows (``--only-big``: simulations not rerun)."""
    from common import RESULTS

    path = RESULTS / "size.json"
    old = json.loads(path.read_text()) if path.exists() else {}
    for stale in ("design_only", "design_target"):
        old.pop(stale, None)
    keys = ("design_vs_dense_route", "big_strings", "big_string_targets", "previous_kalman_route_n1024")
    old.update({k: big_run[k] for k in keys})
    old["big_run_load_average"] = {"before": big_run["load_average_before"], "after": big_run["load_average_after"]}
    return old


if __name__ == "__main__":
    main()
