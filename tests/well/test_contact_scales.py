"""The contact engine at laboratory scale and on a ``[well]`` written in field units.

Laboratory string: a 5 m steel rod (10 mm) over 0.5 m of 40 mm bar, top and bit discs of 1e-2 and 5e-3 kg·m²,
lumped into 30 elements, in a straight 60° "hole" (no mud), Karnopp bit law (50 N on a 20 mm radius).  Its first
elastic mode (free ends) has a period of ~0.098 s, 40-50 times shorter than a field string's, so the contact
engine's default step is scale-aware (``min(1 ms, T_1 / 1000)``): checked against the exact event-driven engine
without wellbore friction, against the independent event-driven solution of ``tests/sim/contact_events.py``
with it (few nodes), and by the torque balance of steady sliding.

Field units: a deviated well written in ft, in, deg, lb/gal, klbf and rpm equals its SI twin to round-off in
``stickslip torque-drag`` (also with ``--units field``) and in a short contact ``simulate``.
"""

from __future__ import annotations

import copy
import json
import math
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from stickslip.api import simulate
from stickslip.cli import main
from stickslip.scenario import load_scenario, scenario_from_dict

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "sim"))
from cases import dumps, scenario  # noqa: E402
from contact_events import simulate_events  # noqa: E402

ROOT = HERE.parents[1]
G = 9.80665
ZERO = {"cased": {"static": 0.0, "kinetic": 0.0}, "open": {"static": 0.0, "kinetic": 0.0}}
WALL = {"cased": {"static": 0.3, "kinetic": 0.25}, "open": {"static": 0.3, "kinetic": 0.25}}
ROD = {"length": 5.0, "od": 0.010}
COLLAR = {"length": 0.5, "od": 0.040}
LAW = {"law": "karnopp", "R_b": 0.02, "mu_s": 0.8, "mu_c": 0.5, "gamma_b": 0.9, "v_f": 1.0, "wob": 50.0}


def lab(friction: dict = WALL, rod_elements: int = 28, collar_elements: int = 2, duration: float = 1.2,
        reference: float | None = 2.0, torque: float = 1.0, **well) -> dict:
    """The laboratory rod in a straight 60° hole (SI), bit on bottom; a stiff PI at ``reference`` or open loop."""
    steel = {"shear_modulus": 79.3e9, "density": 7850.0, "id": 0.0}
    data = {
        "name": "lab-rod",
        "drillstring": {
            "top_drive_inertia": 1.0e-2, "bit_inertia": 5.0e-3,
            "sections": [{"name": "rod", **ROD, **steel, "elements": rod_elements},
                         {"name": "collar", **COLLAR, **steel, "elements": collar_elements}],
            "damping": {"mutual_ratio": 0.02, "top_drive": 1e-3},
        },
        "bit_rock": dict(LAW),
        "well": {"hole_depth": 5.5, "mud_density": 0.0, "element_length": 0.1, "friction": copy.deepcopy(friction),
                 "survey": {"md": [0, 5.5], "inclination": [60, 60], "azimuth": [0, 0]}, **well},
        "simulation": {"duration": duration, "dt_out": 0.001},
    }
    if reference is None:
        data["top_drive"] = {"torque": torque}
    else:
        data["controller"] = {"type": "pi", "reference": reference, "tuning": "stiff"}
    return data


def load(data: dict):
    with warnings.catch_warnings():  # laboratory values are outside the usual oil-field ranges (soft warnings)
        warnings.simplefilter("ignore")
        return scenario_from_dict(data)


def lab_period() -> float:
    """Hand estimate of the first free-free period [s]: two discs on the rod's spring ``G I_p / L``, each disc
    carrying the mass-moment of the bar next to it (collar to the bit, a third of the rod to each end)."""
    ip = lambda d: math.pi * d**4 / 32  # noqa: E731
    k = 79.3e9 * ip(ROD["od"]) / ROD["length"]
    rod = 7850.0 * ip(ROD["od"]) * ROD["length"]
    top = 1.0e-2 + rod / 3
    bottom = 5.0e-3 + 7850.0 * ip(COLLAR["od"]) * COLLAR["length"] + rod / 3
    return 2 * math.pi / math.sqrt(k * (1 / top + 1 / bottom))


