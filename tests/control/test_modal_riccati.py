"""The modal Kleinman route for single-input Riccati equations against the dense generalised-Schur route.

The independent reference is scipy's ``solve_continuous_are`` (the route of
:func:`control.lqr` / :func:`control.lqe`), on strings beyond the paper's:
a 150-element field-geometry string (301 plant states), a 64-element
laboratory rig (inertias of 1e-3 … 1e-2 kg·m²) with the library's
scale-aware default weights, and the paper's string refined to 65 elements.
The reference solution is refined by dense Newton steps to the round-off
floor (on the lab rig scipy's own residual is 1.1e-9).  Tolerance of the
gains: relative 1e-9, as for the sign route (``test_riccati.py``): the routes
agree to about 1e-11 (measured 1.3e-12 … 2.3e-11 up to 513 states, 8.5e-12 on
the lab rig; 7.6e-11 against the sign route at 2 049), while a wrong sign,
transpose or conjugate pairing gives O(1) errors.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from stickslip.control import InternalModel, augmented_plant, design_lqr, kalman_observer
from stickslip.control import modal_riccati
from stickslip.control.lqr import default_lqr_weights
from stickslip.control.modal_riccati import block_lower_modes, care_gain, modes_of
from stickslip.control.observers import augmented_matrices, augmented_observer, default_noise
from stickslip.control.riccati import RESIDUAL_MAX, SIGN_MIN_STATES, RiccatiFailure, newton_refine
from stickslip.model import GeometryDamping, Section, build_string, plant, preset

GAIN_RTOL = 1e-9

#: 150 elements of field geometry: drill pipe, heavy-weight pipe and BHA.
FIELD_150 = [
    Section("dp", 2500.0, 0.127, 0.1086, 79.3e9, 7850.0, 120),
    Section("hwdp", 250.0, 0.127, 0.0762, 79.3e9, 7850.0, 18),
    Section("bha", 180.0, 0.1715, 0.0714, 79.3e9, 7850.0, 12),
]
#: A laboratory rig: a 5 m × 10 mm steel rod over a 0.5 m × 40 mm bar, 64 elements.
LAB_64 = [
    Section("rod", 5.0, 0.010, 0.0, 79.3e9, 7850.0, 60),
    Section("bar", 0.5, 0.040, 0.0, 79.3e9, 7850.0, 4),
]


def _field():
    return plant(build_string(FIELD_150, 930.0, 50.0,
                              GeometryDamping(local_per_length=0.05, mutual_ratio=0.05, top_drive=425.0, bit=50.0)))


def _lab():
    return plant(build_string(LAB_64, 1e-2, 5e-3,
                              GeometryDamping(local_per_length=1e-4, mutual_ratio=0.02, top_drive=1e-3, bit=1e-3)))


def _refined_paper():
    return plant(preset("paper", n_pipe=62))


STRINGS = {"field-150": _field, "lab-64": _lab, "paper-65": _refined_paper}


def _lqr(p, im=None):
    im = im or InternalModel.step()
    A, B, _ = augmented_plant(p, im)
    Q, r = default_lqr_weights(p, im)
    return A, B, Q, r


def _kalman(p):
    W, V = default_noise(p)
    G = np.column_stack([p.B, p.B1])
    return p.A.T, p.C, (G, np.diag(W)), V


def _dense_gain(A, b, Q, r):
    """scipy's solution, then dense Newton steps (:func:`newton_refine`) to the round-off floor: on the lab
    rig scipy's own residual is 1.1e-9 and its gain 4.4e-9 off the refined one (residual 1e-16)."""
    Qd = Q[0] @ Q[1] @ Q[0].T if isinstance(Q, tuple) else Q
    X = scipy.linalg.solve_continuous_are(A, b[:, None], Qd, np.array([[r]]))
    X, _ = newton_refine(A, np.outer(b, b) / r, Qd, X)
    return (b @ X) / r


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize("name", list(STRINGS))
@pytest.mark.parametrize("problem", [_lqr, _kalman], ids=["lqr", "kalman"])
def test_modal_route_equals_the_dense_route(name, problem):
    A, b, Q, r = problem(STRINGS[name]())
    assert A.shape[0] >= SIGN_MIN_STATES
    sol = care_gain(A, b, Q, r)
    K_ref = _dense_gain(A, b, Q, r)
    assert _rel(sol.K, K_ref) < GAIN_RTOL
    assert sol.residual <= RESIDUAL_MAX
    assert np.max(np.linalg.eigvals(A - np.outer(b, sol.K)).real) < 0
    assert 2 <= sol.steps < modal_riccati.MAX_STEPS


