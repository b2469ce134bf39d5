"""Off-bottom stick-slip of Well A (Aarsnes & Shor 2018, J. Petrol. Sci. Eng. 163: 712-721) on the contact engine.

Their analytic estimates, computed here independently of the engine from the well path in closed form:

* break-off torque (their eq. 38): ``τ̄ = ∫ μ_s ρ g A r sin θ dx`` (weight-only normal force, eq. 6);
* torque swing (eq. 39): ``2 τ̄ (1 - f_rat)``, from ``τ̄`` (break-off) down to ``τ̄ (2 f_rat - 1)`` (eq. 30, the
  minimum motor torque over the limit cycle);
* period (eq. 40): ``Δφ(0) / ω_TD + t_fp`` with ``Δφ(0) = 2 (1 - f_rat) ∫ τ̄(x) / (G J) dx``, the twist the top
  drive adds between re-stick and break-off, and ``t_fp`` the fundamental period with the top clamped (stiff PI;
  their Fig. 8 gives 4.5 s for their 2 500 m string, the same formula gives 4.42 s there).

Measured on ``scenarios/well-a-offbottom.toml`` (their parameters), second half of 120 s: period (mean spacing of
the bit's slip onsets) 6.93 s against 8.27 s (−16 %), motor-torque swing (max − min) 15.2 kN·m against
10.1 kN·m (+51 %).  The published model itself does the same: its upwind scheme (``upwind_reference.py``,
written from the paper's eqs. 11-24) gives 6.94 s and 15.8 kN·m on this well (converged: ~6.95 s, ~16.5 kN·m).
The cycle is inertia dominated (``Δφ(0)/ω_TD`` = 2.97 s < ``t_fp`` = 5.30 s, their eq. 36): the lower string
releases before the break-off profile is reached and the swing is set by the waves (the bit spins up to
3 ω_TD), not by ``μ_s (1 - f_rat)``.  The issue's 15 % acceptance for this case is therefore not met; the
tests below bound what holds (docs/wells.md).
"""

from __future__ import annotations

import math
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from stickslip.api import simulate
from stickslip.scenario import load_scenario, scenario_from_dict
from stickslip.model.geometry import Section
from stickslip.well.waves import two_section_period

sys.path.insert(0, str(Path(__file__).resolve().parent))
from upwind_reference import upwind_offbottom  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
PATH = ROOT / "scenarios" / "well-a-offbottom.toml"
G = 9.80665


def _estimates() -> dict:
    """τ̄, Δφ(0), t_fp and the eq. 39/40 estimates from the scenario's numbers (closed-form well path)."""
    data = tomllib.loads(PATH.read_text())
    mu = data["well"]["friction"]["open"]["static"]
    f_rat = data["well"]["friction"]["open"]["kinetic"] / mu
    pipe = {"L": 2870.0, "od": 0.146529, "id": 0.123024, "G": 61e9}
    bha = {"L": 230.0, "od": 0.17815, "id": 0.10919, "G": 67e9}
    rho = 7850.0
    for s in (pipe, bha):
        s["A"] = math.pi / 4 * (s["od"] ** 2 - s["id"] ** 2)
        s["J"] = math.pi / 32 * (s["od"] ** 4 - s["id"] ** 4)
    x = np.linspace(0.0, 3100.0, 310_001)
    theta = np.radians(np.interp(x, [0, 1500, 2100, 3100], [0, 0, 60, 60]))  # 3°/30 m build: linear in MD
    in_pipe = x < pipe["L"]
    q = mu * rho * G * np.where(in_pipe, pipe["A"] * pipe["od"] / 2, bha["A"] * bha["od"] / 2) * np.sin(theta)
    dx = x[1] - x[0]
    tau = np.concatenate([np.cumsum(((q[1:] + q[:-1]) / 2 * dx)[::-1])[::-1], [0.0]])  # ∫_x^L q
    gj = np.where(in_pipe, pipe["G"] * pipe["J"], bha["G"] * bha["J"])
    phi_static = float(np.sum((tau / gj)[1:] + (tau / gj)[:-1]) / 2 * dx)
    omega = 2 * math.pi  # 60 rpm
    t_fp = two_section_period(*(Section(name=n, length=s["L"], od=s["od"], id=s["id"], shear_modulus=s["G"],
                                        density=rho, elements=1) for n, s in (("pipe", pipe), ("bha", bha))))
    dphi = 2 * (1 - f_rat) * phi_static
    return {"tau": float(tau[0]), "f_rat": f_rat, "phi": phi_static, "dphi": dphi, "t_fp": t_fp,
            "swing": 2 * tau[0] * (1 - f_rat), "period": dphi / omega + t_fp}


