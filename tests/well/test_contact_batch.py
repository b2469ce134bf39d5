"""Batches, sweeps, maps and robustness studies on strings in a real well: every run on the contact engine.

The rows of a batch must be those of single ``simulate`` runs of the same cases written into the scenario
itself (WOB, reference speed, friction factors, stiffness), whatever the executor; a failing case is a row
with its status; sweeps, maps and robustness studies take the contact engine by default for a ``[well]``.
"""

from __future__ import annotations

import copy
import json
import sys
from pathlib import Path

import numpy as np
import pytest

import stickslip
from stickslip.cli import main
from stickslip.errors import StickslipInputError
from stickslip.runs.chunks import METRICS, metric_columns, result_metrics
from stickslip.scenario import load_scenario, scenario_from_dict
from stickslip.study import read_results

sys.path.insert(0, str(Path(__file__).resolve().parent))
from cases import dumps, scenario  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
#: A build section: the soft-string normal force depends on the tension there, so on the WOB.
BUILD = {"md": [0, 600, 1200, 2010], "inclination": [0, 0, 50, 50], "azimuth": [0, 0, 0, 0]}


def small_well(elements: int = 20, duration: float = 12.0, **changes) -> dict:
    """2 000 m of drill pipe in ``elements`` elements in a vertical-build-hold well, on bottom (paper law),
    a PI with explicit gains (its design does not depend on the string, so scaled strings share it)."""
    data = scenario(2000.0, elements=elements, survey=copy.deepcopy(BUILD), hole_depth=2000.0)
    del data["top_drive"]
    data["controller"] = {"type": "pi", "tuning": "explicit", "kp": 3000.0, "ki": 800.0, "reference": 10.0}
    data["simulation"] = {"duration": duration, "dt_out": 0.01}
    data.update(changes)
    return data


def case_data(base: dict, wob: float, omega: float, friction: float, stiffness: float) -> dict:
    """The case written into the scenario itself: WOB, reference, friction factors, shear modulus."""
    data = copy.deepcopy(base)
    data["bit_rock"]["wob"] = wob
    data["controller"]["reference"] = omega
    for place in ("cased", "open"):
        data["well"]["friction"][place] = {k: v * friction for k, v in data["well"]["friction"][place].items()}
    for sec in data["drillstring"]["sections"]:
        sec["shear_modulus"] *= stiffness
    return data


CASES = {"wob_N": [80e3, 100e3, 120e3, 100e3], "omega_ref_rad_s": [6.0, 10.0, 14.0, 8.0],
         "well_friction_scale": [0.5, 1.0, 1.5, 0.0], "stiffness_scale": [1.0, 0.8, 1.25, 1.0]}


@pytest.fixture(scope="module")
def batch_rows():
    sc = scenario_from_dict(small_well())
    return sc, stickslip.simulate_batch(sc, CASES, workers=2, chunk_size=2)


def test_batch_rows_equal_single_simulate_runs_of_the_same_cases(batch_rows):
    """Each row (2 worker processes, 2 rows per chunk) equals ``result_metrics`` of ``stickslip.simulate`` on
    the scenario with the case written in: the same arithmetic up to the rounding of G·s against k·s,
    hence rel 1e-9.  The rows differ from each other (the overrides act) and the bit sticks in some."""
    _, df = batch_rows
    assert (df["status"] == "ok").all() and (df["status_code"] == 0).all()
    base = small_well()
    for i in range(len(df)):
        args = [CASES[k][i] for k in ("wob_N", "omega_ref_rad_s", "well_friction_scale", "stiffness_scale")]
        res = stickslip.simulate(scenario_from_dict(case_data(base, *args)))
        assert res.meta["engine"] == "contact"
        single = result_metrics(res)
        for key in metric_columns("contact"):  # the metrics of every engine and the top-torque swing
            assert df.loc[i, key] == pytest.approx(single[key], rel=1e-9, abs=1e-9, nan_ok=True), (i, key)
        half = res.torque_top[res.t >= 6.0]
        assert df.loc[i, "torque_top_swing_Nm"] == pytest.approx(half.max() - half.min(), rel=1e-9)
    assert df["peak_torque_top_Nm"].nunique() == len(df)
    assert df["n_stick_events"].max() > 0


def test_the_batch_is_not_the_bit_only_string(batch_rows):
    """Without wellbore friction (``well_friction_scale = 0``, row 3) the contact batch agrees with the bit-only
    engines on the same chain; with it (row 1, same WOB) the surface torque is higher: the wellbore carries
    torque, so the engine cannot have been the bit-only one."""
    sc, df = batch_rows
    fast = stickslip.simulate_batch(sc, {"wob_N": [100e3], "omega_ref_rad_s": [8.0]}, engine="fast")
    assert "torque_top_swing_Nm" not in fast.columns and list(df.columns[-3:]) == ["torque_top_swing_Nm", "status",
                                                                                  "status_code"]
    # first order in h = 1 ms against the exact modal engine: peak top torque within 2 %
    assert df.loc[3, "peak_torque_top_Nm"] == pytest.approx(fast.loc[0, "peak_torque_top_Nm"], rel=0.02)
    assert df.loc[1, "peak_torque_top_Nm"] > 1.2 * df.loc[3, "peak_torque_top_Nm"]