def test_lqr_with_an_oscillator_internal_model_moves_a_conjugate_pair_first():
    # A_c = [[0, 1], [−ω², 0]]: the marginal modes ±jω are a conjugate pair (the integrator is one real mode)
    p = _field()
    im = InternalModel.sinusoid(3.0)
    A, b, Q, r = _lqr(p, im)
    modes = block_lower_modes(modes_of(p.A), -np.outer(im.B_c, p.C), im.A_c)
    marginal = np.flatnonzero(modes.lam.real > -modal_riccati.MARGINAL * np.max(np.abs(modes.lam)))
    assert marginal.size == 2 and modes.pair[marginal[0]] == marginal[1]
    sol = care_gain(A, b, Q, r, modes)
    assert _rel(sol.K, _dense_gain(A, b, Q, r)) < GAIN_RTOL


def test_augmented_observer_with_its_constant_bit_torque_mode():
    # [[A, B1], [0, 0]]: the dual problem has a zero eigenvalue the stabilising start has to move
    p = _lab()
    A_e, _, C_e = augmented_matrices(p)
    W, V = default_noise(p)
    G = np.zeros((p.m + 1, 2))
    G[:p.m, 0] = p.B
    G[p.m, 1] = 1.0
    sol = care_gain(A_e.T, C_e, (G, np.diag(W)), V)
    assert _rel(sol.K, _dense_gain(A_e.T, C_e, (G, np.diag(W)), V)) < GAIN_RTOL
    obs = augmented_observer(p, process_noise=W, measurement_noise=V)
    np.testing.assert_allclose(obs.L, sol.K, rtol=0, atol=GAIN_RTOL * np.max(np.abs(sol.K)))


def test_augmented_modes_decompose_the_augmented_plant():
    p = _refined_paper()
    im = InternalModel.sinusoid(2.0)
    A_bar, _, _ = augmented_plant(p, im)
    modes = block_lower_modes(modes_of(p.A), -np.outer(im.B_c, p.C), im.A_c)
    scale = np.linalg.norm(A_bar) * np.linalg.norm(modes.V)
    assert np.linalg.norm(A_bar @ modes.V - modes.V * modes.lam) < 1e-12 * scale
    np.testing.assert_allclose(modes.Vinv @ modes.V, np.eye(A_bar.shape[0]), atol=1e-9)
    np.testing.assert_array_equal(modes.lam[modes.pair], np.conj(modes.lam))


def test_designs_take_the_modal_route_and_share_one_decomposition(monkeypatch):
    import control

    calls = {"care": 0, "eig": 0}
    care, eig = modal_riccati.care_gain, scipy.linalg.eig

    def counted_care(*a, **k):
        calls["care"] += 1
        return care(*a, **k)

    def counted_eig(M, *a, **k):
        calls["eig"] += np.shape(M)[0] > 10  # the string-sized ones (not the internal model's 1 × 1)
        return eig(M, *a, **k)

    monkeypatch.setattr(modal_riccati, "care_gain", counted_care)
    monkeypatch.setattr(scipy.linalg, "eig", counted_eig)
    modal_riccati._CACHE.clear()
    p = _field()
    A, b, Q, r = _lqr(p)
    gains = design_lqr(p, InternalModel.step(), Q, r)
    obs = kalman_observer(p, default_noise(p)[0], default_noise(p)[1])
    assert calls["care"] == 2
    assert calls["eig"] == 1  # one dgeev of the plant serves the checks and both designs
    K_ref, _, _ = control.lqr(A, b[:, None], Q, np.array([[r]]))
    np.testing.assert_allclose(gains.K_bar, np.ravel(K_ref), rtol=0, atol=GAIN_RTOL * np.max(np.abs(K_ref)))
    W, V = default_noise(p)
    L_ref, _, _ = control.lqe(p.A, np.column_stack([p.B, p.B1]), p.C[None, :], np.diag(W), np.array([[V]]))
    np.testing.assert_allclose(obs.L, np.ravel(L_ref), rtol=0, atol=GAIN_RTOL * np.max(np.abs(L_ref)))


def test_a_defective_internal_model_falls_back_to_the_sign_route():
    # the ramp model's double integrator is a Jordan block: no eigenvector basis; the design still holds
    import control

    p = _refined_paper()
    im = InternalModel.ramp()
    A, b, Q, r = _lqr(p, im)
    modes = block_lower_modes(modes_of(p.A), -np.outer(im.B_c, p.C), im.A_c)
    with pytest.raises((RiccatiFailure, np.linalg.LinAlgError)):
        care_gain(A, b, Q, r, modes)
    gains = design_lqr(p, im, Q, r)
    K_ref, _, _ = control.lqr(A, b[:, None], Q, np.array([[r]]))
    np.testing.assert_allclose(gains.K_bar, np.ravel(K_ref), rtol=1e-7, atol=0)


