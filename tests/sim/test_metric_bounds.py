"""Batch metrics that skip interior output points (``sim/modal/metric_bounds.py``).

Two independent checks:

* the bound itself: at random modal states of every interior block, each point computed from the
  tables point by point (numpy, no kernel) lies inside ``v* ± B``, and at the equilibrium of the
  step's forcing ``B`` shrinks to its rounding margin (so blocks can be skipped at all — a wrong
  equilibrium, sign or conjugation leaves an O(1) bound there);
* the batch metrics with the bounds equal those with every point computed (the tables' ``eq_ok``
  switched off) on the paper's closed loop with WOB steps and its open loop with stick-slip, a
  35-element field string written in field units (ft, in, klbf, rpm) with the library's LQR + Kalman
  design and the same string in open loop with stick-slip, and a 30-element laboratory rig (inertias
  1e-2 / 5e-3 kg·m²): maxima, minima, counts and the settling time exactly (the bound only decides
  which points are computed), the SSI's mean to rounding (its second-half sum then comes from suffix
  sums: 1e-12 relative).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

import stickslip
from stickslip.scenario import scenario_from_dict
from stickslip.schedule import Schedule
from stickslip.sim.fast import METRIC_NAMES, prepare_fast
from stickslip.sim.modal.run import batch_runs
from stickslip.sim.modal.constants import BATCH_INFO, NU, TAB_SLIP, TAB_STICK, Tables
from stickslip.sim.modal.metric_bounds import block_bound, without_bounds

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.filterwarnings("ignore::stickslip.ranges.PlausibilityWarning")  # the lab rig's sizes

FIELD_UNITS = """
name = "field-35-{kind}"
[simulation]
duration = "{duration} s"
[drillstring]
top_drive_inertia = "22070 lb*ft^2"
bit_inertia = "1186 lb*ft^2"
[[drillstring.sections]]
name = "pipe"
length = "9843 ft"
od = "5 in"
id = "4.276 in"
shear_modulus = "11.5e6 psi"
density = "490 lb/ft^3"
elements = 30
[[drillstring.sections]]
name = "collar"
length = "656 ft"
od = "6.5 in"
id = "2.8125 in"
shear_modulus = "11.5e6 psi"
density = "490 lb/ft^3"
elements = 5
[drillstring.damping]
local_per_length = 0.1
mutual_ratio = 0.05
top_drive = "425 N*m*s/rad"
bit = "50 N*m*s/rad"
[bit_rock]
preset = "paper"
wob = "21.9 klbf"
{drive}
"""
TRACKING = '[controller]\ntype = "observer-tracking"\nreference = "110 rpm"'
OPEN = '[top_drive]\ntorque = "8850 ft*lbf"'

LAB = """
name = "lab-30"
[simulation]
duration = "20 s"
dt_out = "1 ms"
[drillstring]
top_drive_inertia = "1e-2 kg*m^2"
bit_inertia = "5e-3 kg*m^2"
[[drillstring.sections]]
name = "rod"
length = "5 m"
od = "10 mm"
id = "0 mm"
shear_modulus = "79.3 GPa"
density = "7850 kg/m^3"
elements = 28
[[drillstring.sections]]
name = "bar"
length = "0.5 m"
od = "40 mm"
id = "0 mm"
shear_modulus = "79.3 GPa"
density = "7850 kg/m^3"
elements = 2
[drillstring.damping]
local_per_length = 1e-4
mutual_ratio = 0.02
top_drive = "1e-3 N*m*s/rad"
bit = "1e-3 N*m*s/rad"
[bit_rock]
law = "karnopp"
wob = "40 N"
R_b = "0.02 m"
mu_s = 0.8
mu_c = 0.5
gamma_b = 0.9
v_f = "1 rad/s"
[controller]
type = "observer-tracking"
reference = "15 rad/s"
"""


def _scenario(text: str, tmp_path: Path, name: str):
    path = tmp_path / f"{name}.toml"
    path.write_text(text)
    return stickslip.load_scenario(path)


@pytest.fixture(scope="module")
def cases(tmp_path_factory):
    """(scenario, WOB schedules per run, references per run) of every string tested."""
    tmp = tmp_path_factory.mktemp("bounds")
    paper = stickslip.load_scenario(ROOT / "scenarios" / "paper-closed-loop.toml")
    field = _scenario(FIELD_UNITS.format(kind="tracking", duration=120, drive=TRACKING), tmp, "field-tracking")
    field_open = _scenario(FIELD_UNITS.format(kind="open", duration=60, drive=OPEN), tmp, "field-open")
    lab = _scenario(LAB, tmp, "lab")
    rng = np.random.default_rng(7)
    w = rng.uniform(60e3, 160e3, 12)
    return {
        "paper": (paper, [Schedule.steps([0.0, 50.0], [x, 1.13 * x]) for x in w], list(rng.uniform(4.0, 14.0, 12))),
        "paper-open": (stickslip.load_scenario(ROOT / "scenarios" / "paper-open-loop.toml"),
                       list(rng.uniform(60e3, 160e3, 12)), None),
        "field-35": (field, list(rng.uniform(60e3, 140e3, 6)), list(rng.uniform(6.0, 16.0, 6))),
        "field-35-open": (field_open, list(rng.uniform(80e3, 110e3, 6)), None),
        "lab-30": (lab, list(rng.uniform(20.0, 60.0, 6)), list(rng.uniform(8.0, 25.0, 6))),
    }




def _metrics(model, sc, wobs, refs):
    """Batch metrics and per-run info of one model on one thread."""
    return batch_runs(model, sc.law, wobs, refs, sc.duration, parallel=False, return_info=True)


def _model(sc):
    return prepare_fast(sc.plant(), sc.top_drive(), sc.dt_out)


@pytest.mark.parametrize("name", ["paper", "paper-open", "field-35", "field-35-open", "lab-30"])
def test_bounded_batch_metrics_equal_every_point_computed(cases, name):
    sc, wobs, refs = cases[name]
    model = _model(sc)
    assert model.arrays["eq_ok"][TAB_SLIP].all()  # the slip loops have an equilibrium: blocks can be skipped
    got, info = _metrics(model, sc, wobs, refs)
    want, info_all = _metrics(without_bounds(model), sc, wobs, refs)
    assert np.all(want[:, -1] == 0)
    computed = BATCH_INFO.index("n_points_computed")
    assert np.all(info[:, computed] <= info_all[:, computed])
    # most points are skipped (fewer while the bit sticks and slips)
    assert info[:, computed].sum() < 0.7 * info_all[:, computed].sum()
    ssi = METRIC_NAMES.index("ssi")
    exact = [c for c in range(len(METRIC_NAMES)) if c != ssi]
    np.testing.assert_array_equal(got[:, exact], want[:, exact])
    np.testing.assert_allclose(got[:, ssi], want[:, ssi], rtol=1e-12, atol=1e-14)


def _points(tb, s, c, i0, cnt, xi, r, g):
    """Channel ``c`` at interior points ``i0 … i0 + cnt − 1`` straight from the table (no kernel)."""
    N = xi.shape[0]
    x = np.concatenate([xi.real, xi.imag, [r], g])
    C = tb.Cint[s][:, c, i0: i0 + cnt]
    x[N: 2 * N][tb.im_idx[s] < 0] = 0.0
    x[tb.nr[s]: N] = 0.0
    x[N + tb.nr[s]: 2 * N] = 0.0
    return x @ C


@pytest.mark.parametrize("name", ["paper", "field-35", "lab-30"])
def test_every_interior_point_lies_inside_its_bound(cases, name):
    sc, wobs, refs = cases[name]
    model = _model(sc)
    tb = Tables(*model.arrays["pack"])
    N = model.N
    rng = np.random.default_rng(3)
    s = TAB_SLIP
    nr = int(tb.nr[s])
    r = float(refs[0])
    w0 = wobs[0] if isinstance(wobs[0], float) else wobs[0](0.0)
    g = sc.law.mu_c * w0 * sc.law.R_b * (1.0 + 0.1 * rng.standard_normal(NU))  # friction torques [N·m]
    scale = max(1.0, abs(r))
    for j in range(model.a):
        cnt = (1 << (model.a - j)) - 1
        i0 = int(tb.int_start[j])
        eq = tb.xeq[s, 0] * r + tb.xeq[s, 1] * g.mean()
        for spread in (1.0, 1e-3, 1e-8):
            xi = np.zeros(N, complex)
            xi[:nr] = eq[:nr] + spread * scale * (rng.standard_normal(nr) + 1j * rng.standard_normal(nr))
            xi[:nr][tb.im_idx[s][:nr] < 0] = xi[:nr][tb.im_idx[s][:nr] < 0].real
            gg = g.mean() + spread * (g - g.mean())
            for c in (0, 1):
                v, b = block_bound(tb, s, c, j, i0, xi, r, gg, True)
                pts = _points(tb, s, c, i0, cnt, xi, r, gg)
                assert np.all(np.abs(pts - v) <= b), (j, spread, c, np.max(np.abs(pts - v)) / b)
        # at the equilibrium itself the bound is its rounding margin alone: far below any band or gap
        for c in (0, 1):
            xi = np.zeros(N, complex)
            xi[:nr] = eq[:nr]
            v, b = block_bound(tb, s, c, j, i0, xi, r, np.full(NU, g.mean()), True)
            pts = _points(tb, s, c, i0, cnt, xi, r, np.full(NU, g.mean()))
            assert b <= 1e-9 * max(abs(v), scale), (j, c, b, v)
            assert np.all(np.abs(pts - v) <= b)


def test_loops_without_an_equilibrium_compute_every_point(cases):
    """The paper's stick loop keeps an integrator's zero mode (the top turns while the bit is held):
    no equilibrium, so its blocks are never skipped."""
    model = _model(cases["paper"][0])
    lam = model.arrays["lam"][TAB_STICK, : model.arrays["nr"][TAB_STICK]]
    assert np.abs(lam).min() < 1e-10 * np.abs(lam).max()
    assert not model.arrays["eq_ok"][TAB_STICK].any()


def test_an_open_loops_stick_torque_is_its_input_and_never_computed(cases):
    """Open loop: the top torque is the input itself, constant at every point of a stick step."""
    sc, wobs, _ = cases["paper-open"]
    model = _model(sc)
    assert model.arrays["eq_ok"][TAB_STICK].tolist() == [0, 1]
    C = model.arrays["Cint"][TAB_STICK][:, 1]
    assert np.all(C == 0.0)


def _random_scenario(rng, base: dict):
    """The paper's scenario with every inertia, stiffness and damping scaled by 0.5 … 2, 1–20 pipe
    elements, 40–120 s, dt_out 5–20 ms, closed loop (library LQR + Kalman design) or open loop."""
    d = {k: (dict(v) if isinstance(v, dict) else v) for k, v in base.items()}
    ds = d["drillstring"]
    ds["n_pipe"] = int(rng.choice([1, 3, 8, 20]))
    for key in ("J_r", "J_p", "J_c", "J_b", "k_p", "k_c", "k_b", "c_p", "c_c", "c_b"):
        val, unit = ds[key].split(" ", 1)
        ds[key] = f"{float(val) * rng.uniform(0.5, 2.0)} {unit}"
    d["simulation"] = {"duration": f"{rng.choice([40.0, 80.0, 120.0])} s",
                       "dt_out": str(rng.choice(["0.005 s", "0.01 s", "0.02 s"]))}
    if rng.random() < 0.35:
        d.pop("controller")
        d["top_drive"] = {"torque": f"{rng.uniform(6e3, 16e3)} N*m"}
    else:
        d["controller"] = {"type": "observer-tracking", "reference": f"{rng.uniform(3.0, 16.0)} rad/s"}
    return scenario_from_dict(d)


def test_random_strings_bounded_metrics_equal_every_point_computed():
    """A seeded differential check on 24 random strings, 6 runs each (WOB steps at random times), closed
    and open loop (the same check ran on 9 569 random strings, 57 414 runs, without a difference)."""
    base = tomllib.loads((ROOT / "scenarios" / "paper-closed-loop.toml").read_text())
    rng = np.random.default_rng(2026)
    exact = [c for c in range(len(METRIC_NAMES)) if METRIC_NAMES[c] != "ssi"]
    computed = np.zeros(2)
    for _ in range(24):
        sc = _random_scenario(rng, base)
        model = _model(sc)
        dur = sc.duration
        wobs = [Schedule.steps([0.0, rng.uniform(0.1, 0.9) * dur], [w, w * rng.uniform(0.7, 1.4)])
                if rng.random() < 0.5 else float(w) for w in rng.uniform(50e3, 170e3, 6)]
        refs = None if model.kind != "linear" else list(rng.uniform(3.0, 16.0, 6))
        got, info = _metrics(model, sc, wobs, refs)
        want, info_all = _metrics(without_bounds(model), sc, wobs, refs)
        computed += info[:, -1].sum(), info_all[:, -1].sum()
        np.testing.assert_array_equal(got[:, exact], want[:, exact])
        np.testing.assert_allclose(got[:, METRIC_NAMES.index("ssi")], want[:, METRIC_NAMES.index("ssi")],
                                   rtol=1e-12, atol=1e-14)
    assert computed[0] < 0.6 * computed[1], computed  # the bounds were in play
