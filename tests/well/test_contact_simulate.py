"""The contact engine behind ``stickslip simulate``: engine choice, every controller, the exact engines as the
check without wellbore friction, and one-line refusals of bad well input.

With every friction factor 0 the wellbore carries no torque and the contact engine solves the same hybrid
system as the other engines (the bit law on the bit node), so they are its independent reference: the exact
event-driven engine for the convergence order, the exact modal / compiled engine for every controller.
"""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import numpy as np
import pytest

from stickslip.api import default_engine, simulate
from stickslip.cli import main
from stickslip.scenario import load_scenario, scenario_from_dict

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cases import dumps, scenario  # noqa: E402
from test_torque_drag_cli import BAD, SURVEY  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
ZERO = {"cased": {"static": 0.0, "kinetic": 0.0}, "open": {"static": 0.0, "kinetic": 0.0}}
CONTROLLERS = ["pi", "soft-pi", "ztorque", "softspeed", "smc", "observer-tracking"]


def frictionless(duration: float, time_step: float, **changes) -> dict:
    """3 000 m of drill pipe in 10 elements, vertical, no wellbore friction, bit on bottom (paper law, 100 kN)."""
    data = scenario(3000.0, elements=10, friction=copy.deepcopy(ZERO), time_step=time_step)
    data["simulation"] = {"duration": duration, "dt_out": 0.01}
    data["top_drive"] = {"torque": 12e3}
    data.update(changes)
    return data


def test_a_well_scenario_runs_on_the_contact_engine_unless_told_otherwise():
    sc = load_scenario(ROOT / "scenarios" / "well-a-offbottom.toml")
    assert default_engine(sc) == "contact"
    assert default_engine(load_scenario(ROOT / "scenarios" / "paper-open-loop.toml")) == "reference"
    data = frictionless(1.0, 1e-3)
    assert simulate(scenario_from_dict(data)).meta["engine"] == "contact"
    data["simulation"]["engine"] = "fast"  # an explicit engine wins
    assert default_engine(scenario_from_dict(data)) == "fast"


def test_without_wellbore_friction_it_converges_to_the_exact_hybrid_engine_at_first_order():
    """Open loop 12 kN·m, 12 s with two stick-slip cycles of the bit.  Mean bit-speed error against the
    event-driven reference engine (events by root finding, rtol 1e-8) for h = 1, 0.5, 0.25, 0.125 ms:
    fitted order 1 ± 0.2 (backward Euler, the friction's velocity weakening lagged by one step);
    the same events, timed within 0.01 s from h = 0.5 ms (measured 0.0069 s; 0.0016 s at 0.125 ms)."""
    ref = simulate(scenario_from_dict(frictionless(12.0, 1e-3)), engine="reference")
    steps = [1e-3, 5e-4, 2.5e-4, 1.25e-4]
    errors = []
    for h in steps:
        res = simulate(scenario_from_dict(frictionless(12.0, h)))
        assert res.meta["engine"] == "contact" and res.meta["dt_s"] == pytest.approx(h)
        errors.append(np.mean(np.abs(res.omega_bit - ref.omega_bit)))
        assert [e.kind for e in res.events] == [e.kind for e in ref.events]
        if h <= 5e-4:
            assert max(abs(a.t - b.t) for a, b in zip(res.events, ref.events)) < 0.01
    assert len([e for e in ref.events if e.kind == "stick"]) >= 2
    order = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert order == pytest.approx(1.0, abs=0.2)


@pytest.mark.parametrize("kind", CONTROLLERS)
def test_every_controller_runs_through_its_loop_form_as_on_the_compiled_engines(kind):
    """Each controller (through ``loop_form``) at 10 rad/s on the frictionless well, 12 s, h = 0.25 ms, against
    the compiled engines (exact modal for linear loops, Runge-Kutta for SMC): the same bit events, timed within
    0.06 s (first order in h: measured ≤ 0.0037 s with the stiff laws, 0.03-0.05 s with the soft loops, whose
    re-sticks are grazing), top speed within 0.25 rad/s (measured ≤ 0.21), top torque within 3 % of its peak,
    and the controller's own columns (reference, estimates) present."""
    data = frictionless(12.0, 2.5e-4)
    del data["top_drive"]
    data["controller"] = {"type": kind, "reference": 10.0}
    sc = scenario_from_dict(data)
    res, fast = simulate(sc), simulate(sc, engine="fast")
    assert res.meta["engine"] == "contact"
    assert set(fast.columns) <= set(res.columns)
    assert [e.kind for e in res.events] == [e.kind for e in fast.events]
    if fast.events:
        assert max(abs(a.t - b.t) for a, b in zip(res.events, fast.events)) < 0.06
    assert np.max(np.abs(res.omega_top - fast.omega_top)) < 0.25
    assert np.max(np.abs(res.torque_top - fast.torque_top)) < 0.03 * np.max(np.abs(fast.torque_top))
    np.testing.assert_allclose(res.column("omega_ref_rad_s"), fast.column("omega_ref_rad_s"))


