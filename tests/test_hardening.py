"""Bounded memory and time, one line per failure: the cases of the hardening report, each as a test."""

from __future__ import annotations

import contextlib
import io
import os
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from stickslip.cli import main
from stickslip.errors import SimulationError, StickslipInputError
from stickslip.ranges import RANGES, PlausibilityWarning, check

ROOT = Path(__file__).resolve().parents[1]
SCEN = ROOT / "scenarios"
OPEN = (SCEN / "paper-open-loop.toml").read_text()
CLOSED = (SCEN / "paper-closed-loop.toml").read_text()
PAPER_POLES = 'poles = [-0.93, "-2+0.84j", "-2-0.84j", "-1.5+1j", "-1.5-1j", "-3+1.95j", "-3-1.95j"]'
#: Wall-time bound of one refusal [s]: loading a scenario takes < 0.5 s; the margin is for a shared machine.
REFUSAL_S = 10.0


def run(args) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in args])
    return code, out.getvalue(), err.getvalue()


def refused(tmp_path: Path, text: str, *needles: str, command: str = "simulate") -> str:
    path = tmp_path / "case.toml"
    path.write_text(text)
    out = tmp_path / "out"
    tic = time.perf_counter()
    code, stdout, err = run([command, path, *(["--out", out] if command == "simulate" else [])])
    assert time.perf_counter() - tic < REFUSAL_S
    assert code == 2, (code, err)
    assert err.count("\n") == 1 and err.startswith("error: case.toml: ") and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err
    assert not out.exists()
    return err


# The hangs and tracebacks of the report: each is refused by a plausible range, naming its key.
@pytest.mark.parametrize("text, key", [
    (OPEN.replace('k_p = "698.06 N*m/rad"', "k_p = 1e308"), "drillstring.k_p"),
    (OPEN.replace('c_p = "139.61 N*m*s/rad"', "c_p = 1e308"), "drillstring.c_p"),
    (OPEN.replace('c_b = "181.49 N*m*s/rad"', "c_b = 1e308"), "drillstring.c_b"),
    (OPEN.replace('R_b = "0.1556 m"', "R_b = 1e308"), "bit_rock.R_b"),
    (OPEN.replace("mu_s = 0.8 ", "mu_s = 1e308 "), "bit_rock.mu_s"),
    (OPEN.replace("mu_c = 0.5 ", "mu_c = 1e-308 "), "bit_rock.mu_c"),
    (OPEN.replace("gamma_b = 0.9 ", "gamma_b = 1e308 "), "bit_rock.gamma_b"),
    (OPEN.replace('v_f = "1 rad/s"', "v_f = 1e308"), "bit_rock.v_f"),
    (OPEN.replace('J_b = "471.97 kg*m^2"', "J_b = 1e-308"), "drillstring.J_b"),
    (OPEN.replace("n_pipe = 1 ", "n_pipe = 4096 "), "drillstring: 4099 elements"),
    (OPEN.replace('duration = "100 s"', "duration = 1e9").replace('dt_out = "0.01 s"', "dt_out = 1e3"),
     "simulation.duration"),
    (OPEN.replace('dt_out = "0.01 s"', 'dt_out = "5e-6 s"').replace('duration = "100 s"', 'duration = "10 s"'),
     "simulation.dt_out"),
    (CLOSED.replace(PAPER_POLES, "poles = [-1e4, -2e4, -3e4, -4e4, -5e4, -6e4, -7e4]"), "controller.observer.poles"),
    (CLOSED + '\n[actuator]\nmotor_tau = "1e-12 s"\n', "actuator.motor_tau"),
    (CLOSED + '\n[actuator]\nsample_time = "0.01 s"\nquantisation = "1e3 rad/s"\n', "actuator.quantisation"),
    (CLOSED + '\n[actuator]\nsample_time = "0.01 s"\ndelay = "1e6 s"\n', "actuator.delay"),
    (CLOSED + '\n[actuator]\nsample_time = "1e-9 s"\n', "actuator.sample_time"),
    (CLOSED + '\n[actuator]\nsample_time = "0.01 s"\nnoise_std = 0.01\nseed = -1\n', "actuator.seed"),
    (CLOSED + '\n[actuator]\nsample_time = "0.01 s"\nnoise_std = 1e300\n', "actuator.noise_std"),
])
def test_hangs_and_tracebacks_are_refused_in_one_line(tmp_path, text, key):
    refused(tmp_path, text, key)


