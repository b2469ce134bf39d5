"""WOB and reference-speed schedules and the realistic top drive (``[actuator]``) on the contact engine.

Without wellbore friction the contact engine solves the hybrid system of the other engines, so the exact
event-driven engine (a WOB schedule) and the compiled Runge–Kutta engine (a sampled, delayed, noisy,
limited, lagging top drive) are its independent references; with friction, the closed-form torque of a
straight inclined hole.
"""

from __future__ import annotations

import copy
import sys
from pathlib import Path

import numpy as np
import pytest

import stickslip
from stickslip.cli import main
from stickslip.scenario import scenario_from_dict
from stickslip.well.engine import time_step

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cases import DP, dumps, pipe_weight, scenario  # noqa: E402

ZERO = {"cased": {"static": 0.0, "kinetic": 0.0}, "open": {"static": 0.0, "kinetic": 0.0}}
STEPS = [1e-3, 5e-4, 2.5e-4, 1.25e-4]
ACTUATOR = {"sample_time": 0.01, "delay": 0.02, "noise_std": 0.05, "torque_limit": 30e3, "rate_limit": 50e3,
            "motor_tau": 0.05}


def frictionless(h: float, duration: float = 20.0) -> dict:
    """3 000 m of drill pipe in 10 elements, vertical, no wellbore friction; open loop 12 kN·m; WOB 100 kN
    stepping to 120 kN at 8 s (paper law): stick-slip of the bit before and after the step."""
    data = scenario(3000.0, elements=10, friction=copy.deepcopy(ZERO), time_step=h)
    data["simulation"] = {"duration": duration, "dt_out": 0.01}
    data["bit_rock"]["wob"] = {"t": [0.0, 8.0], "value": [100e3, 120e3]}
    data["top_drive"] = {"torque": 12e3}
    return data


def _event_gap(a, b) -> float:
    assert [e.kind for e in a.events] == [e.kind for e in b.events]
    return max(abs(x.t - y.t) for x, y in zip(a.events, b.events))


def test_a_wob_step_converges_to_the_exact_hybrid_engine_at_first_order():
    """Mean bit-speed error against the event-driven reference engine (rtol 1e-8) for h = 1 … 0.125 ms:
    fitted order 1 ± 0.2 (measured 0.96: 0.37, 0.19, 0.10, 0.051 rad/s), against 3.3 rad/s between the run and one
    without the step; the same bit events from h = 0.5 ms, within 0.015 s at 0.25 ms (measured 0.012 s)
    and 0.01 s at 0.125 ms (measured 0.0052 s)."""
    ref = stickslip.simulate(scenario_from_dict(frictionless(1e-3)), engine="reference")
    flat = frictionless(1e-3)
    flat["bit_rock"]["wob"] = 100e3
    const = stickslip.simulate(scenario_from_dict(flat), engine="reference")
    errors = []
    for h in STEPS:
        res = stickslip.simulate(scenario_from_dict(frictionless(h)))
        assert res.meta["engine"] == "contact"
        errors.append(np.mean(np.abs(res.omega_bit - ref.omega_bit)))
        np.testing.assert_array_equal(res.column("wob_N"), ref.column("wob_N"))
        if h <= 2.5e-4:
            assert _event_gap(res, ref) < (0.015 if h > 1.25e-4 else 0.01)
    assert np.polyfit(np.log(STEPS), np.log(errors), 1)[0] == pytest.approx(1.0, abs=0.2)
    assert np.mean(np.abs(const.omega_bit - ref.omega_bit)) > 20 * errors[-1]


def test_reference_and_wob_schedules_in_closed_loop_agree_with_the_exact_modal_engine():
    """A PI at 8 rad/s stepping to 12 rad/s at 6 s, WOB 100 → 120 kN at 8 s, h = 0.25 ms, against the exact
    modal engine: the same bit events within 0.03 s and top speed within 0.1 rad/s (first order in h)."""
    data = frictionless(2.5e-4, duration=16.0)
    del data["top_drive"]
    data["controller"] = {"type": "pi", "reference": {"t": [0.0, 6.0], "value": [8.0, 12.0]}}
    sc = scenario_from_dict(data)
    res, fast = stickslip.simulate(sc), stickslip.simulate(sc, engine="fast")
    assert res.meta["engine"] == "contact" and len(fast.events) >= 2
    assert _event_gap(res, fast) < 0.03
    assert np.max(np.abs(res.omega_top - fast.omega_top)) < 0.1
    np.testing.assert_array_equal(res.column("omega_ref_rad_s"), fast.column("omega_ref_rad_s"))


