"""Per-run cost of a metrics-only batch now vs a baseline commit, measured in the same run.

Usage::

    .venv/bin/python benchmarks/bench_batch_baseline.py [--baseline 1ac7b9f] [--rounds 3] [--n 4000]

The baseline's ``src/`` is exported with ``git archive BASELINE src`` into
``$TMPDIR/stickslip-src-BASELINE`` (kept, so that its numba cache is compiled only on the first use:
≈ 1–2 min of CPU) and imported in a fresh process (``PYTHONPATH``) with the same interpreter and
packages as the working tree's ``src/``.  Each round runs one process per side, baseline then current,
so that a change of machine load hits both alike; the best of all rounds per side is compared.

Each process measures, on the §4.3 closed loop (``scenarios/paper-closed-loop.toml``, 100 s, 0.01 s
metric grid), CPU time per run (``time.process_time``), best of ``--reps``:

* ``kernel_us``: the modal batch kernel alone on one thread
  (:func:`stickslip.sim.modal.run.batch_runs`, WOB and reference speed varied);
* ``wob_only_us`` / ``wob_speed_us``: a chunk as batches run it
  (:func:`stickslip.runs.chunks.run_chunk`, all numba threads) overriding WOB only, and WOB and speed;
* ``batch_per_s``: :func:`stickslip.simulate_batch` of ``--n`` runs on all cores (wall clock).

With ``--api`` each process measures only what a user calls, so that a baseline from before the
batch machinery of ``stickslip.runs`` existed can be compared (the issue's "today": ``--baseline
8b29831``, the commit before the engine contract): :func:`stickslip.simulate_batch` of ``--n`` runs
overriding WOB only (``api_wob_only_us``) and WOB and speed (``api_wob_speed_us``), CPU time of the
whole process per run (all threads), and the throughput by the wall clock.

Rows are compared between the sides (largest metric difference of the WOB + speed chunk).  Writes
JSON to stdout and ``benchmarks/results/batch_baseline.json``.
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
import json, math, sys, time
sys.path.insert(0, {bench!r})
from common import best_of
import numpy as np
import stickslip
from stickslip.model import plant
from stickslip.sim.modal.prepare import prepare_fast
from stickslip.sim.modal.run import batch_runs
from stickslip.runs.chunks import run_chunk

n, reps = {n}, {reps}
sc = stickslip.load_scenario({scenario!r})
rng = np.random.default_rng(0)
wob = rng.uniform(60e3, 160e3, n)
speed = rng.uniform(4.0, 14.0, n)
model = prepare_fast(plant(sc.simulated_string()), sc.top_drive(), dt_out=sc.dt_out)
wl, rl = [float(v) for v in wob], [float(v) for v in speed]

def cpu_best(fn):
    return best_of(fn, reps, clock=time.process_time)

batch_runs(model, sc.law, wl[:8], rl[:8], duration=sc.duration, parallel=False)
k_s, k_out = cpu_best(lambda: batch_runs(model, sc.law, wl, rl, duration=sc.duration, parallel=False))
res = {{"module": stickslip.__file__, "kernel_us": 1e6 * k_s / n}}
for name, cols in (("wob_only_us", ["wob_N"]), ("wob_speed_us", ["wob_N", "omega_ref_rad_s"])):
    vals = np.column_stack([wob, speed][: len(cols)])
    run_chunk(sc, cols, vals[:64], "fast", threads=True)
    s, rows = cpu_best(lambda: run_chunk(sc, cols, vals, "fast", threads=True))
    res[name] = 1e6 * s / n
res["rows"] = [[r[k] for k in ("peak_bit_rad_s", "ssi", "stick_fraction", "n_stick_events", "settling_time_s",
                               "peak_torque_top_Nm")] for r in rows[:200]]
ov = {{"wob_N": wob, "omega_ref_rad_s": speed}}
stickslip.simulate_batch(sc, {{k: v[:16] for k, v in ov.items()}}, engine="fast", chunk_size=1)
t0 = time.perf_counter()
df = stickslip.simulate_batch(sc, ov, engine="fast")
res["batch_per_s"] = n / (time.perf_counter() - t0)
res["failed"] = int((df["status"] != "ok").sum())
print(json.dumps(res))
"""


