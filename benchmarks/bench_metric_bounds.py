"""Batch kernel with and without the metric bounds (``sim/modal/metric_bounds.py``), in one process.

Usage: python benchmarks/bench_metric_bounds.py [--n 2000] [--reps 5]

For each string, the modal batch kernel (:func:`stickslip.sim.modal.run.batch_metrics`, one thread,
WOB and reference speed varied as in ``bench_batch.py``) runs on the prepared model and on the same
model with every interior metric point computed (:func:`~stickslip.sim.modal.metric_bounds.without_bounds`),
the two alternating, best of ``--reps`` CPU times each.  Reported per string: CPU time per run of both,
their ratio, the share of interior points computed (batch info ``n_points_computed``) and the largest
difference of the metrics (maxima, minima, counts and settling time: expected 0; SSI: rounding).

Strings: the paper's closed loop (100 s), its open loop with stick-slip (100 s, torque as in its
scenario), and the 35-element field string of ``scenarios/field-3200m.toml`` under the library's
observer-tracking controller (LQR + Kalman, 110 rpm, 120 s).  Writes JSON to stdout and
``benchmarks/results/metric_bounds.json``.
"""

from __future__ import annotations

import argparse
import math
import os
import time
import tomllib
import warnings

import numpy as np

import stickslip
from stickslip.scenario import scenario_from_dict
from stickslip.sim.common import METRIC_NAMES
from stickslip.sim.modal.constants import BATCH_INFO
from stickslip.sim.modal.metric_bounds import without_bounds
from stickslip.sim.modal.prepare import prepare_fast
from stickslip.sim.modal.run import batch_metrics, law_parameters
from common import ROOT, host, write_result


def _field_tracking():
    """``field-3200m.toml`` (30 + 5 elements) with the observer-tracking controller instead of its torque."""
    data = tomllib.loads((ROOT / "scenarios" / "field-3200m.toml").read_text())
    data.pop("top_drive", None)
    data["controller"] = {"type": "observer-tracking", "reference": "110 rpm"}
    return scenario_from_dict(data)


def strings() -> dict:
    load = stickslip.load_scenario
    return {"paper closed loop": load(ROOT / "scenarios" / "paper-closed-loop.toml"),
            "paper open loop": load(ROOT / "scenarios" / "paper-open-loop.toml"),
            "field 35 elements, closed loop": _field_tracking()}


def _args(model, sc, n: int):
    """``batch_metrics`` arguments of ``n`` runs: WOB 60–160 kN, reference 4–14 rad/s (closed loops)."""
    rng = np.random.default_rng(0)
    lid, par = law_parameters(sc.law)
    wob = rng.uniform(60e3, 160e3, n).reshape(n, 1)
    if model.kind == "linear":
        ref = rng.uniform(4.0, 14.0, n).reshape(n, 1)
    else:
        ref = np.full((n, 1), model.schedule(0.0))
    return (model, np.full(n, lid), np.tile(par, (n, 1)), np.full((n, 0), np.inf), ref, wob, sc.duration)


def measure(sc, n: int, reps: int) -> dict:
    """CPU time per run with and without the bounds (alternating), points computed, metric differences."""
    model = prepare_fast(sc.plant(), sc.top_drive(), dt_out=sc.dt_out)
    sides = {"bounded": model, "every_point": without_bounds(model)}
    best = {k: math.inf for k in sides}
    out = {}
    for k, md in sides.items():  # compiled / loaded
        batch_metrics(*_args(md, sc, 8), parallel=False)
    for _ in range(reps):
        for k, md in sides.items():
            args = _args(md, sc, n)
            c0 = time.process_time()
            out[k] = batch_metrics(*args, return_info=True, parallel=False)
            best[k] = min(best[k], time.process_time() - c0)
    (got, info), (want, info_all) = out["bounded"], out["every_point"]
    ssi = METRIC_NAMES.index("ssi")
    exact = [c for c in range(len(METRIC_NAMES)) if c != ssi]
    diff = np.abs(got - want)
    col = BATCH_INFO.index("n_points_computed")
    return {"closed_loop_states": model.N, "duration_s": sc.duration, "output_points": int(round(sc.duration / sc.dt_out)) + 1,
            "bounded_us": 1e6 * best["bounded"] / n, "every_point_us": 1e6 * best["every_point"] / n,
            "speed_up": best["every_point"] / best["bounded"],
            "share_of_points_computed": float(info[:, col].sum() / max(info_all[:, col].sum(), 1.0)),
            "max_difference_exact_metrics": float(np.nanmax(diff[:, exact])),
            "max_difference_ssi": float(np.nanmax(diff[:, ssi])),
            "failed": int((want[:, -1] != 0).sum())}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--reps", type=int, default=5)
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    load0 = os.getloadavg()
    res = {name: measure(sc, args.n if "paper" in name else max(args.n // 10, 20), args.reps)
           for name, sc in strings().items()}
    write_result("metric_bounds", {"benchmark": "metric_bounds", "host": host(), "threads": 1, "n": args.n,
                                   "reps": args.reps, "load_average_start": load0,
                                   "load_average_end": os.getloadavg(), "strings": res})


if __name__ == "__main__":
    main()