def test_a_failing_case_is_a_row_and_the_others_are_unaffected():
    """Row 1 asks for μ_c > μ_s (a law the run cannot build): its row says so, rows 0 and 2 are the rows of
    the same cases in a batch without it."""
    sc = scenario_from_dict(small_well(duration=4.0))
    good = stickslip.simulate_batch(sc, {"mu_coulomb": [0.5, 0.6]}, workers=1)
    mixed = stickslip.simulate_batch(sc, {"mu_coulomb": [0.5, 0.95, 0.6]}, workers=1)
    assert mixed.loc[1, "status"].startswith("error:") and "mu_c" in mixed.loc[1, "status"]
    assert mixed.loc[1, "status_code"] == -1 and np.isnan(mixed.loc[1, "ssi"])
    for a, b in ((0, 0), (2, 1)):
        for key in METRICS:
            assert mixed.loc[a, key] == pytest.approx(good.loc[b, key], rel=1e-12, nan_ok=True)


def test_engine_choice_and_refusals():
    sc = scenario_from_dict(small_well(duration=2.0))
    with pytest.raises(StickslipInputError, match="overrides.well_friction_scale"):
        stickslip.simulate_batch(sc, {"well_friction_scale": [1.0]}, engine="fast")
    paper = load_scenario(ROOT / "scenarios" / "paper-closed-loop.toml")
    with pytest.raises(StickslipInputError, match="engine"):
        stickslip.simulate_batch(paper, {"wob_N": [1e5]}, engine="contact")
    with pytest.raises(StickslipInputError, match="overrides.well_friction_scale"):
        stickslip.simulate_batch(paper, {"well_friction_scale": [1.0]})
    assert stickslip.simulate_batch(sc, {"wob_N": [1e5]}, timeseries=True).loc[0, "timeseries"]["t_s"][-1] == 2.0
    # 10 000 s on the 10 ms grid x 21 nodes > 2e7 recorded node values: refused before any run starts
    with pytest.raises(StickslipInputError, match="simulation.dt_out"):
        stickslip.simulate_batch(sc.with_overrides(duration=10_000.0), {"wob_N": [1e5, 2e5]})


def _scenario_file(tmp_path: Path, data: dict, name: str = "well.toml") -> Path:
    path = tmp_path / name
    path.write_text(dumps(data))
    return path


