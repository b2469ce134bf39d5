"""Run every benchmark (JSON into benchmarks/results/): `make bench`."""

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
RUNS = [
    ["bench_startup.py"],
    ["bench_single.py"],
    ["bench_duration.py"],
    ["bench_size.py"],
    ["bench_batch.py", "--n", "10000", "--engine", "fast", "--dask"],
    ["bench_batch_overrides.py"],
    ["bench_metric_bounds.py"],
    ["bench_batch_baseline.py"],
    ["bench_batch_baseline.py", "--api", "--baseline", "8b29831", "--n", "10000"],
    ["compare_kernels.py"],
    ["bench_varied_plants.py"],
    ["bench_estimation_scale.py"],
    ["bench_contact.py"],
    ["estimators.py"],
]
#: Needs the app extra and Chromium (skipped with a message otherwise).
OPTIONAL = [["bench_app.py"]]

if __name__ == "__main__":
    import os

    print(f"== load average {os.getloadavg()[0]:.1f} (1 min) at the start", flush=True)
    for args in RUNS:
        print(f"== {' '.join(args)}", flush=True)
        subprocess.run([sys.executable, str(HERE / args[0]), *args[1:]], check=True)
    for args in OPTIONAL:
        print(f"== {' '.join(args)}", flush=True)
        if subprocess.run([sys.executable, str(HERE / args[0]), *args[1:]]).returncode:
            print(f"   {args[0]} skipped or failed (needs the app extra and /usr/bin/chromium)", flush=True)
