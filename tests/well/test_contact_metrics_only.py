"""Batch rows of the contact engine record only what the row reads (the top and bit speeds, the top torque),
not every node: the rows stay those of the single ``simulate`` runs, float for float.

The metrics-only run (``stickslip.well.engine.simulate_metrics``) steps the same arithmetic as the full one
(the kernel's recording does not feed back into the state), and its bit events, phases, peaks and reference
column come from the same functions on the same values, so every metric is the same float, not merely close:
the comparisons below are exact (NaN equal to NaN).
"""

from __future__ import annotations

import copy
import math
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

import stickslip
from stickslip.runs import engines
from stickslip.runs.chunks import METRICS, metric_columns, result_metrics
from stickslip.scenario import load_scenario, scenario_from_dict
from stickslip.sim.contact import simulate_contact
from stickslip.well import engine as well_engine

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cases import scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
DEVIATED = ROOT / "scenarios" / "deviated-s-well.toml"
#: Vertical to 600 m, build to 50° by 1 200 m, hold: the soft-string normal force depends on the WOB.
BUILD = {"md": [0, 600, 1200, 2010], "inclination": [0, 0, 50, 50], "azimuth": [0, 0, 0, 0]}


def same(a: float, b: float) -> bool:
    """Equal floats (NaN equal to NaN)."""
    return a == b or (math.isnan(a) and math.isnan(b))


def build_hold(wob, reference) -> dict:
    """2 000 m of drill pipe in 20 elements (21 nodes) in a build-and-hold well, on bottom, a PI with explicit
    gains; ``wob`` and ``reference`` constants or schedules."""
    data = scenario(2000.0, elements=20, survey=copy.deepcopy(BUILD), hole_depth=2000.0)
    del data["top_drive"]
    data["bit_rock"]["wob"] = wob
    data["drillstring"]["damping"] = {"mutual_ratio": 0.2}  # damped enough for the bit to settle in some cases
    data["controller"] = {"type": "pi", "tuning": "explicit", "kp": 3000.0, "ki": 800.0, "reference": reference}
    data["simulation"] = {"duration": 20.0, "dt_out": 0.01}
    return data


def test_kernel_records_the_ends_of_the_same_run():
    """``record="ends"`` on the 301-node deviated string: its two speed columns, the top torque, the events and the
    top-drive states are the full run's own values, exactly."""
    sc = load_scenario(DEVIATED).with_overrides(duration=3.0)
    setup = engines.setup_for(sc, {"wob_N": 110e3}, 0, "contact")
    form = well_engine.check_contact(setup)
    n = setup.contact.n
    assert n == 301
    z0 = np.asarray(setup.top.initial_state(), dtype=float)
    runs = [simulate_contact(setup.contact, form, setup.duration, dt=1e-3, dt_out=setup.dt_out, omega0=setup.x0[:n],
                             z0=z0, friction=setup.friction, record=record) for record in ("all", "ends")]
    full, ends = runs
    assert ends.omega.shape == (full.t.size, 2) and ends.phi is None and full.phi.shape == (full.t.size, n)
    assert np.array_equal(ends.omega, full.omega[:, [0, n - 1]])
    assert np.array_equal(ends.torque_top, full.torque_top) and np.array_equal(ends.z, full.z)
    assert ends.events == full.events and ends.iterations == full.iterations
    assert len(full.events) > 0  # nodes stick and slip: the comparison covers the event logic


def test_deviated_well_rows_equal_single_simulate_runs():
    """The shipped 3 000 m deviated well (300 elements, 301 nodes), 8 s, two WOB cases: the metrics-only batch rows
    equal ``result_metrics`` of ``stickslip.simulate`` with the WOB written into the scenario."""
    sc = load_scenario(DEVIATED).with_overrides(duration=8.0)
    df = stickslip.simulate_batch(sc, {"wob_N": [80e3, 120e3]}, workers=1)
    assert (df["status"] == "ok").all()
    for i, wob in enumerate((80e3, 120e3)):
        data = tomllib.loads(DEVIATED.read_text())
        data["bit_rock"]["wob"] = wob
        data["simulation"] = {"duration": 8.0, "dt_out": sc.dt_out}
        res = stickslip.simulate(scenario_from_dict(data))
        assert res.meta["nodes"] == 301 and res.node_omega.shape[1] == 301
        single = result_metrics(res)
        for key in metric_columns("contact"):
            assert same(df.loc[i, key], single[key]), (wob, key, df.loc[i, key], single[key])
    assert df.loc[0, "torque_top_swing_Nm"] != df.loc[1, "torque_top_swing_Nm"]  # the WOB override acts