def test_section_lengths_of_1e308_and_1e_minus_308_are_refused(tmp_path):
    geo = ('name = "g"\n[drillstring]\ntop_drive_inertia = 930\nbit_inertia = 470\n'
           '[[drillstring.sections]]\nlength = LEN\nod = "5 in"\nid = "4.276 in"\nshear_modulus = "79.3 GPa"\n'
           'density = 7850\nelements = 4\n[bit_rock]\npreset = "paper"\nwob = "97 kN"\n[top_drive]\ntorque = "10 kN*m"\n')
    for value in ("1e308", "1e-308"):
        refused(tmp_path, geo.replace("LEN", value), "drillstring.sections[0].length")


def test_stiff_controller_settings_are_refused(tmp_path):
    smc = (SCEN / "paper-smc.toml").read_text()
    assert "[controller]" in smc
    refused(tmp_path, smc.replace('epsilon = "4 rad/s"', 'epsilon = "1e-308 rad/s"', 1), "controller.epsilon")
    pi = (SCEN / "pi-stiff.toml").read_text()
    refused(tmp_path, pi.replace('zeta = 1.0', 'zeta = 1e308', 1), "controller.zeta")
    lqr = (SCEN / "paper-closed-loop-lqr.toml").read_text()
    import re

    q = re.search(r"^Q = .*$", lqr, re.M)
    assert q is not None
    refused(tmp_path, lqr.replace(q.group(0), "Q = [1e308, 1, 1, 1, 1, 1, 1, 1]"), "controller.gains.Q")


def test_controller_reference_has_a_plausible_range(tmp_path):
    """A reference beyond 1 000 rad/s is refused (constant or in a schedule); beyond 50 rad/s it is said."""
    pi = (SCEN / "pi-stiff.toml").read_text()
    assert 'reference = "12 rad/s"' in pi
    refused(tmp_path, pi.replace('reference = "12 rad/s"', 'reference = "2000 rad/s"'), "controller.reference",
            "got 2000 rad/s")
    sched = 'reference = { t = ["0 s", "5 s"], value = ["5 rad/s", "20000 rpm"] }'
    refused(tmp_path, pi.replace('reference = "12 rad/s"', sched), "controller.reference[1]")
    path = tmp_path / "w.toml"
    path.write_text(pi.replace('reference = "12 rad/s"', 'reference = "60 rad/s"'))
    code, _, err = run(["design", path])
    assert code == 0 and err.startswith("warning: controller.reference = 60 rad/s is outside the usual range")


def test_soft_range_warns_in_one_line_and_runs(tmp_path):
    path = tmp_path / "w.toml"
    path.write_text(OPEN.replace("mu_s = 0.8 ", "mu_s = 3.0 "))
    code, out, err = run(["modes", path])
    assert code == 0
    assert err.count("\n") == 1 and err.startswith("warning: bit_rock.mu_s = 3 ") and "usual range" in err