def test_the_residual_check_refuses_a_decomposition_of_another_matrix():
    # modes of a string with 1 % stiffer links: a consistent modal solution of the wrong equation
    p = _refined_paper()
    A, b, Q, r = _lqr(p)
    from stickslip.model.drillstring import PAPER_TABLE1

    stiff = plant(preset("paper", n_pipe=62, k_p=1.01 * PAPER_TABLE1["k_p"]))
    im = InternalModel.step()
    wrong = block_lower_modes(modes_of(stiff.A), -np.outer(im.B_c, stiff.C), im.A_c)
    with pytest.raises(RiccatiFailure, match="residual"):
        care_gain(A, b, Q, r, wrong)


def test_modes_are_cached_by_content():
    p = _refined_paper()
    assert modes_of(p.A) is modes_of(np.array(p.A, copy=True))
    np.testing.assert_allclose(p.A.T @ modes_of(p.A).transposed().V,
                               modes_of(p.A).transposed().V * modes_of(p.A).lam, atol=1e-8 * np.linalg.norm(p.A))


def test_detectability_at_lab_scale_accepts_a_seen_mode_and_refuses_a_hidden_one():
    # PBH on the balanced pair: the lab rig's ‖A‖ ~ 3e9 made the bit-torque mode of the augmented observer
    # look undetectable (σ_min 0.02 ≤ 1e-9 ‖A‖) before balancing; a state no output sees must stay refused
    from stickslip.control.observers import _check_observable
    from stickslip.errors import StickslipInputError

    p = _lab()
    A_e, _, C_e = augmented_matrices(p)
    _check_observable(A_e, C_e, "observer.plant", only_unstable=True)
    k = A_e.shape[0]
    hidden = np.zeros((k + 1, k + 1))
    hidden[:k, :k] = A_e
    with pytest.raises(StickslipInputError, match="not detectable"):
        _check_observable(hidden, np.concatenate([C_e, [0.0]]), "observer.plant", only_unstable=True)


FIELD_UNITS_SCENARIO = """
name = "field-units-150"
[simulation]
duration = "60 s"
[drillstring]
top_drive_inertia = "930 kg*m^2"
bit_inertia = "50 kg*m^2"
[[drillstring.sections]]
name = "dp"
length = "8202 ft"
od = "5 in"
id = "4.276 in"
shear_modulus = "11.5e6 psi"
density = "490 lb/ft^3"
elements = 120
[[drillstring.sections]]
name = "hwdp"
length = "820 ft"
od = "5 in"
id = "3 in"
shear_modulus = "11.5e6 psi"
density = "490 lb/ft^3"
elements = 18
[[drillstring.sections]]
name = "bha"
length = "590 ft"
od = "6.75 in"
id = "2.8125 in"
shear_modulus = "11.5e6 psi"
density = "490 lb/ft^3"
elements = 12
[drillstring.damping]
local_per_length = 0.05
mutual_ratio = 0.05
top_drive = "425 N*m*s/rad"
bit = "50 N*m*s/rad"
[bit_rock]
preset = "paper"
wob = "22 klbf"
[controller]
type = "observer-tracking"
reference = "100 rpm"
"""


def test_stickslip_design_of_a_150_element_field_unit_string_equals_python_control(tmp_path, capsys):
    # the whole path: a scenario in ft / in / psi / lb/ft³ / klbf / rpm, the default LQR (energy weights) and
    # the default disturbance-augmented Kalman observer, 302 and 302 states, through `stickslip design`
    import json

    import control

    from stickslip.cli import main
    from stickslip.scenario import load_scenario

    path = tmp_path / "field.toml"
    path.write_text(FIELD_UNITS_SCENARIO)
    assert main(["design", str(path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    p = load_scenario(path).plant()
    im = InternalModel.step()
    A, b, Q, r = _lqr(p, im)
    assert A.shape[0] >= SIGN_MIN_STATES
    K_ref, _, _ = control.lqr(A, b[:, None], Q, np.array([[r]]))
    K = np.concatenate([d["K_S"], -np.atleast_1d(d["K_R"])])
    np.testing.assert_allclose(K, np.ravel(K_ref), rtol=0, atol=GAIN_RTOL * np.max(np.abs(K_ref)))
    A_e, _, C_e = augmented_matrices(p)
    W, V = default_noise(p)
    G = np.zeros((p.m + 1, 2))
    G[:p.m, 0] = p.B
    G[p.m, 1] = 1.0
    L_ref, _, _ = control.lqe(A_e, G, C_e[None, :], np.diag(W), np.array([[V]]))
    np.testing.assert_allclose(d["L"], np.ravel(L_ref), rtol=0, atol=GAIN_RTOL * np.max(np.abs(L_ref)))
    assert max(z[0] if isinstance(z, list) else complex(z).real for z in d["closed_loop_poles"]) < 0