def test_build_and_hold_rows_with_schedules_equal_single_runs():
    """21 nodes, 20 s, a WOB step (the node friction switches with it) and a reference step at 12 s (the settling
    time is judged before them): the rows of three cases equal the single runs; the settling time and the stick
    events are defined in some rows, so those metrics are compared too."""
    wob = {"t": [0.0, 12.0], "value": [90e3, 130e3]}
    reference = {"t": [0.0, 12.0], "value": [10.0, 14.0]}
    base = scenario_from_dict(build_hold(wob, reference))
    cases = {"wob_scale": [0.1, 0.6, 1.0], "well_friction_scale": [0.0, 0.5, 1.0]}
    df = stickslip.simulate_batch(base, cases, workers=1)
    assert (df["status"] == "ok").all()
    for i in range(len(df)):
        scale, friction = cases["wob_scale"][i], cases["well_friction_scale"][i]
        data = build_hold({"t": wob["t"], "value": [v * scale for v in wob["value"]]}, reference)
        for place in ("cased", "open"):
            data["well"]["friction"][place] = {k: v * friction for k, v in data["well"]["friction"][place].items()}
        single = result_metrics(stickslip.simulate(scenario_from_dict(data)))
        for key in metric_columns("contact"):
            assert same(df.loc[i, key], single[key]), (i, key, df.loc[i, key], single[key])
    assert np.isfinite(df["settling_time_s"]).any() and (df["n_stick_events"] > 0).any()


def test_batch_rows_take_the_metrics_only_run(monkeypatch):
    """A batch case records two nodes: with the full-recording run disabled the rows still come out (in one
    process), the same as with it; a single run keeps every node."""
    sc = scenario_from_dict(build_hold(100e3, 10.0)).with_overrides(duration=4.0)
    before = stickslip.simulate_batch(sc, {"wob_N": [90e3, 110e3]}, workers=1)
    setup = engines.setup_for(sc, {"wob_N": 90e3}, 0, "contact")
    res = engines.run_metrics(setup, "contact")
    assert res.meta["record"] == "ends" and res.states is None and "torque_bit_Nm" not in res.columns
    assert res.columns["omega_ref_rad_s"].shape == res.t.shape

    def refuse(_setup):
        raise AssertionError("a batch row recorded every node")

    monkeypatch.setattr(well_engine, "simulate_setup", refuse)
    after = stickslip.simulate_batch(sc, {"wob_N": [90e3, 110e3]}, workers=1)
    assert (after["status"] == "ok").all()
    for key in METRICS:
        assert all(same(a, b) for a, b in zip(before[key], after[key])), key


def test_swing_is_computed_only_for_contact_rows():
    """``result_metrics`` keeps the top-torque swing on the contact engine only (what ``metric_columns`` lists)."""
    paper = load_scenario(ROOT / "scenarios" / "paper-closed-loop.toml")
    fast = stickslip.simulate(paper, engine="fast", duration=4.0)
    assert set(result_metrics(fast)) == set(metric_columns("fast"))
    well = stickslip.simulate(scenario_from_dict(build_hold(100e3, 10.0)), duration=2.0)
    row = result_metrics(well)
    assert set(row) == set(metric_columns("contact"))
    half = well.torque_top[well.t >= 1.0]
    assert row["torque_top_swing_Nm"] == pytest.approx(half.max() - half.min(), rel=1e-15)
    assert set(result_metrics(well, "fast")) == set(METRICS)