def test_wellbore_friction_adds_the_rotating_torque_at_the_surface(tmp_path):
    """Constant 10 rad/s under a stiff PI in a straight 50° hole, off bottom, no stick-slip (kinetic = static):
    the mean top torque over the last 10 s equals the soft-string rotating torque μ w_b L sin θ r (1 %)."""
    from cases import DP, pipe_weight
    data = scenario(2000.0, elements=40, survey={"md": [0, 2010], "inclination": [50, 50], "azimuth": [0, 0]},
                    hole_depth=2010.0, friction={"cased": {"static": 0.25, "kinetic": 0.25},
                                                 "open": {"static": 0.25, "kinetic": 0.25}})
    del data["top_drive"]
    data["controller"] = {"type": "pi", "reference": 10.0, "tuning": "stiff"}
    data["simulation"] = {"duration": 40.0, "dt_out": 0.01}
    res = simulate(scenario_from_dict(data))
    tail = res.t > 30
    expected = 0.25 * pipe_weight() * 2000.0 * np.sin(np.radians(50)) * DP["od"] / 2
    assert np.mean(res.torque_top[tail]) == pytest.approx(expected, rel=0.01)
    assert np.all(res.torque_bit == 0.0)  # off bottom: no rock at the bit


def test_cli_simulate_writes_the_usual_files_for_a_well(tmp_path):
    out = tmp_path / "run"
    path = tmp_path / "w.toml"
    path.write_text(dumps(frictionless(2.0, 1e-3)))
    assert main(["simulate", str(path), "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["engine"] == "contact"
    assert (out / "timeseries.csv").exists() and (out / "node_speeds.png").exists()
    assert main(["simulate", str(path), "--out", str(tmp_path / "fast"), "--engine", "fast", "--quiet"]) == 0


EXTRA_BAD = [
    (lambda d: d["well"]["friction"].update(threshold_speed="-1 rad/s"), "well.friction.threshold_speed", "-1"),
    (lambda d: d["well"].update(normal_force="magnetic"), "well.normal_force", "magnetic"),
    (lambda d: d["well"].update(time_step="0 s"), "well.time_step", "0 s"),
    (lambda d: d["well"].update(time_step="1 s"), "well.time_step", "1 s"),
]


@pytest.mark.parametrize("mutate, key, value", BAD[:-1] + EXTRA_BAD, ids=[b[1] + "=" + b[2] for b in BAD[:-1] + EXTRA_BAD])
def test_bad_well_input_to_simulate_is_one_line_exit_2_nothing_written(mutate, key, value, tmp_path, capsys):
    data = scenario(3000.0, survey=copy.deepcopy(SURVEY))
    mutate(data)
    if "well" in data:
        data["well"]["survey"] = {k: v for k, v in data["well"]["survey"].items() if v is not None}
    path = tmp_path / "bad.toml"
    path.write_text(dumps(data))
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("error: bad.toml: ") and key in err[0] and value in err[0], err[0]
    assert not out.exists()


def test_a_run_that_would_record_too_many_node_values_is_refused_in_one_line(tmp_path, capsys):
    """1 h on a 0.01 s grid with 61 nodes: 360 001 x 61 = 2.2e7 node values > 2e7 (~160 MB per array): exit 2."""
    data = frictionless(3600.0, 1e-3)
    data["drillstring"]["sections"][0]["elements"] = 60
    path = tmp_path / "long.toml"
    path.write_text(dumps(data))
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "simulation.dt_out" in err[0] and "0.01 s" in err[0], err
    assert not out.exists()


@pytest.mark.parametrize("delta", [2.0, 1.5])
def test_a_stribeck_bit_law_of_any_exponent_converges_to_the_exact_engine(delta):
    """Stribeck law ``μ_c + (μ_s − μ_c) exp(−(|ω|/v_s)^δ)`` at the bit (δ = 2 is its default; the contact
    engine took δ = 1 only before), no wellbore friction, open loop 12 kN·m for 12 s with stick-slip.  The
    event-driven reference engine (root finding, rtol 1e-8) is the independent check: the same event sequence,
    events within 0.01 s at h = 0.25 ms, and the mean bit-speed error falling at first order (1 ± 0.25) from
    h = 1 to 0.125 ms, as for the Karnopp law above (backward Euler, weakening lagged one step)."""
    rock = {"law": "stribeck", "R_b": 0.1556, "mu_s": 0.8, "mu_c": 0.5, "v_s": 1.0, "delta": delta, "wob": 100e3}
    ref = simulate(scenario_from_dict(frictionless(12.0, 1e-3, bit_rock=rock)), engine="reference")
    assert len([e for e in ref.events if e.kind == "stick"]) >= 2
    steps = [1e-3, 5e-4, 2.5e-4, 1.25e-4]
    errors = []
    for h in steps:
        res = simulate(scenario_from_dict(frictionless(12.0, h, bit_rock=copy.deepcopy(rock))))
        assert res.meta["engine"] == "contact"
        errors.append(np.mean(np.abs(res.omega_bit - ref.omega_bit)))
        if h <= 2.5e-4:
            assert [e.kind for e in res.events] == [e.kind for e in ref.events]
            assert max(abs(a.t - b.t) for a, b in zip(res.events, ref.events)) < 0.01
    order = np.polyfit(np.log(steps), np.log(errors), 1)[0]
    assert order == pytest.approx(1.0, abs=0.25), (errors, order)