def _cycles(res, t0: float = 60.0) -> dict:
    """Period (bit speed crossing 5 rad/s upwards), top-torque swing and the bit's minimum after ``t0``."""
    t, wb, u = res.t, res.omega_bit, res.torque_top
    up = np.flatnonzero((wb[:-1] < 5.0) & (wb[1:] >= 5.0))
    up = up[t[up] > t0]
    tail = t > t0
    return {"periods": np.diff(t[up]), "swing": float(np.ptp(u[tail])), "bit_min": float(wb[tail].min()),
            "sticks": len([e for e in res.events if e.kind == "stick" and e.t > t0])}


@pytest.fixture(scope="module")
def estimates():
    return _estimates()


@pytest.fixture(scope="module")
def result():
    return simulate(load_scenario(PATH))


def _published_scheme(data: dict, duration: float = 120.0) -> dict:
    """The scenario's string, well, friction, damping and PI start-up run by :func:`upwind_offbottom`."""
    rho = 7850.0
    sections = [{"L": 2870.0, "od": 0.146529, "id": 0.123024, "G": 61e9, "rho": rho},
                {"L": 230.0, "od": 0.17815, "id": 0.10919, "G": 67e9, "rho": rho}]
    per_length = 0.0128  # [N*m*s/rad/m], [drillstring.damping] local_per_length
    rates = [per_length / (rho * math.pi / 32 * (s["od"] ** 4 - s["id"] ** 4)) for s in sections]
    ref = data["controller"]["reference"]
    times = np.array([float(v.split()[0]) for v in ref["t"]])
    speeds = np.array([float(v.split()[0]) for v in ref["value"]]) * 2 * math.pi / 60
    friction = data["well"]["friction"]["open"]
    run = upwind_offbottom(
        sections, lambda x: np.radians(np.interp(x, [0, 1500, 2100, 3110], [0, 0, 60, 60])),
        friction={"mu_s": friction["static"], "f_rat": friction["kinetic"] / friction["static"], "o_thres": 1.5},
        top_drive={"inertia": 2900.0, "kp": data["controller"]["kp"], "ki": data["controller"]["ki"],
                   "setpoint": lambda t: speeds[np.searchsorted(times, t, side="right") - 1]},
        damping_rate=rates, duration=duration)
    return run


def _cycle_numbers(t, omega_bit, torque, t0: float = 60.0) -> tuple[float, float]:
    """Mean spacing of the bit's slip onsets (ω_bit rising through 5 rad/s) and max − min of the motor torque
    after ``t0`` [s]."""
    up = np.flatnonzero((omega_bit[:-1] < 5.0) & (omega_bit[1:] >= 5.0))
    up = up[t[up] > t0]
    return float(np.mean(np.diff(t[up]))), float(np.ptp(torque[t > t0]))


def test_estimates_match_the_numbers_quoted_in_the_docs(estimates):
    """τ̄ 14.40 kN·m (docs: eq. 38), t_fp 5.30 s (two-section closed form), eq. 40: 8.28 s, eq. 39: 10.1 kN·m."""
    assert estimates["tau"] == pytest.approx(14.40e3, rel=0.005)
    assert estimates["t_fp"] == pytest.approx(5.30, rel=0.005)
    assert estimates["period"] == pytest.approx(8.28, rel=0.01)
    assert estimates["swing"] == pytest.approx(10.08e3, rel=0.01)