def test_sweep_on_a_well_runs_on_the_contact_engine_and_resumes(tmp_path):
    """A grid sweep (no ``engine`` key) of a [well] scenario: manifest engine "contact", the rows of the
    batch; removing a finished part and re-running re-runs that chunk only, to the same rows."""
    scen = _scenario_file(tmp_path, small_well(duration=6.0))
    sweep = tmp_path / "sweep.toml"
    sweep.write_text(f'scenario = "{scen}"\nchunk_size = 2\n[grid]\nwob_N = [80e3, 120e3]\n'
                     'well_friction_scale = [0.5, 1.0]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "2", "--quiet"]) == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["engine"] == "contact" and manifest["complete"]
    rows = read_results(out).to_pandas()
    batch = stickslip.simulate_batch(load_scenario(scen), {k: rows[k].to_numpy() for k in ("wob_N", "well_friction_scale")},
                                     workers=1)
    for key in METRICS:
        np.testing.assert_allclose(rows[key].to_numpy(float), batch[key].to_numpy(float), rtol=1e-12)
    parts = sorted((out / "results").glob("part-*.parquet"))
    kept = parts[0].stat().st_mtime_ns
    parts[1].unlink()
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    assert parts[0].stat().st_mtime_ns == kept
    assert read_results(out).to_pandas().equals(rows)


def test_sweep_refuses_the_contact_engine_without_a_well(tmp_path, capsys):
    sweep = tmp_path / "bad.toml"
    sweep.write_text(f'scenario = "{ROOT / "scenarios" / "paper-open-loop.toml"}"\nengine = "contact"\n'
                     '[grid]\nwob_N = [1e5]\n')
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "engine" in err[0] and "contact" in err[0], err
    assert not out.exists()


def test_map_on_a_well_scenario(tmp_path):
    """A 2 x 2 WOB x reference-speed map of a [well] scenario beside a bit-only scenario: the well's panel
    runs on the contact engine (its grid points are single ``simulate`` runs), the other on the fast one."""
    scen = _scenario_file(tmp_path, small_well(duration=8.0))
    path = tmp_path / "map.toml"
    path.write_text(f'scenarios = ["{scen}", "{ROOT / "scenarios" / "pi-stiff.toml"}"]\nduration = "8 s"\n'
                    '[x]\nname = "wob_N"\nrange = { start = "80 kN", stop = "120 kN", num = 2 }\n'
                    '[y]\nname = "omega_ref_rad_s"\nrange = { start = 6, stop = 12, num = 2 }\n')
    out = tmp_path / "map"
    assert main(["map", str(path), "--out", str(out), "--quiet", "--workers", "2"]) == 0
    assert (out / "map.png").exists()
    import pandas as pd

    df = pd.read_parquet(out / "map.parquet")
    well = df[df["scenario"] == "well-case"]
    assert (well["engine"] == "contact").all() and (df[df["scenario"] != "well-case"]["engine"] == "fast").all()
    assert len(well) == 4 and (well["status"] == "ok").all()
    row = well[(well["wob_N"] == 120e3) & (well["omega_ref_rad_s"] == 6.0)].iloc[0]
    single = result_metrics(stickslip.simulate(scenario_from_dict(case_data(small_well(duration=8.0), 120e3, 6.0,
                                                                            1.0, 1.0))))
    for key in METRICS:
        assert row[key] == pytest.approx(single[key], rel=1e-12, nan_ok=True), key


def test_robustness_study_on_a_well(tmp_path):
    """Two controllers on the same [well] string against uncertain WOB and wellbore friction: every case on
    the contact engine, a status per case."""
    a = _scenario_file(tmp_path, small_well(duration=8.0), "pi.toml")
    soft = small_well(duration=8.0)
    soft["controller"] = {"type": "soft-pi", "reference": 10.0}
    soft["name"] = "well-soft-pi"
    b = _scenario_file(tmp_path, soft, "soft.toml")
    path = tmp_path / "study.toml"
    path.write_text(f'controllers = ["{a}", "{b}"]\nn = 3\nseed = 2\n[uncertain]\n'
                    'wob_N = { dist = "uniform", low = "80 kN", high = "120 kN" }\n'
                    'well_friction_scale = { dist = "uniform", low = 0.7, high = 1.3 }\n')
    out = tmp_path / "rob"
    assert main(["robustness", str(path), "--out", str(out), "--quiet"]) == 0
    import pandas as pd

    df = pd.read_parquet(out / "robustness.parquet")
    assert len(df) == 6 and (df["engine"] == "contact").all() and (df["status"] == "ok").all()
    assert sorted(df["controller"].unique()) == ["well-case", "well-soft-pi"]
    assert df.groupby("controller")["peak_bit_rad_s"].nunique().min() == 3


def test_refined_deviated_string_batch_equals_single_runs():
    """The shipped 3 000 m deviated well (300 elements, 301 nodes, stiff PI), 6 s, two WOB cases: the rows are
    the single runs of those cases (same code path: equal to the last digit)."""
    sc = load_scenario(ROOT / "scenarios" / "deviated-s-well.toml").with_overrides(duration=6.0)
    assert sc.simulated_string().n == 301
    df = stickslip.simulate_batch(sc, {"wob_N": [80e3, 120e3]}, workers=2, chunk_size=1)
    assert (df["status"] == "ok").all()
    ends = []
    for i, w in enumerate((80e3, 120e3)):
        data = {**_raw(ROOT / "scenarios" / "deviated-s-well.toml", w), "simulation": {"duration": 6.0, "dt_out": sc.dt_out}}
        res = stickslip.simulate(scenario_from_dict(data))
        assert res.meta["nodes"] == 301
        single = result_metrics(res)
        for key in METRICS:
            assert df.loc[i, key] == pytest.approx(single[key], rel=1e-12, nan_ok=True), (w, key)
        ends.append(res.torque_bit[-1])
    assert ends[1] > ends[0]  # the WOB override reached the bit


def _raw(path: Path, wob: float) -> dict:
    import tomllib

    data = tomllib.loads(path.read_text())
    data["bit_rock"]["wob"] = wob
    return data


def test_dask_rows_of_a_well_batch_are_the_local_rows():
    pytest.importorskip("dask.distributed")
    sc = scenario_from_dict(small_well(duration=4.0))
    ov = {"wob_N": [80e3, 100e3, 120e3, 90e3], "well_friction_scale": [0.5, 1.0, 1.5, 1.2]}
    local = stickslip.simulate_batch(sc, ov, workers=2, chunk_size=2)
    dask = stickslip.simulate_batch(sc, ov, executor="dask", chunk_size=2)
    assert local.equals(dask) and (local["status"] == "ok").all()