def test_default_step_follows_the_fundamental_period_and_stays_1_ms_on_field_strings():
    """Lab: T_1 = 0.0975 s (within 2 % of the two-disc estimate), default step T_1 / 1000 reduced to divide the
    1 ms grid: 1/11 ms.  Field: Well A (T_1 = 4.9 s) and a 3 000 m test string (3.9 s) keep 1 ms."""
    from stickslip.runs.overrides import setup_run
    from stickslip.well.engine import default_step

    string = setup_run(load(lab()), {}).plant.string
    period = 1000 * default_step(string)
    assert period == pytest.approx(lab_period(), rel=0.02)
    assert simulate(load(lab(duration=0.01))).meta["dt_s"] == pytest.approx(1e-3 / 11)
    field = load_scenario(ROOT / "scenarios" / "well-a-offbottom.toml")
    assert default_step(setup_run(field, {}).plant.string) == 1e-3
    assert simulate(scenario_from_dict({**scenario(3000.0, elements=10), "simulation": {"duration": 0.1}})
                    ).meta["dt_s"] == 1e-3


def test_without_wellbore_friction_the_lab_string_converges_to_the_exact_event_driven_engine():
    """Stiff PI at 2 rad/s, 1.2 s, nine stick-slip cycles of the bit (period 0.131 s).  Reference: the event-driven
    engine (events by root finding) with the implicit Radau integrator, rtol 1e-8 (DOP853 needs ~1 min on the
    rod's 2.5e4 rad/s element modes; the two agree to 1e-8 rad/s with the exact modal engine).  The 1 ms field
    default is too coarse here (measured: the bit-event sequence differs, mean error 0.35 rad/s); from 0.5 ms
    the same events, first order (fitted 0.91), and the default step (1/11 ms) within 0.002 s of every event
    (measured 0.0010 s) and 0.06 rad/s mean error (measured 0.039 rad/s, 2 % of the mean speed)."""
    from stickslip.runs.overrides import setup_run
    from stickslip.sim.hybrid import simulate_hybrid

    st = setup_run(load(lab(ZERO)), {})
    ref = simulate_hybrid(st.plant, st.law, st.wob, st.top, st.duration, st.dt_out, st.x0, rtol=1e-8, atol=1e-10,
                          method="Radau")
    assert len([e for e in ref.events if e.kind == "stick"]) >= 8
    steps, errors = [1e-3, 5e-4, 2.5e-4, 1.25e-4], []
    for h in steps:
        res = simulate(load(lab(ZERO, time_step=h)))
        errors.append(np.mean(np.abs(res.omega_bit - ref.omega_bit)))
        if h <= 5e-4:
            assert [e.kind for e in res.events] == [e.kind for e in ref.events]
    assert np.polyfit(np.log(steps), np.log(errors), 1)[0] == pytest.approx(1.0, abs=0.2)
    res = simulate(load(lab(ZERO)))
    assert [e.kind for e in res.events] == [e.kind for e in ref.events]
    assert max(abs(a.t - b.t) for a, b in zip(res.events, ref.events)) < 0.002
    assert np.mean(np.abs(res.omega_bit - ref.omega_bit)) < 0.06


def test_near_the_end_of_stick_slip_the_1_ms_step_loses_the_cycle_the_default_keeps_it():
    """PI at 5 rad/s with wellbore friction: the exact bit (step 0.05 ms) sticks 31 times in 4 s.  The scheme's
    numerical damping ratio pi h / T_1 (0.032 at 1 ms, more than the string's own 0.02) removes the cycle at 1 ms
    (measured: no stick, steady rotation); the default step keeps every cycle (31)."""
    fine = simulate(load(lab(duration=4.0, reference=5.0, time_step=5e-5)))
    sticks = len([e for e in fine.events if e.kind == "stick"])
    assert sticks >= 25
    coarse = simulate(load(lab(duration=4.0, reference=5.0, time_step=1e-3)))
    assert not [e for e in coarse.events if e.kind == "stick"]
    default = simulate(load(lab(duration=4.0, reference=5.0)))
    assert len([e for e in default.events if e.kind == "stick"]) == sticks