def test_well_a_off_bottom_sticks_and_slips_along_the_string_near_the_eq_40_period(estimates, result):
    """A regular limit cycle in which the bit sticks every cycle; period within 20 % of eq. 40 (measured 6.93 s,
    −16 %), shorter than it (the string releases before the break-off profile, the paper's own remark after
    eq. 37) and longer than t_fp; torque swing at least the eq. 39 value and below 1.6× it (measured 1.50×)."""
    res = result
    assert res.meta["engine"] == "contact"
    c = _cycles(res)
    assert c["bit_min"] == 0.0 and c["sticks"] >= len(c["periods"])
    period = float(np.mean(c["periods"]))
    assert np.ptp(c["periods"]) < 0.05  # a limit cycle
    assert estimates["t_fp"] < period < estimates["period"]
    assert period == pytest.approx(estimates["period"], rel=0.20)
    assert estimates["swing"] < c["swing"] < 1.6 * estimates["swing"]


def test_the_published_scheme_gives_the_same_cycle_and_misses_eq_39_as_the_engine_does(estimates, result):
    """The off-bottom model of the paper solved by its own method (first-order upwind on Riemann invariants,
    10 m cells at the CFL limit, independent of the contact engine): the same limit cycle.

    Tolerances: period within 2 % (both methods are first order; measured 6.943 s against 6.93 s, 0.2 %;
    the reference moves to 6.97 s at 5 m cells); swing within 8 % (measured 15.8 against 15.2 kN·m, 4 %: the
    implicit Euler step of the engine at h = 1 ms damps the sharpest torque peaks a little; at 5 m cells the
    reference gives 16.0 kN·m).  And the published model's own swing exceeds eq. 39 by more than 40 %
    (measured +57 %) while its period is more than 15 % below eq. 40 (measured −16 %): the 15 % acceptance
    of eqs. 39-40 is not a property of the model these estimates come from, on this well."""
    ref = _published_scheme(tomllib.loads(PATH.read_text()))
    period_ref, swing_ref = _cycle_numbers(ref["t"], ref["omega_bit"], ref["torque"])
    period, swing = _cycle_numbers(result.t, result.omega_bit, result.torque_top)
    assert ref["omega_bit"][ref["t"] > 60].min() < 1e-9  # the bit sticks in the reference too
    assert period == pytest.approx(period_ref, rel=0.02)
    assert swing == pytest.approx(swing_ref, rel=0.08)
    assert swing_ref > 1.4 * estimates["swing"]
    assert period_ref < 0.85 * estimates["period"]


def test_without_the_static_plateau_the_string_never_sticks_whole(estimates):
    """threshold_speed 0 (kinetic friction as soon as a node moves, the prototype's law): the bit never stops
    (measured minimum 1.2 rad/s) and the string rings at its fundamental period (within 5 % of t_fp: measured
    5.1 s) instead of the eq. 40 cycle - the cause of the earlier 5.3 s against 8.3 s."""
    data = tomllib.loads(PATH.read_text())
    data["well"]["friction"]["threshold_speed"] = 0.0
    data["simulation"]["duration"] = 90.0
    res = simulate(scenario_from_dict(data, source=PATH.name, path=PATH))
    t, u = res.t, res.torque_top
    tail = t > 45
    assert res.omega_bit[tail].min() > 0.5
    # period of the top torque: mean spacing of its maxima above its mean
    mid = np.mean(u[tail])
    up = np.flatnonzero((u[:-1] < mid) & (u[1:] >= mid) & tail[:-1])
    assert np.mean(np.diff(t[up])) == pytest.approx(estimates["t_fp"], rel=0.05)
