"""Acceptance on logs made outside the project's engines (``outsider.py``).

The logs come from an independent, hand-written event-driven simulation of
the paper's 4-DOF string (scipy ``solve_ivp`` with stick/slip events), with
conditions drawn at random: friction mismatch of 5–30 % on μ_s, μ_c, γ_b,
top torque constant / with steps / with ramps inside the band of sustained
stick–slip, WOB 80–120 kN with steps, start at rest, mid-cycle or from steady
rotation, a start time other than 0, a logger clock of 99.9–100.05 Hz with
time-stamp jitter, a noise stream per channel (≈ 0.05 rad/s, 50 N·m, 500 N)
and a torque-sensor offset.  Each log goes through the command line
(``stickslip estimate LOG --model scenarios/paper-open-loop.toml``) with the
default estimator, and is scored against the simulation's truth after its
first 20 s: RMS bit-speed error ≤ 0.6 rad/s and stick classification ≥ 93 %.
"""

from pathlib import Path

import numpy as np
import pytest

import outsider
from stickslip.cli import main

ROOT = Path(__file__).resolve().parents[2]
SCENARIO = ROOT / "scenarios" / "paper-open-loop.toml"
RMS_LIMIT = 0.6  # [rad/s]
ACCURACY_LIMIT = 0.93  # [-]

#: Seeds of :func:`outsider.outsider_log`, with what each draw looks like.
SEEDS = {
    20024: "rotating start at 2.6 rad/s, torque steps, WOB step 114 -> 104 kN, mu_s +20 %, mu_c -10 %, gamma_b -29 %, "
           "99.9 Hz, t0 427 s, torque offset +72 N*m",
    34: "rotating start at 2.5 rad/s, 13.2 kN*m with steps, mu_s +27 %, mu_c +17 %, gamma_b -27 %, 0.5 ms jitter",
    53: "200 s from mid-cycle, WOB 120 kN, mu_s +22 %, mu_c -25 %, gamma_b +8 %, torque offset -84 N*m",
    14: "mid-cycle start, torque ramps, mu_s +19 %, mu_c -21 %, 100.05 Hz, t0 1501 s, torque offset -69 N*m",
    8: "from rest, 7.4 kN*m at WOB 84 kN, mu_s -14 %, mu_c -16 %, gamma_b +27 %, t0 977 s, 0.5 ms jitter",
}


@pytest.fixture(scope="module")
def recordings():
    return {seed: outsider.outsider_log(seed) for seed in SEEDS}


def _estimate(csv: Path, out: Path) -> dict[str, np.ndarray]:
    assert main(["estimate", str(csv), "--model", str(SCENARIO), "--out", str(out)]) == 0
    data = np.genfromtxt(out / "estimate.csv", delimiter=",", names=True)
    return {name: data[name] for name in data.dtype.names}


def test_hand_written_model_matches_the_projects_plant():
    """Eq. (5) assembled from the hand-written chain equals ``plant(preset("paper"))``; first mode 0.852 rad/s."""
    from stickslip.analysis.modes import natural_frequencies
    from stickslip.bitrock import Karnopp
    from stickslip.model import plant, preset

    p = plant(preset("paper"))
    np.testing.assert_allclose(outsider.twist_state_matrix(), p.A, rtol=1e-12, atol=1e-12)
    w1 = outsider.first_natural_frequency()
    assert w1 == pytest.approx(float(natural_frequencies(preset("paper"))[0][0]), rel=1e-9)
    assert w1 == pytest.approx(0.852, rel=0.01)  # the paper's value (undamped: 0.8576 rad/s)
    law = Karnopp()
    t = outsider.TABLE1
    assert (law.mu_s, law.mu_c, law.gamma_b, law.v_f) == (t["mu_s"], t["mu_c"], t["gamma_b"], t["v_f"])
    assert law.R_b == pytest.approx(t["R_b"])


@pytest.mark.parametrize("seed", list(SEEDS))
def test_default_estimator_meets_the_acceptance_on_outsider_logs(recordings, tmp_path, seed):
    rec = recordings[seed]
    assert outsider.sustained(rec), "the truth must stick-slip throughout"
    est = _estimate(outsider.write_csv(rec, tmp_path / "log.csv"), tmp_path / "est")
    assert est["t_s"][0] == pytest.approx(rec.t[0], abs=1e-3)  # clock time kept
    sc = outsider.score(rec, est["t_s"], est["omega_bit_est_rad_s"], est["stuck"])
    assert 0.1 < sc["truth_stick_fraction"] < 0.9, sc
    assert sc["rms_rad_s"] <= RMS_LIMIT, (SEEDS[seed], sc)
    assert sc["stick_accuracy"] >= ACCURACY_LIMIT, (SEEDS[seed], sc)


def test_four_second_logging_interval_gets_the_nyquist_warning(recordings, tmp_path, capsys):
    rec = recordings[8]
    csv = outsider.write_csv(rec, tmp_path / "slow.csv", interval=400)  # 100 Hz clock: one row every 4 s
    steps = np.diff(np.genfromtxt(csv, delimiter=",", names=True)["t_s"])
    assert np.median(steps) == pytest.approx(4.0, abs=0.01)
    est = _estimate(csv, tmp_path / "est")
    err = capsys.readouterr().err
    assert "warning:" in err and "Nyquist" in err
    assert est["t_s"].size == steps.size + 1