def test_with_wellbore_friction_it_agrees_with_the_independent_event_driven_solution():
    """6 nodes (rod in 4 elements, collar in 1), on bottom, open-loop top torque 1, 0, 0.9 N·m switched at 0.4
    and 0.8 s: stick-slip of every rod node and the collar against the wall (46 events, the top drive reversing).
    Against ``simulate_events`` (RK45, rtol 1e-10): the same events per node, first order in h (fitted over
    0.1-0.01 ms); at h = 0.01 ms (T_1 / 10 000) stick/slip times within 0.5 ms (measured 0.21 ms) and node speeds
    within 0.03 rad/s (measured 0.024) — the field acceptance (0.01 s, 0.02 rad/s) with times scaled to a
    string 40x faster."""
    from stickslip.runs.overrides import setup_run
    from stickslip.schedule import Schedule
    from stickslip.sim.contact import simulate_contact, torque_form
    from stickslip.well.engine import wellbore_contact

    sc = load(lab(rod_elements=4, collar_elements=1, reference=None))
    cs, _, on = wellbore_contact(sc, setup_run(sc, {}).plant.string)
    assert on and cs.n == 6
    times, torques, T = [0.0, 0.4, 0.8], [1.0, 0.0, 0.9], 0.9
    form = torque_form(Schedule.steps(times, torques))
    steps, errors = [1e-4, 5e-5, 2.5e-5, 1e-5], []
    ref = events = None
    for h in steps:
        res = simulate_contact(cs, form, T, dt=h, dt_out=1e-3)
        if ref is None:
            ref, events = simulate_events(cs, times, torques, T, res.t)
            assert len([e for e in events if e[2] == "stick" and 0 < e[1] < 5]) >= 12  # the rod nodes stick
        errors.append(np.mean(np.abs(res.omega - ref)))
        a, b = sorted((n, k, t) for t, n, k in res.events), sorted((n, k, t) for t, n, k in events)
        assert [x[:2] for x in a] == [x[:2] for x in b]
    assert np.polyfit(np.log(steps), np.log(errors), 1)[0] == pytest.approx(1.0, abs=0.2)
    assert max(abs(x[2] - y[2]) for x, y in zip(a, b) if x[1] != "reverse") < 5e-4
    assert np.max(np.abs(res.omega - ref)) < 0.03


def test_steady_sliding_top_torque_is_the_wall_torque_plus_bit_plus_damping():
    """Stiff PI at 20 rad/s, static = kinetic on the wall: the mean top torque over the last second equals
    μ g ρ sin 60° Σ A L r (rod and collar, no mud) + μ_c W R_b (the Karnopp weakening is e^-18 at 20 rad/s)
    + d_top ω, within 0.5 % (measured 0.15 %: the PI's residual oscillation; the node sums are exact for a straight
    hole)."""
    equal = {"cased": {"static": 0.25, "kinetic": 0.25}, "open": {"static": 0.25, "kinetic": 0.25}}
    res = simulate(load(lab(equal, duration=3.0, reference=20.0)))
    assert not [e for e in res.events if e.kind == "stick"]
    area = lambda d: math.pi / 4 * d**2  # noqa: E731
    wall = 0.25 * G * 7850.0 * math.sin(math.radians(60)) * sum(
        area(s["od"]) * s["length"] * s["od"] / 2 for s in (ROD, COLLAR))
    bit = LAW["mu_c"] * LAW["wob"] * LAW["R_b"]
    tail = res.t > 2.0
    assert np.mean(res.omega_top[tail]) == pytest.approx(20.0, rel=1e-3)
    assert np.mean(res.torque_top[tail]) == pytest.approx(wall + bit + 1e-3 * 20.0, rel=0.005)
    assert wall > 0.25 * bit  # the wall takes a real share


def test_a_time_step_too_coarse_for_the_string_is_refused_in_one_line(tmp_path, capsys):
    """10 ms (allowed on any field string) leaves 9.8 steps in the lab string's 0.0975 s period (< 20): exit 2."""
    path = tmp_path / "lab.toml"
    path.write_text(dumps(lab(time_step="10 ms")))
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out), "--quiet"]) == 2
    err = [line for line in capsys.readouterr().err.strip().splitlines() if not line.startswith("warning")]
    assert len(err) == 1 and err[0].startswith("error: lab.toml: well.time_step") and "0.01 s" in err[0], err
    assert not out.exists()
    path.write_text(dumps(lab(time_step="4 ms", duration=0.02)))  # 24 steps per period: accepted
    assert main(["simulate", str(path), "--out", str(out), "--quiet"]) == 0


FT, IN, LBF, PPG = 0.3048, 0.0254, 4.4482216152605, 119.826427316897  # m, m, N, kg/m^3 per lb/gal (exact)


