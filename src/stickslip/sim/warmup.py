"""Compile the compiled engines' kernels once into numba's on-disk cache: ``python -m stickslip.sim.warmup``.

``make install`` (and so ``make demo``) runs this after installing, so that the first fast run in a
fresh clone loads compiled machine code (≈ 0.5 s CPU) instead of compiling it (≈ 55–90 s CPU on a 2-core
machine).  The kernels carry ``cache=True``: the cache lives in the ``__pycache__`` folders beside the
sources (an editable install's ``src/stickslip/...``) and is reused by every later process as long as
the sources and numba's version are unchanged.

What is compiled: a single run and a one-thread and a threaded batch on the modal engine (the paper's
closed loop, and its open loop: a torque schedule) and on the Runge–Kutta engine (sliding-mode
control), each 2 s long — the specialisations every command uses; and the contact engine (friction at
every node, for a scenario with ``[well]``: Well A off bottom, 2 s; ≈ 8 s CPU to compile).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path


#: Shipped scenarios whose runs compile every kernel specialisation the commands use.
SCENARIOS = ("paper-closed-loop", "paper-open-loop", "paper-smc")
#: A shipped scenario with a ``[well]``: its run compiles the contact engine's kernel.
WELL_SCENARIO = "well-a-offbottom"


def _scenarios() -> Path:
    """The shipped ``scenarios/`` folder (the checkout's, for an editable install; else the current folder's)."""
    here = Path(__file__).resolve().parents[3] / "scenarios"
    return here if here.is_dir() else Path.cwd() / "scenarios"


def warm(quiet: bool = False) -> float:
    """Run every kernel once (compiling or loading it); returns the CPU time spent [s]."""
    t0 = time.process_time()
    say = (lambda *_: None) if quiet else (lambda text: print(text, file=sys.stderr, flush=True))
    say("compiling kernels (once, ~1-2 min CPU on 2 cores; cached on disk for every later run) ...")

    from stickslip.api import load_scenario, simulate
    from stickslip.model import plant
    from stickslip.sim.modal.prepare import prepare_fast
    from stickslip.sim.modal.run import batch_runs
    from stickslip.sim.rk import batch_runs_rk, prepare_rk

    for name in SCENARIOS:
        t1 = time.process_time()
        sc = load_scenario(_scenarios() / f"{name}.toml")
        res = simulate(sc, engine="fast", duration=2.0)
        p, top = plant(sc.simulated_string()), sc.top_drive()
        for parallel in (False, True):
            if res.meta.get("method") == "rk":
                batch_runs_rk(prepare_rk(p, top, dt_out=0.01), [sc.law] * 2, sc.wob, duration=2.0, parallel=parallel)
            else:
                batch_runs(prepare_fast(p, top, dt_out=0.01), [sc.law] * 2, [sc.wob] * 2, duration=2.0,
                           parallel=parallel)
        say(f"  {name} ({res.meta.get('method', 'modal')}): {time.process_time() - t1:.1f} s")
    t1 = time.process_time()
    simulate(load_scenario(_scenarios() / f"{WELL_SCENARIO}.toml"), engine="contact", duration=2.0)
    say(f"  {WELL_SCENARIO} (contact): {time.process_time() - t1:.1f} s")
    spent = time.process_time() - t0
    say(f"kernels ready ({spent:.1f} s CPU), cache in {Path(__file__).resolve().parent}/**/__pycache__")
    return spent


if __name__ == "__main__":
    warm(quiet="--quiet" in sys.argv[1:])