def test_a_wob_step_in_an_inclined_hole_adds_the_bit_torque_of_the_new_wob():
    """Straight 50° hole (normal force w_b sin θ per metre, independent of the tension), bit on bottom with a
    Karnopp law without velocity weakening (μ_s = μ_c: steady sliding), 5 % mutual damping (no torque in
    steady rotation), stiff PI at 10 rad/s, WOB 80 → 140 kN at 20 s.  Mean top torque over the last 5 s
    before and after the step: the rotating wellbore torque μ w_b L sin θ r plus μ_c W R_b of the WOB then
    held (within 1 %; measured 0.1 %)."""
    data = scenario(2000.0, elements=40, survey={"md": [0, 2010], "inclination": [50, 50], "azimuth": [0, 0]},
                    hole_depth=2000.0, friction={"cased": {"static": 0.25, "kinetic": 0.25},
                                                 "open": {"static": 0.25, "kinetic": 0.25}})
    del data["top_drive"]
    data["bit_rock"] = {"law": "karnopp", "R_b": 0.1, "mu_s": 0.5, "mu_c": 0.5, "gamma_b": 0.9, "v_f": 1.0,
                        "wob": {"t": [0.0, 20.0], "value": [80e3, 140e3]}}
    data["drillstring"]["damping"] = {"mutual_ratio": 0.05}
    data["controller"] = {"type": "pi", "reference": 10.0, "tuning": "stiff"}
    data["simulation"] = {"duration": 40.0, "dt_out": 0.01}
    res = stickslip.simulate(scenario_from_dict(data))
    wellbore = 0.25 * pipe_weight() * 2000.0 * np.sin(np.radians(50)) * DP["od"] / 2
    for (t0, t1), wob in (((15, 20), 80e3), ((35, 40), 140e3)):
        window = (res.t > t0) & (res.t < t1)
        assert np.min(res.omega_bit[window]) > 0  # sliding
        assert np.mean(res.torque_top[window]) == pytest.approx(wellbore + 0.5 * wob * 0.1, rel=0.01)
        assert np.mean(res.torque_bit[window]) == pytest.approx(0.5 * wob * 0.1, rel=1e-9)


def _sampled(h: float) -> dict:
    data = frictionless(h)
    del data["top_drive"]
    data["bit_rock"]["wob"] = 100e3
    data["controller"] = {"type": "pi", "reference": 10.0}
    data["actuator"] = dict(ACTUATOR)
    return data


def test_the_realistic_top_drive_agrees_with_the_runge_kutta_engine_at_first_order():
    """PI sampled at 100 Hz with a 20 ms delay, 0.05 rad/s sensor noise (the same seeded draws), torque and
    rate limits and a 50 ms motor lag, 20 s of bit stick-slip, against the compiled Runge–Kutta engine
    (rtol 1e-10): mean bit-speed error of fitted order 1 ± 0.2 in h (measured 0.88: 0.30, 0.17, 0.092,
    0.048 rad/s);
    at h = 0.25 ms the same bit events within 0.01 s (measured 0.0070 s), the top speed and the measured
    (noisy, delayed) speed within 0.05 rad/s (measured 0.032) and the top torque within 1 % of its peak
    (measured 0.42 %)."""
    fast = stickslip.simulate(scenario_from_dict(_sampled(1e-3)), engine="fast")
    errors = []
    for h in STEPS:
        res = stickslip.simulate(scenario_from_dict(_sampled(h)))
        assert res.meta["engine"] == "contact" and res.meta["dt_s"] == pytest.approx(h)
        errors.append(np.mean(np.abs(res.omega_bit - fast.omega_bit)))
        if h == 2.5e-4:
            assert _event_gap(res, fast) < 0.01 and len(fast.events) >= 4
            assert np.max(np.abs(res.omega_top - fast.omega_top)) < 0.05
            meas = res.column("omega_top_meas_rad_s") - fast.column("omega_top_meas_rad_s")
            assert np.max(np.abs(meas)) < 0.05
            assert np.max(np.abs(res.torque_top - fast.torque_top)) < 0.01 * np.max(np.abs(fast.torque_top))
            assert np.max(np.abs(res.torque_top)) <= ACTUATOR["torque_limit"]
    assert np.polyfit(np.log(STEPS), np.log(errors), 1)[0] == pytest.approx(1.0, abs=0.2)


def test_the_time_step_divides_the_sample_time_and_the_grid():
    """The largest step <= the limit that divides both the grid and the sample time (their gcd g / ceil)."""
    assert time_step(0.01, 1e-3) == pytest.approx(1e-3)
    assert time_step(0.01, 1e-3, 0.0025) == pytest.approx(0.0025 / 3)  # g = 2.5 ms: 3 steps per sample
    assert time_step(0.01, 1e-3, 0.003) == pytest.approx(1e-3)  # g = 1 ms
    assert time_step(0.01, 3e-4, 0.004) == pytest.approx(0.002 / 7)  # g = 2 ms