def twins() -> tuple[dict, dict]:
    """One deviated well (vertical to 4 000 ft, build to 45° at 6 000 ft, hold to 9 000 ft; 5 in x 4.276 in pipe
    over 600 ft of 6.5 in x 2.8125 in collars; shoe at 3 000 ft; 10.5 lb/gal; 22 klbf; PI at 90 rpm), in SI and
    in field units."""
    md, shoe, pipe, collar = [0.0, 4000.0, 6000.0, 9000.0], 3000.0, 8400.0, 600.0
    steel = {"shear_modulus": 79.3e9, "density": 7850.0}

    def case(field: bool) -> dict:
        length = (lambda x: f"{x} ft") if field else (lambda x: x * FT)
        inch = (lambda x: f"{x} in") if field else (lambda x: x * IN)
        data = scenario(9000 * FT, elements=45)
        data["drillstring"]["sections"] = [
            {"name": "pipe", "length": length(pipe), "od": inch(5.0), "id": inch(4.276), **steel, "elements": 40},
            {"name": "collar", "length": length(collar), "od": inch(6.5), "id": inch(2.8125), **steel, "elements": 5}]
        data["bit_rock"]["wob"] = "22 klbf" if field else 22e3 * LBF
        data["controller"] = {"type": "pi", "reference": "90 rpm" if field else 90 * 2 * math.pi / 60}
        del data["top_drive"]
        data["simulation"] = {"duration": 12.0, "dt_out": 0.01}
        well = data["well"]
        well.update(hole_depth=length(9000.0), shoe_depth=length(shoe), mud_density="10.5 lb/gal" if field else 10.5 * PPG,
                    survey={"md_unit": "ft", "md": md} if field else {"md": [x * FT for x in md]})
        well["survey"].update(inclination=[0, 0, 45, 45], azimuth=[0, 30, 30, 30])
        return data

    return case(False), case(True)


def test_a_well_in_field_units_equals_its_si_twin_in_torque_drag_and_simulate(tmp_path):
    """torque-drag CSV and summary (SI output) to 1e-9 relative; the field-unit CSV (``--units field``) is the SI
    one through the exact factors 1 ft = 0.3048 m, 1 lbf = 4.4482216152605 N; a 12 s contact run (the bit breaks
    away and sticks again) to 1e-9 (measured 1e-12: the unit conversions' round-off)."""
    si, field = twins()
    out = {}
    for name, data in (("si", si), ("field", field)):
        path = tmp_path / f"{name}.toml"
        path.write_text(dumps(data))
        for units in ("si", "field"):
            out[name, units] = tmp_path / f"{name}-{units}"
            assert main(["torque-drag", str(path), "--out", str(out[name, units]), "--units", units]) == 0
    a, b = (pd.read_csv(out[k, "si"] / "torque_drag.csv") for k in ("si", "field"))
    assert list(a.columns) == list(b.columns) and len(a) == len(b)
    np.testing.assert_allclose(b.to_numpy(), a.to_numpy(), rtol=1e-9, atol=1e-9)
    sa, sb = (json.loads((out[k, "si"] / "summary.json").read_text()) for k in ("si", "field"))
    for key, value in sa.items():
        if isinstance(value, float):
            assert sb[key] == pytest.approx(value, rel=1e-9, abs=1e-9), key
    f = pd.read_csv(out["field", "field"] / "torque_drag.csv")
    np.testing.assert_allclose(f["md_ft"] * FT, a["md_m"], rtol=1e-9)  # the CSV holds 10 digits
    np.testing.assert_allclose(f["rotating_on_bottom_torque_kft_lbf"] * 1e3 * LBF * FT, a["rotating_on_bottom_torque_Nm"],
                               rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(f["pick_up_tension_klbf"] * 1e3 * LBF, a["pick_up_tension_N"], rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(f["rotating_on_bottom_normal_lbf_per_ft"] * LBF / FT, a["rotating_on_bottom_normal_N_per_m"],
                               rtol=1e-9, atol=1e-9)
    r_si, r_field = simulate(scenario_from_dict(si)), simulate(scenario_from_dict(field))
    assert r_si.meta["engine"] == r_field.meta["engine"] == "contact" and r_si.meta["nodes"] == 46
    for col in ("omega_top", "omega_bit", "torque_top", "torque_bit"):
        np.testing.assert_allclose(getattr(r_field, col), getattr(r_si, col), rtol=1e-9,
                                   atol=1e-9 * np.max(np.abs(getattr(r_si, col))))
    assert [e.kind for e in r_field.events] == [e.kind for e in r_si.events] and len(r_si.events) >= 2
    np.testing.assert_allclose([e.t for e in r_field.events], [e.t for e in r_si.events], atol=1e-9)
