"""Old kernel vs new kernel, interleaved on the same machine: single paper closed-loop run and batch
throughput.

Usage::

    python benchmarks/compare_kernels.py [--old 8b29831] [--rounds 4] [--reps 200] [--n 4000]

``--old`` is a commit (its ``src/`` exported once with ``git archive`` into ``$TMPDIR``; default
8b29831, the kernel before the engine contract) or a ``src/`` directory.

Each round runs one fresh process per kernel, old then new (so that a loaded, shared machine
affects both alike), with the same interpreter and packages; each process measures

* ``single_s``: ``simulate_fast`` on ``scenarios/paper-closed-loop.toml`` (100 s, 0.01 s grid), best
  of ``--reps`` after a warm-up call (kernels loaded from numba's disk cache, model cached);
* ``batch_runs_per_s``: ``simulate_batch(engine="fast")`` of the Monte-Carlo of
  ``bench_batch.py`` (``--n`` runs on all cores), after a warm-up batch.

The best of all rounds per kernel is compared (ratios new / old, < 1 is faster).  Writes JSON to
stdout and ``benchmarks/results/compare_kernels.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from common import ROOT, export, host, write_result

CHILD = r"""
import json, sys, time
sys.path.insert(0, {bench!r})
import numpy as np
import stickslip
from stickslip.sim.fast import simulate_fast
from stickslip.sim.batch import simulate_batch
from bench_batch import overrides

sc = stickslip.load_scenario({scenario!r})
p, law, wob, top, x0 = sc.plant(), sc.law, sc.wob, sc.top_drive(), sc.initial_state()
t0 = time.perf_counter()
simulate_fast(p, law, wob, top, 100.0, x0=x0)
first = time.perf_counter() - t0
best = float("inf")
for _ in range({reps}):
    t0 = time.perf_counter()
    res = simulate_fast(p, law, wob, top, 100.0, x0=x0)
    best = min(best, time.perf_counter() - t0)
ov = overrides({n})
simulate_batch(sc, {{k: v[:16] for k, v in ov.items()}}, engine="fast", chunk_size=1)
t0 = time.perf_counter()
df = simulate_batch(sc, ov, engine="fast")
elapsed = time.perf_counter() - t0
print(json.dumps({{"module": stickslip.__file__, "first_call_s": first, "single_s": best,
                  "batch_runs_per_s": {n} / elapsed, "batch_failed": int((df["status"] != "ok").sum()),
                  "omega_bit_end": float(res.omega_bit[-1])}}))
"""


def child(src: str, reps: int, n: int) -> dict:
    """One measurement in a fresh process with ``src`` first on the import path."""
    code = CHILD.format(bench=str(ROOT / "benchmarks"), scenario=str(ROOT / "scenarios" / "paper-closed-loop.toml"),
                        reps=reps, n=n)
    env = dict(os.environ, PYTHONPATH=src)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--old", default="8b29831", help="commit or src/ directory of the old kernel (default 8b29831)")
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--reps", type=int, default=200)
    ap.add_argument("--n", type=int, default=4000)
    args = ap.parse_args()
    if not Path(args.old).is_dir():
        args.old = str(export(args.old))
    new_src = str(ROOT / "src")
    rounds = []
    for _ in range(args.rounds):
        old = child(args.old, args.reps, args.n)
        new = child(new_src, args.reps, args.n)
        rounds.append({"old": old, "new": new})
        print(json.dumps(rounds[-1]), file=sys.stderr)
    best = {}
    for which in ("old", "new"):
        best[which] = {"single_s": min(r[which]["single_s"] for r in rounds),
                       "batch_runs_per_s": max(r[which]["batch_runs_per_s"] for r in rounds)}
    out = {
        "benchmark": "compare_kernels",
        "host": host(),
        "load_average": os.getloadavg(),
        "settings": {"rounds": args.rounds, "reps": args.reps, "n": args.n, "old_src": args.old},
        "best": best,
        "ratios": {
            "single_new_over_old": best["new"]["single_s"] / best["old"]["single_s"],
            "batch_throughput_new_over_old": best["new"]["batch_runs_per_s"] / best["old"]["batch_runs_per_s"],
        },
        "same_result": all(r["old"]["omega_bit_end"] == r["new"]["omega_bit_end"] for r in rounds),
        "rounds": rounds,
    }
    write_result("compare_kernels", out)


if __name__ == "__main__":
    main()
