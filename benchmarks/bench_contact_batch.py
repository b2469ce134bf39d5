"""A batch on the contact engine: the 3 000 m deviated string (301 nodes), one run per WOB, friction at every node.

Usage: python benchmarks/bench_contact_batch.py [--runs 8] [--duration 60] [--workers 2]
Writes JSON to stdout and benchmarks/results/contact_batch.json.

``stickslip.simulate_batch`` on ``scenarios/deviated-s-well.toml`` (stiff PI at 120 rpm, on bottom) with
``wob_N`` from 80 to 120 kN: every run builds its wellbore (the node friction of its WOB) and runs on the
contact engine, chunk by chunk on the batch machinery (a local process pool).  Reported: the wall time with
one process and with ``--workers`` processes, runs per second, simulated seconds per wall second, and the
host's load average (the machine may be shared).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import ROOT, host, write_result  # noqa: E402

import stickslip  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=8)
    ap.add_argument("--duration", type=float, default=60.0)
    ap.add_argument("--workers", type=int, default=2)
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
    write_result("contact_batch", {
        "benchmark": "contact-engine batch, deviated-s-well (301 nodes), one run per WOB, stiff PI in the loop",
        "runs": args.runs, "duration_s": args.duration, "nodes": 301, "workers": args.workers,
        "wall_s_one_process": timings[1], "wall_s": wall, "parallel_speedup": timings[1] / wall,
        "runs_per_s": args.runs / wall, "simulated_s_per_wall_s": args.runs * args.duration / wall,
        "load_average_1min": [load_before, os.getloadavg()[0]], "host": host(),
    })


if __name__ == "__main__":
    main()