def test_a_sample_time_without_a_common_step_is_refused_in_one_line(tmp_path, capsys):
    data = _sampled(1e-3)
    data["simulation"]["duration"] = 1.0
    data["actuator"] = {"sample_time": 0.0123457}
    path = tmp_path / "bad.toml"
    path.write_text(dumps(data))
    out = tmp_path / "out"
    assert main(["simulate", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "actuator.sample_time" in err[0] and "0.0123457" in err[0], err
    assert not out.exists()


def test_a_batch_with_delay_and_noise_overrides_runs_the_sampled_top_drive():
    """``delay_s`` / ``noise_rad_s`` put the controller behind a sampled top drive on the contact engine too:
    the rows are single runs with that [actuator] (seed + run index, as on the other engines)."""
    from stickslip.runs.chunks import METRICS, result_metrics

    data = _sampled(1e-3)
    data["simulation"]["duration"] = 6.0
    del data["actuator"]
    sc = scenario_from_dict(data)
    df = stickslip.simulate_batch(sc, {"delay_s": [0.0, 0.03], "noise_rad_s": [0.0, 0.1]}, workers=1)
    assert (df["status"] == "ok").all()
    one = copy.deepcopy(data)
    one["actuator"] = {"sample_time": 0.01, "delay": 0.03, "noise_std": 0.1, "seed": 1}
    single = result_metrics(stickslip.simulate(scenario_from_dict(one)))
    for key in METRICS:
        assert df.loc[1, key] == pytest.approx(single[key], rel=1e-12, nan_ok=True), key
    assert df.loc[1, "peak_bit_rad_s"] != df.loc[0, "peak_bit_rad_s"]


def test_an_initial_twist_is_released_as_on_the_exact_hybrid_engine():
    """A string at rest wound up by 1.2 rad over its length (uniform twist per element), open loop 12 kN·m,
    no wellbore friction: the contact engine at h = 0.25 ms follows the event-driven engine: the same bit
    events within 0.01 s (measured 0.0031 s), mean bit-speed error below 0.05 rad/s (measured 0.014), where
    the run from relaxed springs differs from it by 0.19 rad/s."""
    from dataclasses import replace

    from stickslip.runs.engines import run
    from stickslip.runs.overrides import setup_run
    from stickslip.well.engine import contact_setup

    sc = scenario_from_dict(frictionless(2.5e-4, duration=10.0))
    setup = setup_run(sc, {})
    n = setup.plant.string.n
    x0 = np.zeros(2 * n - 1)
    x0[n:] = 1.2 / (n - 1)
    setup = replace(setup, x0=x0)
    ref = run(setup, "reference")
    res = run(contact_setup(sc, setup), "contact")
    relaxed = run(replace(setup, x0=np.zeros(2 * n - 1)), "reference")
    assert _event_gap(res, ref) < 0.01 and len(ref.events) >= 2
    assert np.mean(np.abs(res.omega_bit - ref.omega_bit)) < 0.05
    assert np.mean(np.abs(relaxed.omega_bit - ref.omega_bit)) > 0.15


@pytest.mark.parametrize("ctrl, act", [
    ({"type": "smc", "reference": 10.0}, {"sample_time": 0.005, "torque_limit": 40e3, "motor_tau": 0.02}),
    ({"type": "observer-tracking", "reference": 10.0}, {"torque_limit": 25e3, "motor_tau": 0.05}),
], ids=["smc-sampled-200Hz", "observer-continuous-limited"])
def test_other_laws_behind_a_realistic_top_drive_agree_with_the_runge_kutta_engine(ctrl, act):
    """Sliding mode sampled at 200 Hz, and the observer tracking law (whose observer sees the limited torque)
    unsampled behind a torque limit and a motor lag, 20 s at h = 0.25 ms, no wellbore friction, against the
    compiled Runge–Kutta engine: the same bit events, top speed within 0.05 rad/s (measured 0.029 / 0.033)
    and top torque within 2 % of its peak (measured 1.1 % / 1.2 %)."""
    data = _sampled(2.5e-4)
    data["controller"], data["actuator"] = dict(ctrl), dict(act)
    sc = scenario_from_dict(data)
    res, fast = stickslip.simulate(sc), stickslip.simulate(sc, engine="fast")
    assert res.meta["engine"] == "contact" and len(fast.events) >= 4
    assert [e.kind for e in res.events] == [e.kind for e in fast.events]
    assert np.max(np.abs(res.omega_top - fast.omega_top)) < 0.05
    assert np.max(np.abs(res.torque_top - fast.torque_top)) < 0.02 * np.max(np.abs(fast.torque_top))