API_CHILD = r"""
import json, math, sys, time
import numpy as np
import stickslip

n, reps = {n}, {reps}
sc = stickslip.load_scenario({scenario!r})
rng = np.random.default_rng(0)
wob = rng.uniform(60e3, 160e3, n)
speed = rng.uniform(4.0, 14.0, n)
res = {{"module": stickslip.__file__}}
for name, ov in (("api_wob_only_us", {{"wob_N": wob}}), ("api_wob_speed_us", {{"wob_N": wob, "omega_ref_rad_s": speed}})):
    stickslip.simulate_batch(sc, {{k: v[:64] for k, v in ov.items()}}, engine="fast")
    best_cpu, best_wall = math.inf, math.inf
    for _ in range(reps):
        c0, t0 = time.process_time(), time.perf_counter()
        df = stickslip.simulate_batch(sc, ov, engine="fast")
        best_cpu = min(best_cpu, time.process_time() - c0)
        best_wall = min(best_wall, time.perf_counter() - t0)
    res[name] = 1e6 * best_cpu / n
    res[name.replace("_us", "_per_s")] = n / best_wall
    res["failed"] = int((df["status"] != "ok").sum()) if "status" in df else 0
res["rows"] = df[["peak_bit_rad_s", "ssi", "stick_fraction"]].to_numpy()[:200].tolist()
print(json.dumps(res))
"""
API_KEYS = ("api_wob_only_us", "api_wob_speed_us")
KERNEL_KEYS = ("kernel_us", "wob_only_us", "wob_speed_us")


def child(src: Path, n: int, reps: int, api: bool = False) -> dict:
    """One measurement in a fresh process with ``src`` first on the import path."""
    code = (API_CHILD if api else CHILD).format(bench=str(ROOT / "benchmarks"), scenario=str(ROOT / "scenarios" / "paper-closed-loop.toml"),
                        n=n, reps=reps)
    env = dict(os.environ, PYTHONPATH=str(src))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    if out.returncode:
        raise SystemExit(out.stderr)
    res = json.loads(out.stdout.strip().splitlines()[-1])
    if Path(res["module"]).resolve().parents[1] != src.resolve():
        raise SystemExit(f"the child imported {res['module']}, not {src}")
    return res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default="1ac7b9f", help="commit to compare against (default: 1ac7b9f)")
    ap.add_argument("--api", action="store_true", help="measure stickslip.simulate_batch only (any baseline)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--n", type=int, default=4000)
    ap.add_argument("--reps", type=int, default=3)
    args = ap.parse_args()
    old_src, new_src = export(args.baseline), ROOT / "src"
    load0 = os.getloadavg()
    rounds = []
    for _ in range(args.rounds):
        rounds.append({side: child(src, args.n, args.reps, args.api)
                       for side, src in (("baseline", old_src), ("current", new_src))})
        print(json.dumps({k: {q: v for q, v in r.items() if q != "rows"} for k, r in rounds[-1].items()}),
              file=sys.stderr)
    keys = API_KEYS if args.api else KERNEL_KEYS
    rate = [k.replace("_us", "_per_s") for k in keys] if args.api else ["batch_per_s"]
    best = {side: {key: min(r[side][key] for r in rounds) for key in keys} for side in ("baseline", "current")}
    for side in best:
        best[side].update({key: max(r[side][key] for r in rounds) for key in rate})
    speed_up = {key: best["baseline"][key] / best["current"][key] for key in keys}
    speed_up.update({key: best["current"][key] / best["baseline"][key] for key in rate})
    diff = max(abs(a - b) for ra, rb in zip(rounds[0]["baseline"]["rows"], rounds[0]["current"]["rows"])
               for a, b in zip(ra, rb) if a == a and b == b)
    out = {
        "benchmark": "batch_baseline_api" if args.api else "batch_baseline",
        "host": host(),
        "load_average_start": load0,
        "load_average_end": os.getloadavg(),
        "settings": {"baseline": args.baseline, "baseline_src": str(old_src), "rounds": args.rounds, "n": args.n,
                     "reps": args.reps, "api": args.api},
        "best": best,
        "speed-up": speed_up,
        "max_row_difference": float(diff),
        "rounds": [{k: {q: v for q, v in r.items() if q != "rows"} for k, r in rd.items()} for rd in rounds],
    }
    write_result(out["benchmark"], out)


if __name__ == "__main__":
    main()
