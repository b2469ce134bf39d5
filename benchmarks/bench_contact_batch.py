"""A batch on the contact engine: the 3 000 m deviated string (301 nodes), one run per WOB, friction at every node.

Usage: python benchmarks/bench_contact_batch.py [--runs 8] [--duration 60] [--workers 2] [--reps 3]
Writes JSON to stdout and benchmarks/results/contact_batch.json.

``stickslip.simulate_batch`` on ``scenarios/deviated-s-well.toml`` (stiff PI at 120 rpm, on bottom) with
``wob_N`` from 80 to 120 kN: every run builds its wellbore (the node friction of its WOB) and runs on the
contact engine, chunk by chunk on the batch machinery (a local process pool).  Reported: the wall time with
one process and with ``--workers`` processes, runs per second, simulated seconds per wall second, and the
host's load average (the machine may be shared).

Per-run cost of a batch row, in this one process: the same cases as a row computes them today
(``runs.engines.run_metrics``: the kernel records the top and bit speeds only) against the full recording a
single ``simulate`` does (``runs.engines.run``: the speed and angle of all 301 nodes on the grid, the plant
state, the bit torque), both followed by ``result_metrics``; the two sides alternate round by round, each the
best of ``--reps`` rounds (the same count on both sides) of the mean over the cases, CPU and wall time; the
rows of both sides are checked equal.  BLAS threads (``threadpoolctl``) are recorded: the contact kernel makes
no BLAS call inside its steps.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import ROOT, blas_threads, host, write_result  # noqa: E402

import stickslip  # noqa: E402


def per_run_cost(sc, wobs, reps: int) -> dict:
    """Best-of-``reps`` mean CPU and wall time [s] of one batch row with full recording and metrics only."""
    from stickslip.runs import engines
    from stickslip.runs.chunks import result_metrics

    setups = [engines.setup_for(sc, {"wob_N": float(w)}, i, "contact") for i, w in enumerate(wobs)]
    sides = {"full": engines.run, "metrics_only": engines.run_metrics}
    best = {name: {"cpu": float("inf"), "wall": float("inf")} for name in sides}
    rows = {}
    for _ in range(reps):
        for name, run in sides.items():  # alternating: both sides see the same load
            c0, w0 = time.process_time(), time.perf_counter()
            rows[name] = [result_metrics(run(setup, "contact"), "contact") for setup in setups]
            cpu, wall = time.process_time() - c0, time.perf_counter() - w0
            best[name]["cpu"] = min(best[name]["cpu"], cpu / len(setups))
            best[name]["wall"] = min(best[name]["wall"], wall / len(setups))
    same = all(a[k] == b[k] or (a[k] != a[k] and b[k] != b[k]) for a, b in zip(rows["full"], rows["metrics_only"])
               for k in a)
    return {"reps": reps, "cases": len(setups), "rows_identical": bool(same),
            "full_recording_s": best["full"], "metrics_only_s": best["metrics_only"],
            "saving_cpu_s": best["full"]["cpu"] - best["metrics_only"]["cpu"],
            "ratio_cpu": best["full"]["cpu"] / best["metrics_only"]["cpu"],
            "ratio_wall": best["full"]["wall"] / best["metrics_only"]["wall"]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args()
    sc = stickslip.load_scenario(ROOT / "scenarios" / "deviated-s-well.toml").with_overrides(duration=args.duration)
    cases = {"wob_N": np.linspace(80e3, 120e3, args.runs)}
    stickslip.simulate_batch(sc.with_overrides(duration=1.0), {"wob_N": [1e5]}, workers=1)  # load the kernel
    load_before = os.getloadavg()[0]
    timings = {}
    for workers in (1, args.workers):
        tic = time.perf_counter()
        df = stickslip.simulate_batch(sc, cases, workers=workers, chunk_size=1)
        timings[workers] = time.perf_counter() - tic
        assert (df["status"] == "ok").all()
    wall = timings[args.workers]
    load_mid = os.getloadavg()[0]
    cost = per_run_cost(sc, cases["wob_N"], args.reps)
    assert cost["rows_identical"]
    write_result("contact_batch", {
        "benchmark": "contact-engine batch, deviated-s-well (301 nodes), one run per WOB, stiff PI in the loop",
        "runs": args.runs, "duration_s": args.duration, "nodes": 301, "workers": args.workers,
        "wall_s_one_process": timings[1], "wall_s": wall, "parallel_speedup": timings[1] / wall,
        "runs_per_s": args.runs / wall, "simulated_s_per_wall_s": args.runs * args.duration / wall,
        "per_run_cost": cost,
        "load_average_1min": [load_before, load_mid, os.getloadavg()[0]], "blas_threads": blas_threads(),
        "host": host(),
    })


if __name__ == "__main__":
    main()
