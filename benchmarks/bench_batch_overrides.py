"""Per-run cost of a compiled batch that overrides only WOB, or WOB and reference speed (Python side).

Three ways to run the same chunk of the §4.3 closed loop (``scenarios/paper-closed-loop.toml``), timed
interleaved in one process, best of ``--reps`` for each with the same number of repetitions:

``per-run objects``
    The orchestration before the schedules were parsed once per chunk: per run a parameter dict, a
    law, a WOB :class:`~stickslip.schedule.Schedule` and a drive schedule (the reference ``"12 rad/s"``
    parsed with pint on every run) handed to :func:`stickslip.sim.fast.batch_runs`, and each row's
    status looked up over every :class:`~stickslip.sim.status.Status` member (as commit a848fd3 did).
``run_chunk``
    :func:`stickslip.runs.chunks.run_chunk` as batches run it now (schedules parsed once, kernel inputs
    filled column-wise by :func:`stickslip.runs.inputs.chunk_inputs`).
``kernel only``
    :func:`stickslip.sim.fast.batch_metrics` on inputs built beforehand: the floor of the Python side.

Wall and CPU time (``time.process_time``, all threads) are both reported, best of the same ``--reps``;
the rows of the first two are compared (largest difference of any metric).

Usage::

    .venv/bin/python benchmarks/bench_batch_overrides.py [--n 10000] [--reps 3] [--threads 2]

Writes JSON to stdout and ``benchmarks/results/batch_overrides.json``.
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

import stickslip
from common import ROOT, blas_threads, host, write_result
from stickslip.runs.chunks import DIVERGED, METRICS, run_chunk
from stickslip.runs.inputs import chunk_inputs
from stickslip.runs.outcomes import status_text
from stickslip.runs.overrides import run_drive, run_law, run_wob, setup_run
from stickslip.sim import fast
from stickslip.sim.common import threads
from stickslip.sim.status import Status


def per_run_objects(scenario, names, values) -> list[dict]:
    """The chunk with one parameter dict, law and pair of schedules per run (the previous orchestration)."""
    params_list = [dict(zip(names, (float(v) for v in vals))) for vals in values]
    setup = setup_run(scenario, params_list[0], 0)
    model = fast.prepare_fast(setup.plant, setup.top, dt_out=setup.dt_out)
    laws = [run_law(scenario, p) for p in params_list]
    wobs = [run_wob(scenario, p) for p in params_list]
    drives = [run_drive(scenario, p) for p in params_list]
    out = fast.batch_runs(model, laws, wobs, drives, duration=setup.duration,
                          z0=np.tile(setup.x0, (len(params_list), 1)), parallel=True)
    return previous_metric_rows(out, params_list, fast)


def previous_metric_rows(out: np.ndarray, params_list: list[dict], module) -> list[dict]:
    """Rows as the previous orchestration built them: per row a status look-up over every Status member."""
    from stickslip.sim.common import METRIC_NAMES

    col = {name: j for j, name in enumerate(METRIC_NAMES)}
    col["settling_time_s"] = col["settling_time_2pct_s"]
    rows = []
    for k, params in enumerate(params_list):
        code = int(out[k, col["status"]])
        code = next((int(m) for m in Status if getattr(module, f"ST_{m.name}", None) == code), code)
        vals = {key: float(out[k, col[key]]) for key in METRICS}
        finite = all(math.isfinite(vals[key]) for key in ("peak_bit_rad_s", "peak_torque_top_Nm"))
        if code == Status.OK and (not finite or abs(vals["peak_bit_rad_s"]) > DIVERGED):
            code = int(Status.DIVERGED)
        if code != Status.OK:
            rows.append({**params, **{key: math.nan for key in METRICS}, "status": status_text(code),
                         "status_code": code})
            continue
        rows.append({**params, **vals, "n_stick_events": int(vals["n_stick_events"]), "status": "ok",
                     "status_code": 0})
    return rows


def kernel_only(scenario, names, values):
    """The kernel call alone, on inputs built before the clock starts."""
    setup = setup_run(scenario, dict(zip(names, values[0])), 0)
    model = fast.prepare_fast(setup.plant, setup.top, dt_out=setup.dt_out)
    inp = chunk_inputs(scenario, names, values, scenario.duration)
    z0 = np.tile(setup.x0, (values.shape[0], 1))
    return lambda: fast.batch_metrics(model, inp.law_ids, inp.law_params, inp.bp_times, inp.r_values,
                                      inp.w_values, inp.durations, z0=z0, parallel=True)


def compare(n: int, reps: int, case: dict[str, np.ndarray], scenario) -> dict:
    names = list(case)
    values = np.column_stack([case[k][:n] for k in names])
    warm = values[:64]
    per_run_objects(scenario, names, warm)
    run_chunk(scenario, names, warm, "fast", threads=True)
    kern = kernel_only(scenario, names, values)
    kern()
    best = {"per-run objects": np.inf, "run_chunk": np.inf, "kernel only": np.inf}
    cpu = dict(best)
    rows = {}
    for _ in range(reps):  # interleaved, so that a change of machine load hits every variant alike
        for name, fn in (("per-run objects", lambda: per_run_objects(scenario, names, values)),
                         ("run_chunk", lambda: run_chunk(scenario, names, values, "fast", threads=True)),
                         ("kernel only", kern)):
            tic, cpu0 = time.perf_counter(), time.process_time()
            res = fn()
            best[name] = min(best[name], time.perf_counter() - tic)
            cpu[name] = min(cpu[name], time.process_time() - cpu0)
            if name != "kernel only":
                rows[name] = res
    diff = max(abs(a[k] - b[k]) for a, b in zip(rows["per-run objects"], rows["run_chunk"]) for k in METRICS
               if a["status"] == "ok")
    per_run_us = {k: 1e6 * v / n for k, v in best.items()}
    return {
        "overrides": names, "n": n, "reps": reps, "best_s": best, "per_run_us": per_run_us,
        "cpu_per_run_us": {k: 1e6 * v / n for k, v in cpu.items()},
        "speed-up": best["per-run objects"] / best["run_chunk"],
        "cpu_speed-up": cpu["per-run objects"] / cpu["run_chunk"],
        "python_us_per_run_before": per_run_us["per-run objects"] - per_run_us["kernel only"],
        "python_us_per_run_after": per_run_us["run_chunk"] - per_run_us["kernel only"],
        "max_row_difference": float(diff),
        "failed": int(sum(r["status"] != "ok" for r in rows["run_chunk"])),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=10_000)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--threads", type=int, default=None, help="numba threads (default: all)")
    args = ap.parse_args()
    sc = stickslip.load_scenario(ROOT / "scenarios" / "paper-closed-loop.toml")
    rng = np.random.default_rng(0)
    wob = rng.uniform(60e3, 160e3, args.n)
    speed = rng.uniform(4.0, 14.0, args.n)
    with threads(args.threads):
        from numba import get_num_threads

        out = {"benchmark": "batch_overrides", "host": host(), "load_avg": os.getloadavg(),
               "numba_threads": get_num_threads(), "blas": blas_threads(),
               "wob_only": compare(args.n, args.reps, {"wob_N": wob}, sc),
               "wob_and_speed": compare(args.n, args.reps, {"wob_N": wob, "omega_ref_rad_s": speed}, sc)}
    write_result("batch_overrides", out)


if __name__ == "__main__":
    main()
