"""Runs killed at random points (SIGINT, SIGKILL) leave a complete old set, a complete new set, or resumable parts.

Sweeps: after every kill each part left in ``results/`` proves it belongs to the sweep, and resuming
gives rows equal to an uninterrupted run exactly.  ``simulate``: after every kill the folder holds
either the previous run's files byte for byte or the new run's complete set.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

from stickslip.cli import main
from stickslip.report.outdir import owner
from stickslip.study import Sweep, chunks_of, part_problem, read_results

SCEN = Path(__file__).resolve().parents[2] / "scenarios"
#: Kill points are drawn from this seed (reproducible), uniformly over the first seconds of each run.
SEED = 16


def _spawn(args: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "stickslip.cli", *map(str, args)], cwd=cwd,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "PYTHONWARNINGS": "ignore"})


def _kill_after(proc: subprocess.Popen, delay: float, sig: int, started=None) -> tuple[int, str]:
    """Send ``sig`` ``delay`` seconds after ``started()`` turns true (at once for SIGKILL: any point counts).

    SIGINT waits for the command to have started its work: a Ctrl-C during Python's own start-up (the
    imports, before the command runs) prints the interpreter's traceback, which is outside the command.
    """
    if sig == signal.SIGINT and started is not None:
        wait = time.time() + 120
        while time.time() < wait and proc.poll() is None and not started():
            time.sleep(0.01)
    deadline = time.time() + delay
    while time.time() < deadline and proc.poll() is None:
        time.sleep(0.02)
    if proc.poll() is None:
        proc.send_signal(sig)
    code = proc.wait(timeout=120)
    return code, proc.stderr.read()


def _holds(proc: subprocess.Popen, path: Path) -> bool:
    """True once ``proc`` has ``path`` open (Linux /proc)."""
    try:
        fds = list(Path(f"/proc/{proc.pid}/fd").iterdir())
        return any(os.readlink(fd) == str(path) for fd in fds)
    except OSError:
        return False


def _sweep_file(tmp_path: Path) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(
        f'scenario = "{SCEN / "paper-open-loop.toml"}"\nengine = "reference"\nchunk_size = 2\nduration = "20 s"\n'
        '[monte_carlo]\nn = 12\nseed = 11\nwob_N = { dist = "uniform", low = "60 kN", high = "140 kN" }\n'
    )
    return path


def test_sweep_killed_at_random_points_resumes_to_the_uninterrupted_rows(tmp_path):
    sweep = _sweep_file(tmp_path)
    spec = Sweep(sweep)
    full, part = tmp_path / "full", tmp_path / "part"
    assert main(["sweep", str(sweep), "--out", str(full), "--workers", "1", "--quiet"]) == 0
    rng = random.Random(SEED)
    for trial, sig in enumerate([signal.SIGINT, signal.SIGKILL, signal.SIGINT, signal.SIGKILL]):
        proc = _spawn(["sweep", sweep, "--out", part, "--workers", "1", "--quiet"], tmp_path)
        code, err = _kill_after(proc, rng.uniform(0.0, 3.0) if sig == signal.SIGINT else rng.uniform(1.0, 9.0), sig,
                                started=lambda: _holds(proc, part / ".lock"))
        assert "Traceback" not in err, err
        if sig == signal.SIGINT and code == 130:
            assert err.count("\n") == 1 and err.startswith("interrupted"), err
        if not part.exists():
            continue  # killed before the folder was made
        for path in sorted((part / "results").glob("part-*.parquet")):
            assert part_problem(path, spec, int(path.name[5:10])) is None, (trial, path.name)
        if (part / "manifest.json").exists():
            manifest = json.loads((part / "manifest.json").read_text())
            assert manifest["digest"] == spec.digest
    assert main(["sweep", str(sweep), "--out", str(part), "--workers", "1", "--quiet"]) == 0
    a, b = read_results(full).to_pandas(), read_results(part).to_pandas()
    assert len(a) == spec.n_rows == 12 and len(chunks_of(12, 2)) == spec.n_chunks
    assert a.equals(b)  # exactly, NaN-aware
    assert not list((part / "results").glob(".*.tmp"))


def _scenario(tmp_path: Path, duration: str) -> Path:
    path = tmp_path / f"s-{duration.split()[0]}.toml"
    path.write_text((SCEN / "paper-open-loop.toml").read_text().replace('duration = "100 s"', f'duration = "{duration}"'))
    return path


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir()} if folder.exists() else {}


def test_simulate_killed_at_random_points_leaves_the_old_or_the_new_set(tmp_path):
    out = tmp_path / "res"
    assert main(["simulate", str(_scenario(tmp_path, "30 s")), "--out", str(out), "--quiet"]) == 0
    old = _snapshot(out)
    new_scenario = _scenario(tmp_path, "200 s")
    rng = random.Random(SEED)
    outcomes = set()
    for sig in [signal.SIGINT, signal.SIGKILL] * 2:
        proc = _spawn(["simulate", new_scenario, "--out", out, "--quiet"], tmp_path)
        code, err = _kill_after(proc, rng.uniform(0.0, 2.0) if sig == signal.SIGINT else rng.uniform(0.5, 8.0), sig,
                                started=lambda: bool(list(tmp_path.glob(f".res.tmp-{proc.pid}-*"))))
        assert "Traceback" not in err, err
        now = _snapshot(out)
        if now == old:
            outcomes.add("old")
            if sig == signal.SIGINT and code == 130:
                assert err == "interrupted\n", err
                assert not [p for p in tmp_path.iterdir() if p.name.startswith(".res.tmp-")]
            continue
        # otherwise: the complete new set, all files of the 200-s run (the kill may land after the swap,
        # while the process drops the old set or prints its line: the exit code does not matter then)
        assert code in (0, -signal.SIGKILL, -signal.SIGINT, 130) and owner(out) == "simulate", (code, err)
        assert {"timeseries.csv", "events.csv", "summary.json", "speeds.png"} <= set(now)
        last = now["timeseries.csv"].decode().rstrip().splitlines()[-1]
        assert float(last.split(",")[0]) == 200.0
        assert json.loads(now["summary.json"])["parameters_si"]["simulation"]["duration_s"] == 200.0
        outcomes.add("new")
        old = now
    assert outcomes  # every trial ended in one of the two states


def test_a_killed_runs_temporary_folder_is_removed_by_the_next_run(tmp_path):
    scen = _scenario(tmp_path, "300 s")
    out = tmp_path / "res"
    proc = _spawn(["simulate", scen, "--out", out, "--quiet"], tmp_path)
    deadline = time.time() + 60
    while time.time() < deadline and not list(tmp_path.glob(".res.tmp-*")):
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert list(tmp_path.glob(".res.tmp-*")) and not out.exists()
    assert main(["simulate", str(_scenario(tmp_path, "5 s")), "--out", str(out), "--quiet"]) == 0
    assert not list(tmp_path.glob(".res.tmp-*")) and owner(out) == "simulate"


def test_ctrl_c_inside_a_c_callback_still_interrupts_in_one_line(tmp_path, capsys, monkeypatch):
    """A SIGINT that lands while numba compiles arrives inside llvmlite's ctypes callback, where Python
    "ignores" it: it printed a traceback and the command went on (seen once in CI).  The CLI raises it again:
    exit 130, the one ``interrupted`` line, nothing written.  A ctypes callback raising KeyboardInterrupt
    stands in for the compiler here."""
    import ctypes

    import stickslip.api

    def interrupted_in_callback(*args, **kwargs):
        def boom():
            raise KeyboardInterrupt

        ctypes.CFUNCTYPE(None)(boom)()  # Python reports it as unraisable and carries on
        time.sleep(2.0)  # the interrupt, raised again, lands within 0.05 s
        raise AssertionError("the interrupt was dropped")

    monkeypatch.setattr(stickslip.api, "simulate", interrupted_in_callback)
    out = tmp_path / "res"
    code = main(["simulate", str(_scenario(tmp_path, "30 s")), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert code == 130 and err == "interrupted\n", (code, err)
    assert not out.exists()