def test_every_range_is_consistent():
    for key, rng in RANGES.items():
        assert rng.hard[0] <= rng.soft[0] <= rng.soft[1] <= rng.hard[1], key
        assert rng.source, key
    with pytest.raises(StickslipInputError, match="drillstring.k_p"):
        check("drillstring.k_p", float("inf"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", PlausibilityWarning)
        assert check("drillstring.k_p", 698.06) == 698.06  # the paper's value is usual


@pytest.mark.parametrize("kind", ["device", "fifo", "huge", "folder"])
def test_scenario_that_is_not_a_small_regular_file_is_refused_quickly(tmp_path, kind):
    path = {"device": Path("/dev/zero"), "folder": tmp_path}.get(kind, tmp_path / "s.toml")
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "huge":
        with open(path, "wb") as fh:
            fh.truncate(10 * 1024**3)  # sparse: 10 GiB without using the disk
    tic = time.perf_counter()
    code, _, err = run(["simulate", path, "--out", tmp_path / "o"])
    assert time.perf_counter() - tic < REFUSAL_S
    assert code == 2 and err.count("\n") == 1 and err.startswith("error: "), err
    assert not (tmp_path / "o").exists()


def test_numpy_warnings_do_not_spill_before_the_error_line(tmp_path, monkeypatch):
    import stickslip.api as api

    def noisy(*a, **k):
        np.float64(1.0) / np.zeros(3)  # would print "RuntimeWarning: divide by zero"
        np.exp(np.array([1e308]))
        warnings.warn("overflow encountered in exp", RuntimeWarning)
        raise SimulationError("the simulation diverged at t = 1 s")

    monkeypatch.setattr(api, "simulate", noisy)
    path = tmp_path / "s.toml"
    path.write_text(OPEN)
    code, out, err = run(["simulate", path, "--out", tmp_path / "o"])
    assert code == 1 and err == "error: the simulation diverged at t = 1 s\n"
    assert not (tmp_path / "o").exists()


def test_sigint_prints_one_line(tmp_path, monkeypatch):
    import stickslip.api as api
    import stickslip.study as study

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(api, "simulate", interrupted)
    path = tmp_path / "s.toml"
    path.write_text(OPEN)
    code, _, err = run(["simulate", path, "--out", tmp_path / "o"])
    assert code == 130 and err == "interrupted\n"
    monkeypatch.setattr(study, "execute", interrupted)
    sweep = tmp_path / "sw.toml"
    sweep.write_text(f'scenario = "{SCEN / "paper-open-loop.toml"}"\nengine = "fast"\n[grid]\nwob_N = [1e5]\n')
    code, _, err = run(["sweep", sweep, "--out", tmp_path / "sw", "--quiet"])
    assert code == 130 and err.count("\n") == 1 and err.startswith("interrupted: ") and "resume" in err


def test_bad_scheduler_address_is_refused_before_any_folder(tmp_path):
    sweep = tmp_path / "sw.toml"
    sweep.write_text(f'scenario = "{SCEN / "paper-open-loop.toml"}"\nengine = "fast"\n[grid]\nwob_N = [1e5]\n')
    code, _, err = run(["sweep", sweep, "--out", tmp_path / "sw", "--executor", "dask",
                        "--scheduler", "not an address", "--quiet"])
    assert code == 2 and err.count("\n") == 1 and err.startswith("error: --scheduler:"), err
    assert not (tmp_path / "sw").exists()


def test_controller_without_observer_writes_no_nan_estimate_column(tmp_path):
    text = (SCEN / "pi-stiff.toml").read_text()
    path = tmp_path / "pi.toml"
    path.write_text(text)
    out = tmp_path / "o"
    code, _, err = run(["simulate", path, "--out", out, "--duration", "5 s", "--engine", "fast"])
    assert code == 0, err
    header = (out / "timeseries.csv").read_text().splitlines()[0].split(",")
    assert "omega_ref_rad_s" in header and "omega_bit_est_rad_s" not in header
    data = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1)
    assert np.all(np.isfinite(data))


def test_reference_engine_stops_a_run_projected_beyond_its_time_budget(tmp_path, monkeypatch):
    import stickslip.sim.hybrid as hybrid

    monkeypatch.setattr(hybrid, "WARMUP_S", 0.0)
    monkeypatch.setattr(hybrid, "MAX_WALL_S", 1e-3)
    path = tmp_path / "s.toml"
    path.write_text(OPEN)
    tic = time.perf_counter()
    code, _, err = run(["simulate", path, "--out", tmp_path / "o"])
    assert time.perf_counter() - tic < REFUSAL_S
    assert code == 1 and err.count("\n") == 1 and "engine = 'fast'" in err, err
    assert not (tmp_path / "o").exists()


def test_reference_engine_stops_a_run_projected_beyond_its_memory_budget(tmp_path, monkeypatch):
    # every step's interpolant is kept until the grid is sampled: a long stiff run (a 430-element string:
    # 15.7 GB after 10 min before this guard; now refused after 4 096 evaluations, 7 s) must stop in one
    # line naming the fast engine, before it fills the memory, and write nothing
    import stickslip.sim.hybrid as hybrid

    monkeypatch.setattr(hybrid, "MEMORY_WARMUP_CALLS", 256)
    monkeypatch.setattr(hybrid, "MAX_DENSE_BYTES", 2**16)  # the 100-s open loop projects about 0.5 MiB
    path = tmp_path / "s.toml"
    path.write_text(OPEN)
    code, _, err = run(["simulate", path, "--out", tmp_path / "o"])
    assert code == 1 and err.count("\n") == 1, err
    assert "of memory for this run" in err and "limit 64 KiB" in err and "engine = 'fast'" in err, err
    assert not (tmp_path / "o").exists()
    # the default budget leaves the paper's runs alone
    monkeypatch.setattr(hybrid, "MAX_DENSE_BYTES", 4 * 2**30)
    code, _, err = run(["simulate", path, "--out", tmp_path / "o2"])
    assert code == 0, err


def test_reference_engine_reports_progress(tmp_path):
    import stickslip
    from stickslip.sim.hybrid import reporting

    sc = stickslip.load_scenario(SCEN / "paper-open-loop.toml")
    seen: list[float] = []
    with reporting(seen.append):
        stickslip.simulate(sc, engine="reference", duration=20.0)
    assert len(seen) >= 2 and min(seen) >= 0.0
    assert 10.0 < max(seen) <= 20.0 + 1e-9  # reported up to near the end of the 20 s run, never beyond
