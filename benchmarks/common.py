"""Shared pieces of the benchmark scripts: host facts, best-of timing, the JSON result file."""

from __future__ import annotations

import json
import math
import os
import platform
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"


def host() -> dict[str, object]:
    """CPU count, machine, Python and numpy versions."""
    return {"cpus": os.cpu_count(), "machine": platform.machine(), "python": platform.python_version(),
            "numpy": np.__version__}


def blas_threads() -> object:
    """The BLAS libraries loaded and their thread counts (``threadpoolctl``), None without it."""
    try:
        from threadpoolctl import threadpool_info
    except ImportError:  # pragma: no cover
        return None
    return [{"api": d.get("internal_api"), "threads": d.get("num_threads")} for d in threadpool_info()]


def best_of(fn, reps: int, clock=time.perf_counter):
    """``(shortest time [s], last result)`` of ``reps`` calls of ``fn()``: wall time, or ``clock=time.process_time``
    for the CPU time of the process (all threads)."""
    best = math.inf
    out = None
    for _ in range(reps):
        t0 = clock()
        out = fn()
        best = min(best, clock() - t0)
    return best, out


def write_result(name: str, out: dict) -> None:
    """Print the result as JSON and write it to ``benchmarks/results/NAME.json``."""
    text = json.dumps(out, indent=2)
    print(text)
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{name}.json").write_text(text + "\n")


def export(commit: str) -> Path:
    """``src/`` of ``commit`` in a kept folder (``git archive``), its path."""
    full = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short=12", commit], capture_output=True,
                          text=True, check=True).stdout.strip()
    dest = Path(tempfile.gettempdir()) / f"stickslip-src-{full}"
    if not (dest / "src" / "stickslip" / "__init__.py").is_file():
        dest.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(["git", "-C", str(ROOT), "archive", full, "src"], capture_output=True, check=True)
        subprocess.run(["tar", "-x", "-C", str(dest)], input=archive.stdout, check=True)
    return dest / "src"
